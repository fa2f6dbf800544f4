"""DXF elevation drawing of one facade (rule drawing)."""

from facade3d.heritage import load_frame, read_openings, write_elevation_dxf
from facade3d.logs import log_to
from facade3d.survey import read_survey

log_to(snakemake.log[0])

options = snakemake.params.options
width, height = snakemake.params.grid
frame, _, size = load_frame(snakemake.input.cloud, snakemake.input.registration, snakemake.input.transform, (height, width))
openings = read_openings(snakemake.input.elements, (height, width), size)
write_elevation_dxf(snakemake.output.dxf, frame, openings, read_survey(snakemake.input.survey), snakemake.wildcards.facade,
                    scale=options["dxf_scale"], survey_tolerance_m=options["survey_tolerance_m"], ledge_gap_m=options["ledge_gap_m"])
