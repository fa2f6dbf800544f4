"""Depth of one facade on its grid (rule depth)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.depth.facade import facade_depth, preview
from facade3d.exchange import write_json, write_npy, write_png
from facade3d.logs import log_to

log_to(snakemake.log[0])

depth, info = facade_depth(
    snakemake.params.source,
    snakemake.params.row,
    dict(snakemake.input.items()),
    snakemake.params.grid,
    snakemake.params.scale_fit,
    snakemake.params.default_focal_factor,
)
write_npy(snakemake.output.depth, depth)
write_png(snakemake.output.preview, preview(depth))
write_json(snakemake.output.info, info)
