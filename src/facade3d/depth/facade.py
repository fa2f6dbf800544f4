"""Depth of one facade on its grid, from any source, made metric with the control points.

Sources: ``network`` (FCRN on the rectified photo), ``stereo`` (SGBM on the
photo and its stereo partner), ``ground_truth`` (the synthetic campaign's exact
depth, ``<photo stem>_depth.npy`` beside the photo). Every depth is z along
the reference camera's optical axis, metres, NaN = unknown; see
:mod:`facade3d.grid` for how the grid back-projects.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Collection, Mapping
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..camera import PinholeCamera, intrinsics_for
from ..crs import LocalOrigin, grid_scale_factor
from ..errors import InputError
from ..exchange import read_exif_focal_px, read_rgb
from ..gcp import GcpList, read_gcp_list
from ..grid import FacadeGrid
from ..rectify import Rectification
from ..samples import image_size, oracle_depth_path, row_images
from .scale import ScaleFit, fit_scale_along_rays, sample_depth

log = logging.getLogger(__name__)

SOURCES = ("network", "stereo", "ground_truth")


def control_points_on_grid(
    grid: FacadeGrid, gcps: GcpList, photos: list[str], role: str = "control"
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Control points (``role="check"``: check points) of the row's photos that fall on the grid.

    Returns grid pixels (n, 2), campaign coordinates (n, 3) and names. Points of
    another facade sharing the photo fall outside the grid and are left out.
    """
    height, width = grid.shape
    pixels, coordinates, names = [], [], []
    for photo in photos:
        chosen = gcps.controls(Path(photo).name) if role == "control" else gcps.checks(Path(photo).name)
        for point in chosen:
            on_grid = grid.from_photo(Path(photo).name, np.array([point.pixel]))[0]
            if -0.5 <= on_grid[0] <= width - 0.5 and -0.5 <= on_grid[1] <= height - 0.5:
                pixels.append(on_grid)
                coordinates.append(point.geo)
                names.append(point.name)
    return np.array(pixels).reshape(-1, 2), np.array(coordinates).reshape(-1, 3), names


def ground_coordinates(gcps: GcpList, coordinates: np.ndarray) -> np.ndarray:
    """Campaign coordinates (n, 3) as local ground metres around their centre: the projected CRS's
    grid distances divided by its point scale factor there (pyproj)."""
    k = grid_scale_factor(gcps.crs, *coordinates.mean(axis=0)[:2])
    return LocalOrigin.around(coordinates).to_local(coordinates) * np.array([1 / k, 1 / k, 1.0])


def fit_to_control_points(
    depth: np.ndarray, grid: FacadeGrid, gcps: GcpList, photos: list[str], with_shift: bool = False, rejected: Collection[str] = ()
) -> tuple[ScaleFit, list[str]]:
    """Scale (and shift) making the grid depth agree with the surveyed distances between
    control points (grid distances of the projected CRS turned into ground distances).
    ``rejected``: names another stage rejected (the resection's blunders), left out here too."""
    pixels, coordinates, names = control_points_on_grid(grid, gcps, photos)
    keep = np.array([name not in set(rejected) for name in names], dtype=bool)
    pixels, coordinates, names = pixels[keep], coordinates[keep], [n for n, k in zip(names, keep) if k]
    if len(names) < 3:
        raise ValueError(f"{len(names)} control point(s) lie on the facade; the depth scale fit needs 3")
    fit = fit_scale_along_rays(sample_depth(depth, pixels), grid.rays(pixels), ground_coordinates(gcps, coordinates), with_shift)
    return fit, names


def scale_fit_record(fit: ScaleFit, gcps: GcpList, photos: list[str], names: list[str], rejected: Collection[str]) -> dict:
    """``depth.json``'s ``scale_fit``: the fit, the control points it used, those whose distances it found
    wrong (``outliers``), those another stage rejected, and those of the row's photos off the façade grid
    (a corner point, another façade's), so none vanishes unnamed. ``names``: the points given to the fit."""
    accounted = set(names) | set(rejected)
    off = [p.name for photo in photos for p in gcps.controls(Path(photo).name) if p.name not in accounted]
    used = [name for k, name in enumerate(names) if k not in fit.outliers]
    outliers = [names[k] for k in fit.outliers]
    return {**fit.as_dict(), "control_points": used, "outliers": outliers, "rejected_by_resection": list(rejected), "off_the_facade": off}


def facade_size_m(rectification, grid: FacadeGrid, gcps: GcpList, photos: list[str]) -> tuple[tuple[float, float], str]:
    """The façade rectangle's (width, height) in metres and where it came from: the sample sheet's
    size, else the control points on it (:func:`.relief.scale_from_control_points`)."""
    from .relief import no_scale_message, scale_from_control_points

    if rectification.metres_per_pixel is not None:
        mpp = rectification.metres_per_pixel
        return (mpp[0] * rectification.width, mpp[1] * rectification.height), "sample sheet (width_m, height_m)"
    pixels, coordinates, names = control_points_on_grid(grid, gcps, photos)
    if len(names) < 2:
        raise InputError(photos[0], no_scale_message())
    mpp = scale_from_control_points(pixels, ground_coordinates(gcps, coordinates))
    return (mpp[0] * grid.shape[1], mpp[1] * grid.shape[0]), f"control points ({', '.join(names)})"


def network_depth(
    weights: str, rectified: np.ndarray, rectification, grid: FacadeGrid, gcps: GcpList, photos: list[str]
) -> tuple[np.ndarray, dict]:
    """Depth (grid h, w) of the network ``weights`` on the rectified photo and what the depth record keeps:
    a relief model's relief on the façade's plane (:mod:`.relief`), or a depth model's prediction."""
    from .network import NETWORK_SIZES, load_fcrn, predict_depth

    model, checkpoint = load_fcrn(weights)
    info = {
        "network": NETWORK_SIZES,
        "weights": str(weights),
        "weights_sha256": checkpoint["sha256"],
        "architecture": checkpoint["architecture"],
    }
    if checkpoint.get("target") != "relief":
        return predict_depth(model, rectified, grid.shape), {**info, "target": checkpoint.get("target", "relative")}
    from .relief import camera_on_wall, depth_from_relief, facade_relief

    size_m, size_source = facade_size_m(rectification, grid, gcps, photos)
    eye_std = camera_on_wall(grid, size_m) if model.view_slopes else None
    relief = facade_relief(model, rectified, size_m, grid.shape, eye_std)
    if eye_std is not None:
        info["camera_on_facade_m"] = [round(float(v), 3) for v in eye_std]
    info.update(target="relief", facade_size_m=[round(v, 4) for v in size_m], facade_size_source=size_source)
    return depth_from_relief(grid, relief, size_m), info


def resected_intrinsics(resection: dict, K: np.ndarray, focal_source: str) -> tuple[np.ndarray, str]:
    """The reference photo's intrinsics: the resection's where it estimated the focal length (none was
    known), so that depth, relief and registration see through one camera; else ``K`` as given."""
    pose = resection.get("photos", {}).get(resection.get("reference_photo"))
    if pose is None or not str(pose["focal_source"]).startswith("estimated"):
        return K, focal_source
    return PinholeCamera.from_dict(pose["camera"]).intrinsics, f"resection: {pose['focal_source']}"


def facade_depth(
    source: str, row: pd.Series, files: Mapping, grid_size: tuple[int, int], scale_fit: dict, default_focal_factor: float
) -> tuple[np.ndarray, dict]:
    """Depth (grid h, w) of one façade from ``source`` and its ``depth.json`` record (rule depth).

    ``files``: the rule's inputs (``transform``, ``rectified``, ``gcp``; ``weights`` and, with the resection,
    ``resection`` for the network; ``stereo_image`` for stereo). ``scale_fit``: config ``depth.scale_fit``,
    applied to the network's depth only (stereo is metric by its baseline, the oracle exact). ``grid_size``: (width, height).
    """
    photos = row_images(row)
    reference = photos[0]
    K, focal_source = intrinsics_for(
        *image_size(reference), row["focal_px"], row["cx_px"], row["cy_px"], read_exif_focal_px(reference), default_focal_factor
    )
    if "resection" in files:
        K, focal_source = resected_intrinsics(json.loads(Path(files["resection"]).read_text()), K, focal_source)
    rectification = Rectification.load(files["transform"])
    grid = FacadeGrid.of(rectification, *grid_size, K, Path(reference).name)
    info = {
        "source": source,
        "grid": list(grid_size),
        "reference_photo": Path(reference).name,
        "intrinsics": K.tolist(),
        "focal_source": focal_source,
    }
    began = time.perf_counter()
    if source == "network":
        gcps = read_gcp_list(files["gcp"])
        depth, details = network_depth(files["weights"], read_rgb(files["rectified"]), rectification, grid, gcps, photos)
        info.update(details)
    elif source == "stereo":
        from .stereo import stereo_depth

        baseline_m = float(row["stereo_baseline_m"])
        depth = grid.resample_depth(stereo_depth(read_rgb(reference), read_rgb(files["stereo_image"]), K[0, 0], baseline_m))
        info.update(stereo_image=files["stereo_image"], baseline_m=baseline_m)
    else:
        depth = grid.resample_depth(np.load(oracle_depth_path(reference)))
        info.update(oracle=str(oracle_depth_path(reference)))
    info["seconds"] = time.perf_counter() - began
    if scale_fit["enabled"] and source == "network":
        from ..resection import rejected_control_points

        rejected = rejected_control_points(json.loads(Path(files["resection"]).read_text())) if "resection" in files else []
        fit, names = fit_to_control_points(depth, grid, gcps, photos, scale_fit["with_shift"], rejected)
        depth = fit.apply(depth).astype(np.float32)
        info["scale_fit"] = scale_fit_record(fit, gcps, photos, names, rejected)
    return depth, info


def preview(depth: np.ndarray) -> np.ndarray:
    """Colour-mapped depth (h, w, 3) uint8 (viridis, near = dark), unknown = black."""
    finite = np.isfinite(depth)
    out = np.zeros(depth.shape + (3,), dtype=np.uint8)
    if finite.any():
        low, high = np.percentile(depth[finite], [1, 99])
        scaled = np.clip((depth - low) / max(high - low, 1e-6), 0, 1)
        level = np.minimum(scaled[finite] * 256, 255).astype(np.uint8)
        out[finite] = cv2.applyColorMap(level[:, None], cv2.COLORMAP_VIRIDIS)[:, 0, ::-1]
    return out
