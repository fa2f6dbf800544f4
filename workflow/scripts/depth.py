"""Depth of one facade on its grid (rule depth)."""

import json
import logging
import time
from pathlib import Path

import numpy as np

from facade3d.camera import intrinsics_for
from facade3d.depth.facade import fit_to_control_points, preview, scale_fit_record
from facade3d.exchange import read_exif_focal_px, read_rgb, write_json, write_npy, write_png
from facade3d.gcp import read_gcp_list
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to
from facade3d.rectify import Rectification
from facade3d.resection import rejected_control_points
from facade3d.samples import image_size, oracle_depth_path, row_images

log_to(snakemake.log[0])
log = logging.getLogger("depth")

row = snakemake.params.row
source = snakemake.params.source
photos = row_images(row)
reference = photos[0]
width, height = image_size(reference)
K, focal_source = intrinsics_for(
    width, height, row["focal_px"], row["cx_px"], row["cy_px"], read_exif_focal_px(reference), snakemake.params.default_focal_factor
)
rectification = Rectification.load(snakemake.input.transform)
grid = FacadeGrid.of(rectification, *snakemake.params.grid, K, Path(reference).name)
info = {
    "source": source,
    "grid": list(snakemake.params.grid),
    "reference_photo": Path(reference).name,
    "intrinsics": K.tolist(),
    "focal_source": focal_source,
}
began = time.perf_counter()
if source == "network":
    from facade3d.depth.facade import network_depth

    depth, details = network_depth(
        snakemake.input.weights, read_rgb(snakemake.input.rectified), rectification, grid, read_gcp_list(snakemake.input.gcp), photos
    )
    info.update(details)
elif source == "stereo":
    from facade3d.depth.stereo import stereo_depth

    depth = grid.resample_depth(
        stereo_depth(read_rgb(reference), read_rgb(snakemake.input.stereo_image), K[0, 0], float(row["stereo_baseline_m"]))
    )
    info.update(stereo_image=snakemake.input.stereo_image, baseline_m=float(row["stereo_baseline_m"]))
else:
    depth = grid.resample_depth(np.load(oracle_depth_path(reference)))
    info.update(oracle=str(oracle_depth_path(reference)))
info["seconds"] = time.perf_counter() - began
if snakemake.params.scale_fit["enabled"] and source == "network":  # stereo is metric by its baseline
    rejected = (
        rejected_control_points(json.loads(Path(snakemake.input.resection).read_text())) if "resection" in snakemake.input.keys() else []
    )
    gcps = read_gcp_list(snakemake.input.gcp)
    fit, names = fit_to_control_points(depth, grid, gcps, photos, snakemake.params.scale_fit["with_shift"], rejected)
    depth = fit.apply(depth).astype(np.float32)
    info["scale_fit"] = scale_fit_record(fit, gcps, photos, names, rejected)
write_npy(snakemake.output.depth, depth)
write_png(snakemake.output.preview, preview(depth))
write_json(snakemake.output.info, info)
