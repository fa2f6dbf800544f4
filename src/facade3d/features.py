"""Feature identification and clearing on the labelled cloud (the paper's section 2.4).

1. Classes that are not the building (sky, road, pavement, vegetation, car, ...)
   are dropped by class index.
2. Feature candidates: points of the feature classes (window, door) together
   with points lying more than ``depth_limit_m`` behind the wall plane (a seeded
   RANSAC plane through the building points, :func:`facade3d.plane.ransac_plane`)
   — depth can show an opening the labels miss.
3. Statistical outlier removal (open3d's rule, :func:`statistical_inliers`) clears single points
   and specks.
4. Alpha shapes on the facade plane: a Delaunay triangulation of the candidates
   (grid metres), triangles with circumradius above ``alpha_radius_m`` dropped,
   connected triangles forming regions. Regions are sorted by area and those of
   at least ``min_area_fraction`` of the largest (at most ``max_regions``) are the
   features; each is an instance. The rest is cleared.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay, cKDTree

from .classes import ClassScheme
from .plane import ransac_plane

log = logging.getLogger(__name__)

FEATURE_COLOUR = (0, 0, 255)  # the paper's blue


@dataclass(frozen=True)
class FeatureSettings:
    """Thresholds of :func:`identify_features` (the ``features`` config section, plus the seed)."""

    drop_classes: tuple[str, ...] = ("various", "sky", "road", "pavement", "vegetation", "car")
    feature_classes: tuple[str, ...] = ("window", "door")
    depth_limit_m: float = 0.15
    outlier_neighbours: int = 20
    outlier_std_ratio: float = 2.0
    alpha_radius_m: float = 0.25
    min_area_fraction: float = 0.02
    max_regions: int = 50
    plane_threshold_m: float = 0.03
    seed: int = 0


def statistical_inliers(points: np.ndarray, neighbours: int, std_ratio: float) -> np.ndarray:
    """Indices (k,) of the points (n, 3) whose mean distance to their ``neighbours`` nearest (itself
    among them) is positive and below the mean of those distances plus ``std_ratio`` standard
    deviations: open3d's ``remove_statistical_outlier``, its statistics included (points of mean 0
    count in n but not in the sums), on scipy's kd-tree."""
    points = np.asarray(points, dtype=np.float64)
    if not 1 <= neighbours <= len(points):
        raise ValueError(f"neighbours must be 1..{len(points)} (the points), got {neighbours}")
    distance, _ = cKDTree(points).query(points, k=list(range(1, neighbours + 1)))
    spread = distance.mean(axis=1)
    positive = spread > 0
    centre = spread[positive].sum() / len(points)
    deviation = np.sqrt(((spread[positive] - centre) ** 2).sum() / (len(points) - 1)) if len(points) > 1 else 0.0
    return np.flatnonzero(positive & (spread < centre + std_ratio * deviation))


def alpha_regions(points_2d: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Alpha-shape regions of 2D points (n, 2): region id per point (-1 = in no kept triangle)
    and the area (m^2) of each region, largest first (ids are re-numbered by area)."""
    points_2d = np.asarray(points_2d, dtype=np.float64)
    region = np.full(len(points_2d), -1)
    if len(points_2d) < 3:
        return region, np.zeros(0)
    triangulation = Delaunay(points_2d)
    a, b, c = (points_2d[triangulation.simplices[:, k]] for k in range(3))
    ab, bc, ca = (np.linalg.norm(x - y, axis=1) for x, y in ((a, b), (b, c), (c, a)))
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        circumradius = ab * bc * ca / (4.0 * area)
    kept = np.flatnonzero((area > 0) & (circumradius <= radius))
    if not len(kept):
        return region, np.zeros(0)
    neighbours = triangulation.neighbors[kept]
    position = np.full(len(triangulation.simplices), -1)
    position[kept] = np.arange(len(kept))
    rows = np.repeat(np.arange(len(kept)), 3)
    cols = position[neighbours.ravel().clip(min=0)]
    link = (neighbours.ravel() >= 0) & (cols >= 0)
    graph = coo_matrix((np.ones(link.sum()), (rows[link], cols[link])), shape=(len(kept), len(kept)))
    count, component = connected_components(graph, directed=False)
    areas = np.bincount(component, weights=area[kept], minlength=count)
    order = np.argsort(-areas)
    rank = np.empty(count, dtype=int)
    rank[order] = np.arange(count)
    for k in range(3):
        region[triangulation.simplices[kept, k]] = rank[component]
    return region, areas[order]


def identify_features(
    cloud: np.ndarray, scheme: ClassScheme, metres_per_pixel: tuple[float, float], settings: FeatureSettings
) -> tuple[np.ndarray, dict]:
    """The cleared cloud (building and feature points) with a ``feature`` property (0 = none,
    1.. = feature region by decreasing area), feature points coloured blue; and a summary."""
    from numpy.lib import recfunctions

    dropped = np.isin(cloud["class"], [scheme.index(c) for c in settings.drop_classes])
    kept = cloud[~dropped]
    xyz = np.column_stack([kept["x"], kept["y"], kept["z"]]).astype(np.float64)
    building = kept["class"] == scheme.index("building")
    behind = np.zeros(len(kept), dtype=bool)
    if building.sum() >= 3:
        normal, offset, _ = ransac_plane(xyz[building], settings.plane_threshold_m, 500, settings.seed)
        away = -np.sign(offset) * (xyz @ normal + offset)  # distance from the wall on the side away from the camera (at 0)
        behind = away > settings.depth_limit_m
    candidate = np.isin(kept["class"], [scheme.index(c) for c in settings.feature_classes]) | behind
    index = np.flatnonzero(candidate)
    if len(index) > settings.outlier_neighbours:
        index = index[statistical_inliers(xyz[index], settings.outlier_neighbours, settings.outlier_std_ratio)]
    mx, my = metres_per_pixel
    plane_2d = np.column_stack([kept["u"][index] * mx, kept["v"][index] * my])
    region, areas = alpha_regions(plane_2d, settings.alpha_radius_m)
    keep_regions = (
        [k for k, a in enumerate(areas[: settings.max_regions]) if a >= settings.min_area_fraction * areas[0]] if len(areas) else []
    )
    feature = np.zeros(len(kept), dtype=np.int32)
    chosen = np.isin(region, keep_regions)
    feature[index[chosen]] = region[chosen] + 1
    out = recfunctions.append_fields(kept, "feature", feature, usemask=False)
    out["red"][feature > 0], out["green"][feature > 0], out["blue"][feature > 0] = FEATURE_COLOUR
    summary = {
        "points_in": int(len(cloud)),
        "dropped_classes": int(dropped.sum()),
        "candidates": int(candidate.sum()),
        "behind_wall": int(behind.sum()),
        "after_outliers": int(len(index)),
        "regions": int(len(areas)),
        "features": len(keep_regions),
        "feature_areas_m2": [round(float(a), 4) for a in areas[: len(keep_regions)]],
        "cleared_points": int(candidate.sum() - (feature > 0).sum()),
    }
    log.info("features: %s", summary)
    return out, summary
