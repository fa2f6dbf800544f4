"""Element instances and protrusions (rule elements)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json
from pathlib import Path

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.elements import class_min_area_px, elements_table, find_elements, with_protrusions
from facade3d.exchange import atomic_path, write_png
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to
from facade3d.rectify import Rectification

log_to(snakemake.log[0])

options = snakemake.params.options
rectification = Rectification.load(snakemake.input.transform)
depth_info = json.loads(Path(snakemake.input.depth_info).read_text(encoding="utf-8"))
grid = FacadeGrid.from_info(rectification, depth_info)
labels = np.array(Image.open(snakemake.input.labels))
points = grid.back_project(np.load(snakemake.input.depth))
smallest = class_min_area_px(options["min_area_m2"], grid.rectification.metres_per_pixel)
elements, instances = find_elements(labels, ETRIMS, options["classes"], options["min_area_px"], class_min_area_px=smallest)
elements = with_protrusions(
    elements, instances, points, labels == ETRIMS.index("building"), options["band_px"], options["protrusion"], options["hollow_depth_m"]
)
if "resection" in snakemake.input.keys():  # the survey's outlines and back-face points of openings
    from facade3d.reveal import with_survey
    from facade3d.survey import read_survey

    read_reveal = depth_info["source"] in options["reveal_sources"]
    elements = with_survey(
        elements,
        instances,
        grid,
        rectification,
        json.loads(Path(snakemake.input.resection).read_text(encoding="utf-8")),
        read_survey(snakemake.input.survey),
        snakemake.params.registration,
        np.array(Image.open(snakemake.input.rectified).convert("L")) if read_reveal else None,
    )
table = elements_table(
    snakemake.wildcards.facade, elements, grid.rectification.metres_per_pixel, grid.shape, options["protrusion"], options["hollow_depth_m"]
)
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False, lineterminator="\n")
write_png(snakemake.output.instances, instances.astype(np.uint16))
