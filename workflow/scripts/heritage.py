"""Orthophoto, DXF elevation drawing (and its preview) and CityJSON of one facade, in one elevation frame (rule heritage)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import numpy as np

from facade3d.exchange import read_ply, read_rgb
from facade3d.heritage import (
    facade_cityjson,
    load_frame,
    read_openings,
    render_orthophoto,
    survey_outlines,
    write_cityjson,
    write_dxf_preview,
    write_elevation_dxf,
    write_orthophoto,
    write_preview,
)
from facade3d.logs import log_to
from facade3d.survey import read_survey

log_to(snakemake.log[0])

options, facade = snakemake.params.options, snakemake.wildcards.facade
width, height = snakemake.params.grid
frame, origin, size = load_frame(snakemake.input.cloud, snakemake.input.registration, snakemake.input.transform, (height, width))

mesh = read_ply(snakemake.input.mesh)
uv_top_left = np.column_stack([mesh.fields["texture_u"], 1.0 - mesh.fields["texture_v"]])  # mesh.ply keeps OBJ's bottom-left origin
ortho = render_orthophoto(mesh.vertices, mesh.triangles, uv_top_left, read_rgb(snakemake.input.diffuse), origin, frame, options["gsd_m"])
write_orthophoto(snakemake.output.orthophoto, snakemake.output.orthophoto_sidecar, ortho)
write_preview(snakemake.output.orthophoto_preview, ortho, title=facade, max_size=options["preview_max_px"])

survey = read_survey(snakemake.input.survey)
openings = survey_outlines(
    read_openings(snakemake.input.elements, (height, width), size),
    frame,
    survey,
    outline_codes=snakemake.params.outline_codes,
    link_m=snakemake.params.outline_link_m,
    door_sill_m=options["door_sill_m"],
    survey_tolerance_m=options["survey_tolerance_m"],
)
write_elevation_dxf(
    snakemake.output.dxf,
    frame,
    openings,
    survey,
    facade,
    scale=options["dxf_scale"],
    survey_tolerance_m=options["survey_tolerance_m"],
    ledge_gap_m=options["ledge_gap_m"],
)
write_dxf_preview(snakemake.output.dxf, snakemake.output.dxf_preview)
write_cityjson(
    snakemake.output.cityjson,
    facade_cityjson(frame, openings, facade, scale_m=options["cityjson_scale_m"], recess=options["cityjson_recess"]),
)
