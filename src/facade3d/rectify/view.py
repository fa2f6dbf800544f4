"""One sample row's rectified view: corners (given or automatic) -> homography -> warped image."""

from __future__ import annotations

import logging

import numpy as np

from ..plane import inside_hull
from .homography import Rectification, rectify_from_corners

log = logging.getLogger(__name__)


def rectify_view(
    image: np.ndarray,
    corners: np.ndarray | None,
    *,
    size_m: tuple[float, float] | None,
    max_size: int,
    sources: dict[str, np.ndarray],
    min_confidence: float = 0.5,
    seed: int = 0,
    method: str = "corners",
    wall_points: dict[str, np.ndarray] | None = None,
    intrinsics: np.ndarray | None = None,
) -> tuple[Rectification, np.ndarray]:
    """Rectify ``image`` (h, w, 3) uint8, the photo or the mosaic the corners refer to.

    ``corners`` (4, 2) in that image's pixels (``method`` says where they came from: ``corners``
    given, ``survey`` projected), or None for automatic rectification (vanishing points),
    which needs ``size_m`` and the camera ``intrinsics`` (a known focal length) to check its corners
    in space, and raises without them, when its confidence is low, or when it leaves any of
    ``wall_points`` (name -> pixel (2,) in the same image: the control points on the facade) outside
    its quadrilateral.
    Returns the rectification and the rectified image.
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image must be (h, w, 3), got {image.shape}")
    if corners is None:
        from .auto import auto_rectify

        if size_m is None or intrinsics is None:
            missing = " and ".join(
                m
                for m, absent in (
                    ("the facade's size (width_m, height_m)", size_m is None),
                    ("a known focal length (focal_px or EXIF)", intrinsics is None),
                )
                if absent
            )
            raise ValueError(
                f"automatic rectification cannot check its corners without {missing}: on unseen facades "
                "unchecked vanishing-point corners were accepted up to 300 px off; give the facade's corners "
                "in the sample sheet, or what is missing"
            )

        found = auto_rectify(image, min_confidence=min_confidence, seed=seed, size_m=size_m, intrinsics=intrinsics)
        log.info("automatic corners %s (confidence %.2f)", np.round(found.corners, 1).tolist(), found.confidence)
        outside = [name for name, pixel in (wall_points or {}).items() if not _inside_quadrilateral(found.corners, pixel)]
        if outside:
            raise ValueError(
                f"automatic rectification (confidence {found.confidence:.2f}) leaves the control point(s) {', '.join(outside)} "
                "outside the facade it found: give the facade's corners in the sample sheet"
            )
        rectification = rectify_from_corners(found.corners, size_m, max_size, "auto", found.confidence, found.diagnostics, sources)
    else:
        height, width = image.shape[:2]
        corners = np.asarray(corners, dtype=np.float64)
        outside = (corners < -0.5).any(axis=1) | (corners[:, 0] > width - 0.5) | (corners[:, 1] > height - 0.5)
        if outside.any():
            source = " (the surveyed wall outline projected by the resected camera)" if method == "survey" else ""
            raise ValueError(
                f"corner(s) {', '.join(str(i + 1) for i in np.flatnonzero(outside))} lie outside the {width}x{height} image{source}"
            )
        rectification = rectify_from_corners(corners, size_m, max_size, method, sources=sources)
    log.info("rectified to %dx%d, metres per pixel %s", rectification.width, rectification.height, rectification.metres_per_pixel)
    return rectification, rectification.warp(image)


def _inside_quadrilateral(corners: np.ndarray, pixel: np.ndarray, margin: float = 0.02) -> bool:
    """Whether ``pixel`` lies in the quadrilateral ``corners`` (4, 2) grown by ``margin`` of its size about its centre."""
    corners = np.asarray(corners, dtype=np.float64)
    centre = corners.mean(axis=0)
    return bool(inside_hull(np.asarray(pixel, dtype=np.float64).reshape(1, 2), centre + (1 + margin) * (corners - centre))[0])
