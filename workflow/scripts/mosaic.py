"""Stitch a row's photos into one view (rule mosaic)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from pathlib import Path

from facade3d.exchange import read_rgb, write_json, write_png
from facade3d.logs import log_to
from facade3d.rectify.mosaic import stitch

log_to(snakemake.log[0])

photos = list(snakemake.input.images)
mosaic = stitch([read_rgb(p) for p in photos], [Path(p).name for p in photos], seed=snakemake.params.seed)
write_png(snakemake.output.image, mosaic.image)
write_json(
    snakemake.output.transforms,
    {
        "photos": photos,
        "offset": mosaic.offset.tolist(),
        "inliers": mosaic.inliers,
        "homographies": {name: h.tolist() for name, h in mosaic.homographies.items()},
    },
)
