"""Element instances and protrusions (rule elements)."""

from facade3d.worker import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.elements import elements_table, find_elements, survey_protrusions, with_protrusions
from facade3d.exchange import atomic_path, write_png
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to

log_to(snakemake.log[0])

options, registration = snakemake.params.options, snakemake.params.registration
grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
labels = np.array(Image.open(snakemake.input.labels))
points = grid.back_project(np.load(snakemake.input.depth))
elements, instances = find_elements(labels, ETRIMS, options["classes"], options["min_area_px"])
elements = with_protrusions(
    elements, instances, points, labels == ETRIMS.index("building"), options["band_px"], options["protrusion"], options["hollow_depth_m"]
)
if "resection" in snakemake.input.keys():  # the survey's outlines and back-face points of openings
    from facade3d.crs import LocalOrigin
    from facade3d.openings import outline_on_plane_m
    from facade3d.rectify import Rectification
    from facade3d.resection import load_resection
    from facade3d.reveal import reveal_protrusions
    from facade3d.survey import read_survey

    record = json.loads(open(snakemake.input.resection, encoding="utf-8").read())
    camera, planes = load_resection(record)
    survey = read_survey(snakemake.input.survey)
    origin = LocalOrigin(tuple(float(record["local_origin"][k]) for k in "ENH"))
    survey_local, codes = origin.to_local(survey[["E", "N", "H"]].to_numpy()), survey["code"].to_numpy()
    if json.loads(open(snakemake.input.depth_info, encoding="utf-8").read())["source"] in options["reveal_sources"]:
        rectification = Rectification.load(snakemake.input.transform)
        elements = reveal_protrusions(
            elements,
            instances,
            grid,
            np.array(Image.open(snakemake.input.rectified).convert("L")),
            lambda pixels: rectification.photo_to_rectified(grid.reference, pixels),
            camera,
            planes,
            survey_local,
            codes,
            registration["outline_codes"],
            outline_on_plane_m(registration["relief_inlier_m"]),
            registration["outline_link_m"],
        )
    elements = survey_protrusions(elements, instances, grid, camera, planes, survey_local, codes, registration["outline_codes"])
table = elements_table(
    snakemake.wildcards.facade, elements, grid.rectification.metres_per_pixel, grid.shape, options["protrusion"], options["hollow_depth_m"]
)
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False, lineterminator="\n")
write_png(snakemake.output.instances, instances.astype(np.uint16))
