"""Protrusion refinement on the registered cloud (the paper's section 3.4, Figures 11-12).

After registration the wall lies on the survey; each identified feature (a region
of the ``feature`` field, blue in the paper) gets its element's protrusion:

1. The survey points coded as opening outlines (``outline_codes``) that fall in the
   feature region (within ``outline_reach_m`` of one of its points, on the wall plane:
   a recess seen at an angle shows its back face shifted off the outline by its depth
   times the viewing angle's tangent) form the georeferenced outline: their convex
   hull (openings are rectangles and arches, so convex).
2. Feature points inside the outline are put on the wall plane and moved
   ``protrusion_m`` into the wall (along the plane's normal, away from the camera).
   Feature points outside the outline, and points inside it that are not feature
   points, are dropped (the paper's Figure 11); triangulation closes the gaps.
3. Hollow openings are protruded by ``hollow_offset_m`` instead (the paper's
   arbitrary value, so triangulation still closes the gaps) and flagged: the mesh
   stage removes their faces.

A feature without an outline (fewer than 3 survey points in it) is protruded as a
whole; one whose element has no protrusion is left where it is. Each case is
recorded.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.path import Path
from scipy.spatial import ConvexHull, QhullError, cKDTree

from .plane import fit_plane

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProtrusionSettings:
    """Settings of :func:`protrude_features`."""

    outline_codes: tuple[str, ...] = ("opening",)
    outline_reach_m: float = 0.25
    hollow_offset_m: float = 0.3


def protrude_features(
    xyz: np.ndarray,
    cloud: np.ndarray,
    wall: np.ndarray,
    camera_centre: np.ndarray,
    elements: pd.DataFrame,
    survey_local: np.ndarray,
    survey_codes: np.ndarray,
    settings: ProtrusionSettings,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
    """Protrude the feature regions of a registered cloud.

    xyz : (n, 3) registered points, local metres; cloud : the structured cloud (fields
    ``feature``, ``instance``); wall : (n,) bool, the points the wall plane is fitted to;
    camera_centre : (3,) local metres; elements : ``elements.csv`` rows (``instance``,
    ``element``, ``protrusion_m``, ``hollow``); survey_local : (k, 3) local metres;
    survey_codes : (k,) str.
    Returns the new points (n, 3), ``keep`` (n,) bool, ``hollow`` (n,) bool and one
    record per feature.
    """
    xyz = np.asarray(xyz, dtype=np.float64).copy()
    n = len(xyz)
    keep, hollow = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
    records: list[dict] = []
    if "feature" not in cloud.dtype.names or not (cloud["feature"] > 0).any() or wall.sum() < 3:
        return xyz, keep, hollow, records
    centre, axes = fit_plane(xyz[wall])
    towards_camera = axes[2] if (np.asarray(camera_centre) - centre) @ axes[2] > 0 else -axes[2]
    flat = (xyz - centre) @ axes[:2].T
    offset = (xyz - centre) @ towards_camera
    outline_points = np.isin(np.asarray(survey_codes).astype(str), settings.outline_codes)
    survey_flat = (np.asarray(survey_local, dtype=np.float64)[outline_points] - centre) @ axes[:2].T
    by_instance = elements.set_index("instance") if len(elements) else elements
    for feature in np.unique(cloud["feature"][cloud["feature"] > 0]):
        region = cloud["feature"] == feature
        record = _protrude_one(int(feature), region, cloud["instance"], flat, survey_flat, by_instance, settings)
        records.append(record)
        if record["status"] == "no protrusion":
            continue
        inside = record.pop("_inside")
        depth = settings.hollow_offset_m if record["hollow"] else record["protrusion_m"]
        target = region & inside
        xyz[target] -= (offset[target] + depth)[:, None] * towards_camera  # onto the wall, then into it
        outside = region & ~inside
        discard = inside & ~region & (cloud["feature"] == 0)
        keep &= ~(discard | outside)
        hollow |= target & record["hollow"]
        record.update(protruded_points=int(target.sum()), dropped_outside=int(outside.sum()), dropped_inside=int(discard.sum()))
        log.info(
            "feature %d (%s): %s, %d points protruded by %.3f m, %d dropped",
            feature,
            record["element"],
            record["status"],
            target.sum(),
            depth,
            discard.sum() + outside.sum(),
        )
    return xyz, keep, hollow, records


def _protrude_one(
    feature: int,
    region: np.ndarray,
    instances: np.ndarray,
    flat: np.ndarray,
    survey_flat: np.ndarray,
    elements: pd.DataFrame,
    settings: ProtrusionSettings,
) -> dict:
    """The element, outline and membership of one feature region."""
    ids = instances[region]
    ids = ids[ids > 0]
    record = {"feature": feature, "points": int(region.sum()), "element": None, "protrusion_m": None, "hollow": False}
    if len(ids) == 0 or int(np.bincount(ids).argmax()) not in elements.index:
        record["status"] = "no protrusion"
        return record
    row = elements.loc[int(np.bincount(ids).argmax())]
    hollow = bool(row.get("hollow", False))
    record.update(element=str(row["element"]), protrusion_m=float(row["protrusion_m"]), hollow=hollow)
    if not hollow and not np.isfinite(row["protrusion_m"]):
        record["status"] = "no protrusion"
        return record
    tree = cKDTree(flat[region])
    near = tree.query(survey_flat, distance_upper_bound=settings.outline_reach_m)[0] < np.inf if len(survey_flat) else np.zeros(0, bool)
    outline = survey_flat[near]
    record["survey_outline_points"] = int(near.sum())
    hull = _convex_hull(outline)
    if hull is None:
        record["status"] = "no survey outline: whole feature protruded"
        record["_inside"] = region.copy()
        return record
    record["status"] = "protruded inside the survey outline"
    record["outline_area_m2"] = round(float(hull.volume), 4)
    record["_inside"] = Path(outline[hull.vertices]).contains_points(flat, radius=1e-9)
    return record


def _convex_hull(points: np.ndarray) -> ConvexHull | None:
    """The convex hull of 2D points (n, 2), or None when they span no area."""
    if len(points) < 3:
        return None
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    return hull if hull.volume > 0 else None
