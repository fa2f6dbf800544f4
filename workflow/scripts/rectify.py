"""Rectify one facade view (rule rectify)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json
from pathlib import Path

import numpy as np
import pandas as pd

from facade3d.camera import intrinsics_for
from facade3d.exchange import read_exif_focal_px, read_rgb, write_png
from facade3d.gcp import read_gcp_list
from facade3d.logs import log_to
from facade3d.rectify.view import rectify_view
from facade3d.samples import parse_corners, row_images

log_to(snakemake.log[0])

row = snakemake.params.row
corners = parse_corners(row["corners"])
size_m = None if pd.isna(row["width_m"]) else (float(row["width_m"]), float(row["height_m"]))
method = "corners"
if corners is None and "resection" in snakemake.input.keys():  # the surveyed wall's outline projected into the photo
    outline = json.loads(Path(snakemake.input.resection).read_text())["wall_outline"]
    corners, method = np.array(outline["corners_px"]), "survey"
    size_m = size_m or tuple(outline["size_m"])
offset = np.zeros(2)  # of the first photo's frame in the image the corners refer to
if "mosaic" in snakemake.input.keys():
    mosaic = json.loads(Path(snakemake.input.mosaic).read_text())
    offset = np.array(mosaic["offset"])
    sources = {name: np.array(h) for name, h in mosaic["homographies"].items()}
    if corners is not None:
        corners = corners + offset  # given in the first photo's frame
else:
    sources = {Path(row_images(row)[0]).name: np.eye(3)}
# Automatic corners must keep the first photo's control points on the facade.
gcps = read_gcp_list(snakemake.input.gcp).for_image(Path(row_images(row)[0]).name) if corners is None else ()
image = read_rgb(snakemake.input.image)
intrinsics = None  # automatic corners are checked in space with a focal length known, not guessed
if corners is None and "mosaic" not in snakemake.input.keys():
    K, focal_source = intrinsics_for(
        image.shape[1],
        image.shape[0],
        row["focal_px"],
        row["cx_px"],
        row["cy_px"],
        read_exif_focal_px(snakemake.input.image),
        snakemake.params.default_focal_factor,
    )
    intrinsics = None if focal_source.startswith("default") else K
rectification, rectified = rectify_view(
    image,
    corners,
    size_m=size_m,
    max_size=snakemake.params.max_size,
    sources=sources,
    min_confidence=snakemake.params.min_confidence,
    seed=snakemake.params.seed,
    method=method,
    wall_points={p.name: np.array(p.pixel) + offset for p in gcps},
    intrinsics=intrinsics,
)
write_png(snakemake.output.image, rectified)
rectification.save(snakemake.output.transform)
