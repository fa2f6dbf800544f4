"""Deviation of one facade model from the survey and the reference mesh (rule evaluate)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json

import numpy as np

from facade3d.classes import ETRIMS
from facade3d.deviation.evaluation import DeviationSettings, evaluate_facade
from facade3d.deviation.files import write_facade_outputs
from facade3d.exchange import read_ply, write_json
from facade3d.logs import log_to
from facade3d.survey import read_survey

log_to(snakemake.log[0])

options = snakemake.params.options
settings = DeviationSettings(**{**options, "survey_codes": tuple(options["survey_codes"])})
model = read_ply(snakemake.input.mesh)
reference = read_ply(snakemake.input.reference) if "reference" in snakemake.input.keys() else None
deviation = evaluate_facade(
    model.vertices,
    model.origin,
    read_survey(snakemake.input.survey),
    settings,
    truth=None if reference is None else (reference.vertices, reference.triangles),
    uv=np.column_stack([model.fields["u"], model.fields["v"]]),
    wall=model.fields["class"] == ETRIMS.index("building"),
    crs=model.crs,
)
rectification = json.loads(open(snakemake.input.transform).read())
mpp = rectification.get("metres_per_pixel")
width, height = snakemake.params.grid
out = snakemake.output
write_facade_outputs(
    deviation,
    out.csv,
    out.ply,
    out.histogram,
    out.map,
    facade=snakemake.wildcards.facade,
    triangles=model.triangles,
    extent_m=None if not mpp else (rectification["width"] * mpp[0], rectification["height"] * mpp[1]),
    grid_shape=(height, width),
)
write_json(out.record, deviation.record)
