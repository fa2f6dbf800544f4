"""The least-squares plane of a point set, the one plane fit the library shares."""

from __future__ import annotations

import numpy as np


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid (3,) and principal axes (3, 3) of points (n, 3): rows are the two in-plane
    directions (largest spread first) and the unit normal (``axes[2]``)."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise ValueError(f"a plane needs (n, 3) points with n >= 3, got {points.shape}")
    centre = points.mean(axis=0)
    return centre, np.linalg.svd(points - centre, full_matrices=False)[2]
