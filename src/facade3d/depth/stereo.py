"""Metric depth from a rectified stereo pair (OpenCV semi-global block matching).

The pair must already be rectified: the right camera is the left one moved
``baseline_m`` along its own x axis (:meth:`facade3d.camera.PinholeCamera.shifted`),
same orientation and intrinsics, so a scene point seen at column ``x`` in the
left image appears at ``x - disparity`` in the right one and
``depth = focal_px * baseline_m / disparity``.
"""

from __future__ import annotations

import logging
import math

import cv2
import numpy as np

log = logging.getLogger(__name__)

DISPARITY_SCALE = 16  # StereoSGBM returns int16 disparities with 4 fractional bits


def default_num_disparities(width: int) -> int:
    """Disparity search range for an image ``width`` pixels wide: ``width / 8`` rounded up to a multiple of 16.

    It covers depths down to ``focal_px * baseline_m / num_disparities``; for a
    60-degree horizontal field of view (``focal_px ~ 0.87 width``) that is about
    7 baselines, e.g. 2.8 m for a 0.4 m baseline, nearer than a facade photo's
    foreground usually is.
    """
    return max(16, 16 * math.ceil(width / 8 / 16))


def stereo_depth(
    left: np.ndarray,
    right: np.ndarray,
    focal_px: float,
    baseline_m: float,
    *,
    num_disparities: int | None = None,
    block_size: int = 5,
) -> np.ndarray:
    """Depth (h, w) float32, metres along the optical axis, of the left image of a rectified pair.

    left, right : (h, w, 3) or (h, w) uint8, same shape (RGB or BGR alike: both are matched the same way)
    focal_px : focal length in pixels; baseline_m : right camera's offset along the left camera's x axis, metres
    num_disparities : search range in pixels, a positive multiple of 16; None gives
        :func:`default_num_disparities`. Pixels nearer than ``focal_px * baseline_m / num_disparities``
        cannot be matched, nor can the leftmost ``num_disparities`` columns (they have no partner).
    block_size : odd matching window side, pixels.

    Matching: ``StereoSGBM`` in 3-way mode (its stripes are fixed, so the result does
    not depend on the thread count), penalties P1 = 8 c b^2, P2 = 32 c b^2 (c channels,
    b block size), left-right check within 1 pixel, uniqueness 10 %, speckle filter
    (regions under 100 pixels or varying by more than 2 pixels). The sub-pixel
    disparity (fixed point, 1/16 pixel) is used. NaN where the disparity is invalid
    (SGBM's marker, or <= 0: at infinity).
    """
    left, right = np.asarray(left), np.asarray(right)
    if left.shape != right.shape:
        raise ValueError(f"left {left.shape} and right {right.shape} images differ in shape")
    if left.dtype != np.uint8 or right.dtype != np.uint8:
        raise ValueError(f"stereo images must be uint8, got {left.dtype} and {right.dtype}")
    if left.ndim not in (2, 3) or (left.ndim == 3 and left.shape[2] != 3):
        raise ValueError(f"stereo images must be (h, w) or (h, w, 3), got {left.shape}")
    if not (focal_px > 0 and baseline_m > 0):
        raise ValueError(f"focal_px and baseline_m must be > 0, got {focal_px} and {baseline_m}")
    height, width = left.shape[:2]
    if num_disparities is None:
        num_disparities = default_num_disparities(width)
    if num_disparities <= 0 or num_disparities % 16:
        raise ValueError(f"num_disparities must be a positive multiple of 16, got {num_disparities}")
    if num_disparities >= width:
        raise ValueError(f"num_disparities {num_disparities} leaves nothing to match in an image {width} pixels wide")
    if block_size < 1 or block_size % 2 == 0:
        raise ValueError(f"block_size must be odd and >= 1, got {block_size}")
    channels = 1 if left.ndim == 2 else 3
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=num_disparities,
        blockSize=block_size,
        P1=8 * channels * block_size**2,
        P2=32 * channels * block_size**2,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    raw = matcher.compute(np.ascontiguousarray(left), np.ascontiguousarray(right))
    disparity = raw.astype(np.float32) / DISPARITY_SCALE
    valid = raw > 0
    depth = np.full((height, width), np.nan, dtype=np.float32)
    depth[valid] = (focal_px * baseline_m / disparity[valid]).astype(np.float32)
    log.debug("stereo: %dx%d, %d disparities, %.1f %% valid", width, height, num_disparities, 100.0 * valid.mean())
    return depth
