"""CityJSON 2.0 LoD3 facade with its openings (rule cityjson)."""

from facade3d.heritage import facade_cityjson, load_frame, read_openings, write_cityjson
from facade3d.logs import log_to

log_to(snakemake.log[0])

options = snakemake.params.options
width, height = snakemake.params.grid
frame, _, size = load_frame(snakemake.input.cloud, snakemake.input.registration, snakemake.input.transform, (height, width))
openings = read_openings(snakemake.input.elements, (height, width), size)
write_cityjson(snakemake.output.cityjson, facade_cityjson(frame, openings, snakemake.wildcards.facade, scale_m=options["cityjson_scale_m"],
                                                          recess=options["cityjson_recess"]))
