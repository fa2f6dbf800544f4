"""Plane fits the library shares: least squares, and a seeded RANSAC for points with outliers."""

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


def ransac_plane(
    points: np.ndarray, threshold: float, iterations: int = 500, seed: int = 0, sample: int = 4096
) -> tuple[np.ndarray, float, np.ndarray]:
    """The plane ``normal . x + offset = 0`` that most points (n, 3) lie within ``threshold`` of.

    RANSAC over ``iterations`` random point triples drawn from ``seed`` (numpy, so one seed
    gives one plane whatever the thread count: open3d's ``segment_plane`` draws on several
    threads and gave different walls between runs). Hypotheses are scored on ``sample`` of
    the points drawn from the same seed (a random subset ranks planes as all points do;
    0.05 s instead of 0.64 s on 65 536 points); the first best is refit by least squares on
    all its inliers. Returns the unit normal (3,), the offset and the inlier mask (n,).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise ValueError(f"a plane needs (n, 3) points with n >= 3, got {points.shape}")
    if threshold <= 0 or iterations < 1:
        raise ValueError(f"threshold must be > 0 and iterations >= 1, got {threshold}, {iterations}")
    rng = np.random.default_rng(seed)
    a, b, c = (points[i] for i in rng.integers(0, len(points), size=(3, iterations)))
    scored = points if len(points) <= sample else points[rng.choice(len(points), sample, replace=False)]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    valid = length > 1e-12
    if not valid.any():
        raise ValueError("the points are collinear: no plane through them")
    normals, a = normals[valid] / length[valid, None], a[valid]
    offsets = -np.einsum("ij,ij->i", normals, a)
    best = int(np.argmax((np.abs(scored @ normals.T + offsets) <= threshold).sum(axis=0)))
    inliers = np.abs(points @ normals[best] + offsets[best]) <= threshold
    centre, axes = fit_plane(points[inliers])
    return axes[2], float(-axes[2] @ centre), inliers


def plane_axes(normal: np.ndarray) -> np.ndarray:
    """(2, 3) in-plane axes of a wall plane with unit ``normal`` pointing out of the wall: s along it
    (to the right seen from outside) and t up (the plane's steepest direction)."""
    normal = np.asarray(normal, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    up /= np.linalg.norm(up)
    return np.stack([np.cross(up, normal), up])


def inside_hull(points: np.ndarray, outline: np.ndarray, margin: float = 0.0) -> np.ndarray | None:
    """Which 2D points (n, 2) lie inside the convex hull of ``outline`` (k, 2) grown by ``margin``;
    None when the outline spans no area (fewer than 3 points, or all on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        equations = ConvexHull(np.asarray(outline, dtype=np.float64)).equations
    except (QhullError, ValueError):
        return None
    with np.errstate(invalid="ignore"):
        return (np.asarray(points) @ equations[:, :2].T + equations[:, 2] <= margin).all(axis=1)


def extent_disagreement(model_st: np.ndarray, survey_st: np.ndarray) -> dict:
    """How far a model's extent on a wall plane disagrees with the survey's outline of the wall.

    model_st : (n, 2) the model's wall points, survey_st : (k, 2) the wall's survey points, both (s, t) metres on
    the plane. Per edge (left, bottom, right, top) of the two bounding boxes: ``short`` where the model stops
    inside the survey's outline, ``over`` where it reaches beyond it by more than the survey's point spacing (the
    median nearest-neighbour distance: the outermost survey points lie up to that far inside the wall's edges).
    Returns the model and survey boxes (s0, t0, s1, t1), the spacing, the per-edge disagreement and its largest
    (``disagreement_m``); NaNs with fewer than 3 points of either.
    """
    from scipy.spatial import cKDTree

    model_st, survey_st = np.asarray(model_st, dtype=np.float64), np.asarray(survey_st, dtype=np.float64)
    if len(model_st) < 3 or len(survey_st) < 3:
        return {"model_box_m": None, "survey_box_m": None, "spacing_m": float("nan"), "edges_m": None, "disagreement_m": float("nan")}
    model = np.concatenate([model_st.min(axis=0), model_st.max(axis=0)])
    survey = np.concatenate([survey_st.min(axis=0), survey_st.max(axis=0)])
    spacing = float(np.median(cKDTree(survey_st).query(survey_st, k=2)[0][:, 1]))
    outward = np.array([-1.0, -1.0, 1.0, 1.0]) * (model - survey)  # > 0: the model reaches beyond the survey's outline
    edges = np.maximum(-outward, outward - spacing).clip(min=0.0)
    return {
        "model_box_m": [round(float(v), 3) for v in model],
        "survey_box_m": [round(float(v), 3) for v in survey],
        "spacing_m": round(spacing, 3),
        "edges_m": dict(zip(("left", "bottom", "right", "top"), (round(float(v), 3) for v in edges))),
        "disagreement_m": round(float(edges.max()), 3),
    }
