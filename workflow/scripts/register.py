"""Georeference one facade's cloud on the survey (rule register)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json

import numpy as np
import pandas as pd

from facade3d.classes import ETRIMS
from facade3d.cloud import read_cloud_ply, write_cloud_las, write_cloud_ply
from facade3d.crs import parse_crs
from facade3d.exchange import read_rgb, write_json
from facade3d.gcp import read_gcp_list
from facade3d.georeference import register_on_walls
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to
from facade3d.mesh import vertex_colours
from facade3d.register import RegistrationSettings, register_facade
from facade3d.report import plot_registration
from facade3d.samples import row_images
from facade3d.survey import read_survey

log_to(snakemake.log[0])

row = snakemake.params.row
settings = RegistrationSettings(**snakemake.params.options, seed=snakemake.params.seed)  # the config keys are its fields
campaign_crs = parse_crs(snakemake.params.crs)
cloud = read_cloud_ply(snakemake.input.cloud)
grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
survey = read_survey(snakemake.input.survey)
elements = pd.read_csv(snakemake.input.elements)
if settings.method == "resection":
    registered, record, origin = register_on_walls(
        cloud,
        grid,
        json.loads(open(snakemake.input.resection, encoding="utf-8").read()),
        survey,
        elements,
        settings,
        snakemake.params.hollow_depth_m,
    )
else:
    registered, record, origin = register_facade(
        cloud,
        grid,
        np.load(snakemake.input.depth),
        read_gcp_list(snakemake.input.gcp),
        survey,
        row_images(row),
        campaign_crs,
        settings,
        elements,
    )
offset = origin.offset
write_cloud_ply(
    snakemake.output.cloud,
    registered,
    [
        f"facade {snakemake.wildcards.facade}",
        f"crs {record['crs']}",
        f"local_origin {offset[0]:.3f} {offset[1]:.3f} {offset[2]:.3f}",
        "x, y, z: campaign coordinates minus local_origin, metres (float32)",
    ],
)
photo_colours = vertex_colours(read_rgb(snakemake.input.rectified), np.column_stack([registered["u"], registered["v"]]), grid.shape)
write_cloud_las(snakemake.output.las, registered, ETRIMS, origin, campaign_crs, photo_colours)
write_json(snakemake.output.record, {**record, "settings": settings.__dict__})
plot_registration(record, snakemake.output.plot, snakemake.wildcards.facade)
