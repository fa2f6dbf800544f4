"""The labelled point cloud (rule cloud)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.cloud import labelled_cloud, write_cloud_ply
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to

log_to(snakemake.log[0])

grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
cloud = labelled_cloud(
    grid.back_project(np.load(snakemake.input.depth)),
    np.array(Image.open(snakemake.input.labels)),
    np.array(Image.open(snakemake.input.instances)).astype(np.int32),
    ETRIMS,
)
write_cloud_ply(
    snakemake.output.cloud,
    cloud,
    [
        f"facade {snakemake.wildcards.facade}",
        f"frame camera of {grid.reference}: x right, y down, z forward, metres",
        "scalar_class: ETRIMS index (facade3d.classes.ETRIMS); scalar_instance: elements.csv instance, 0 = none; scalar_u, scalar_v: grid pixel",
    ],
)
