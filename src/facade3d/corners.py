"""The facade corners of a sample-sheet row: four photo pixels, clockwise from top-left."""

from __future__ import annotations

import numpy as np


def parse_corners(text: str) -> np.ndarray | None:
    """``x1,y1;x2,y2;x3,y3;x4,y4`` -> (4, 2) float, or None for an empty field.

    The corners must be clockwise from top-left in image coordinates (y down),
    form a convex quadrilateral that does not cross itself, and enclose an area.
    Raises ValueError saying what is wrong.
    """
    text = (text or "").strip()
    if not text:
        return None
    parts = [p for p in text.split(";")]
    if len(parts) != 4:
        raise ValueError(f"expected 4 points 'x1,y1;x2,y2;x3,y3;x4,y4', got {len(parts)}")
    try:
        corners = np.array([[float(v) for v in p.split(",")] for p in parts], dtype=np.float64)
    except ValueError:
        raise ValueError(f"non-numeric corner in {text!r}") from None
    if corners.shape != (4, 2):
        raise ValueError(f"each corner needs exactly 2 numbers 'x,y', got {text!r}")
    if not np.isfinite(corners).all():
        raise ValueError("corners must be finite")
    edges = np.roll(corners, -1, axis=0) - corners
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    area = 0.5 * np.sum(corners[:, 0] * np.roll(corners[:, 1], -1) - np.roll(corners[:, 0], -1) * corners[:, 1])
    if (turns > 0).any() and (turns < 0).any():  # first: a crossed rectangle's signed area is zero too
        raise ValueError("corners form a self-intersecting or non-convex quadrilateral; list them clockwise from top-left")
    if abs(area) < 1.0:
        raise ValueError("corners are degenerate (the quadrilateral has no area)")
    if area < 0:
        raise ValueError("corners are counter-clockwise; list them clockwise from top-left (TL;TR;BR;BL)")
    top_left = np.argmin(corners.sum(axis=1))
    if top_left != 0:
        raise ValueError(f"the first corner must be the top-left one; point {top_left + 1} is further top-left")
    return corners
