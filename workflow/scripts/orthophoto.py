"""Elevation orthophoto of one facade (rule orthophoto)."""

import numpy as np

from facade3d.deviation import read_ply
from facade3d.exchange import read_rgb
from facade3d.heritage import load_frame, render_orthophoto, write_orthophoto, write_preview
from facade3d.logs import log_to

log_to(snakemake.log[0])

width, height = snakemake.params.grid
frame, origin, _ = load_frame(snakemake.input.cloud, snakemake.input.registration, snakemake.input.transform, (height, width))
mesh = read_ply(snakemake.input.mesh)
uv_top_left = np.column_stack([mesh.fields["texture_u"], 1.0 - mesh.fields["texture_v"]])  # mesh.ply keeps OBJ's bottom-left origin
ortho = render_orthophoto(mesh.vertices, mesh.triangles, uv_top_left, read_rgb(snakemake.input.diffuse), origin, frame, snakemake.params.options["gsd_m"])
write_orthophoto(snakemake.output.image, snakemake.output.sidecar, ortho)
write_preview(snakemake.output.preview, ortho, title=snakemake.wildcards.facade, max_size=snakemake.params.options["preview_max_px"])
