"""Mosaics: overlapping photos of a long facade stitched into one view.

Each photo is matched to the previous one (SIFT features, Lowe's ratio test,
RANSAC homography: a planar facade seen from two positions is related by a
homography), the homographies are chained into the first photo's frame, and
the photos are warped and feathered into one canvas. The canvas frame is the
first photo's pixel frame shifted by ``offset`` so that everything is visible.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

log = logging.getLogger(__name__)

MIN_MATCHES = 15


@dataclass(frozen=True)
class Mosaic:
    """image : (h, w, 3) uint8; homographies : photo name -> (3, 3) photo pixels -> mosaic pixels;
    offset : (2,) mosaic pixel of the first photo's (0, 0); inliers : feature matches kept per joint."""

    image: np.ndarray
    homographies: dict[str, np.ndarray]
    offset: np.ndarray
    inliers: list[int]


def _match(a: np.ndarray, b: np.ndarray, names: tuple[str, str], ratio: float, ransac_px: float) -> tuple[np.ndarray, int]:
    """Homography (3, 3) mapping photo ``b`` onto photo ``a`` and its inlier count."""
    sift = cv2.SIFT_create(nfeatures=8000, contrastThreshold=0.02)
    ka, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
    if da is None or db is None:
        raise ValueError(f"no features found in {names[0]} or {names[1]}: the photos cannot be stitched")
    pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(db, da, k=2)
    good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < ratio * n.distance]
    if len(good) < MIN_MATCHES:
        raise ValueError(f"{names[1]} overlaps {names[0]} too little to stitch ({len(good)} feature matches, {MIN_MATCHES} needed)")
    src = np.float64([kb[m.queryIdx].pt for m in good])
    dst = np.float64([ka[m.trainIdx].pt for m in good])
    homography, mask = cv2.findHomography(src, dst, cv2.RANSAC, ransac_px, maxIters=5000, confidence=0.999)
    inliers = int(mask.sum()) if mask is not None else 0
    if homography is None or inliers < MIN_MATCHES:
        raise ValueError(f"{names[1]} and {names[0]}: no consistent homography ({inliers} inliers, {MIN_MATCHES} needed)")
    return homography, inliers


def stitch(images: list[np.ndarray], names: list[str], ratio: float = 0.75, ransac_px: float = 2.0, seed: int = 0) -> Mosaic:
    """Stitch overlapping photos, given in order along the facade, into the first one's frame."""
    if len(images) != len(names) or len(images) < 2:
        raise ValueError(f"a mosaic needs at least 2 photos with names, got {len(images)} photos and {len(names)} names")
    cv2.setRNGSeed(seed)
    to_first = [np.eye(3)]
    inliers = []
    for i in range(1, len(images)):
        step, count = _match(images[i - 1], images[i], (names[i - 1], names[i]), ratio, ransac_px)
        to_first.append(to_first[-1] @ step)
        inliers.append(count)
        log.info("stitched %s onto %s: %d inliers", names[i], names[i - 1], count)
    corners = []
    for image, h in zip(images, to_first):
        rows, cols = image.shape[:2]
        box = np.array([[-0.5, -0.5], [cols - 0.5, -0.5], [cols - 0.5, rows - 0.5], [-0.5, rows - 0.5]])
        corners.append(cv2.perspectiveTransform(box[None], h)[0])
    corners = np.vstack(corners)
    low = np.floor(corners.min(axis=0) + 0.5)
    high = np.ceil(corners.max(axis=0) + 0.5)
    width, height = (high - low).astype(int)
    if width * height > 20 * sum(i.shape[0] * i.shape[1] for i in images):
        raise ValueError(f"stitching {', '.join(names)} gives a degenerate {width}x{height} canvas: the photos do not form a planar mosaic")
    shift = np.array([[1.0, 0.0, -low[0]], [0.0, 1.0, -low[1]], [0.0, 0.0, 1.0]])
    total = np.zeros((height, width, 3))
    weights = np.zeros((height, width))
    homographies = {}
    for image, name, h in zip(images, names, to_first):
        full = shift @ h
        homographies[name] = full
        inside = np.zeros(image.shape[:2], np.uint8)
        inside[1:-1, 1:-1] = 1
        feather = cv2.distanceTransform(inside, cv2.DIST_L2, 3) + 1e-3
        warped = cv2.warpPerspective(image.astype(np.float32), full, (width, height), flags=cv2.INTER_LINEAR)
        weight = cv2.warpPerspective(feather.astype(np.float32), full, (width, height), flags=cv2.INTER_LINEAR)
        total += warped * weight[..., None]
        weights += weight
    covered = weights > 0
    total[covered] /= weights[covered, None]
    return Mosaic(np.clip(np.rint(total), 0, 255).astype(np.uint8), homographies, -low, inliers)
