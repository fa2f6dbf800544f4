"""Registration by resection (``registration.method: resection``, the default).

The wall comes from the survey, the relief from the depth source:

1. The reference photo's pose and the facade's wall planes come from ``resection.json``
   (:mod:`facade3d.resection`). Each wall point of the cloud (building class, outside
   every element instance, whatever the depth says) is assigned to the plane of the nearest of its survey points on the grid
   and placed where its pixel's ray meets that plane: exact up to the survey's noise,
   whatever the depth map says.
2. The depth source supplies the relief of every other point: the depth is scaled so
   the wall pixels' depths agree with the planes (the median ratio), a plane is fitted
   to the scaled wall points (seeded RANSAC), and each point's signed offset behind it
   (metres along the normal, recess positive) moves its ray's cut with the survey plane
   by as much into the wall. Rays are never averaged: each pixel keeps the surface it sees.
3. Openings. Where the survey outlines openings on a wall (:mod:`facade3d.openings`), they
   are the only openings there: a pixel is an opening's when its ray meets the wall inside
   the outline (a recess is seen only through its hole), every other pixel is wall whatever
   the segmentation says. The recess depth is the survey's back-face points' median, else
   the reveal's (the elements stage measured it from the photo, :mod:`facade3d.reveal`, for the
   element most of the outline's points belong to), else the back-face mode of the depth's
   relief inside the outline, and each ray meets the back
   face or a reveal of that prism. Without surveyed outlines the segmentation's elements
   are the openings and keep the depth's relief (scaled to a surveyed back face where the
   elements stage found one); an opening-labelled point that no element claims (a blob under
   ``min_area_px``, a column the profile cuts dropped) is wall, as the elements stage judged
   it; an element covering more than ``max_opening_share`` of the facade is wall the
   segmentation mistook, and stays on the wall. Hollow openings (deeper than ``hollow_depth_m``) are put
   ``hollow_offset_m`` in and flagged for the mesh to cut.
   Raised features (survey codes ``raised_codes``: ledges, string courses, pilasters) put
   the wall pixels inside the rectangle their points span that far proud of the wall.
4. Points whose cut with the wall plane falls beyond the survey's extent of that wall
   (the convex hull of its points grown by ``extent_margin_m``) are dropped; the share
   of wall points inside it is the coverage. The registration is converged when the
   resection converged, the coverage reaches ``min_coverage``, the model's extent on each
   wall agrees with the survey's outline of it within ``extent_tolerance_m``
   (:func:`facade3d.plane.extent_disagreement`, recorded under ``extent``) and the check
   points' 3D RMS is within ``check_tolerance_m``; the reasons are recorded.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from .classes import ETRIMS
from .crs import LocalOrigin
from .elements import back_face_depth
from .openings import outline_on_plane_m, prism_relief, surveyed_openings, surveyed_raised
from .plane import extent_disagreement, inside_hull, plane_axes, ransac_plane
from .resection import WallPlane, check_points_problem, load_resection, rays_plane

log = logging.getLogger(__name__)

OUTLINE_MARGIN_M = 0.02  # a pixel whose ray meets the wall this close outside a surveyed outline is still the opening's


def _plane_of_points(uv: np.ndarray, plane_pixels: list[np.ndarray]) -> np.ndarray:
    """Index (n,) of the plane each grid pixel belongs to: that of the nearest survey point of a plane on the grid."""
    if sum(len(p) > 0 for p in plane_pixels) <= 1:
        return np.full(len(uv), max(range(len(plane_pixels)), key=lambda k: len(plane_pixels[k])), dtype=int)
    owners = np.concatenate([np.full(len(p), k) for k, p in enumerate(plane_pixels)])
    tree = cKDTree(np.vstack([p.reshape(-1, 2) for p in plane_pixels]))
    return owners[tree.query(uv)[1]]


def _revealed(instances: np.ndarray, elements: pd.DataFrame | None) -> pd.Series | None:
    """The elements.csv row whose protrusion the reveal measured (``protrusion_source`` reveal) of the element
    most of an opening's points (their ``instances``) belong to; None if there is none."""
    if elements is None or not len(elements) or "protrusion_source" not in elements:
        return None
    ids, counts = np.unique(instances[instances > 0], return_counts=True)
    if not len(ids):
        return None
    rows = elements[(elements["instance"] == int(ids[np.argmax(counts)])) & (elements["protrusion_source"] == "reveal")]
    return rows.iloc[0] if len(rows) else None


def _inside_extent(points: np.ndarray, plane: WallPlane, outline: np.ndarray, margin_m: float) -> np.ndarray:
    """Which points (n, 3) on ``plane`` lie inside the convex hull of ``outline`` (k, 3) grown by ``margin_m``
    (all of them when the outline spans no area)."""
    axes = plane_axes(plane.normal)
    inside = inside_hull((points - plane.centre) @ axes.T, (outline - plane.centre) @ axes.T, margin_m)
    return np.ones(len(points), dtype=bool) if inside is None else inside


def _extent_reason(entry: dict, tolerance_m: float) -> str:
    """Why a wall's model extent (an :func:`facade3d.plane.extent_disagreement` entry) fails its survey outline."""
    worst = max(entry["edges_m"], key=entry["edges_m"].get)
    return (
        f"the model's extent on wall plane {entry['plane']} (s, t box {entry['model_box_m']} m) disagrees with the survey's outline "
        f"({entry['survey_box_m']} m, points {entry['spacing_m']} m apart) by {entry['disagreement_m']:.2f} m at its {worst} edge "
        f"(tolerance {tolerance_m} m): wrong corners, scale or frame?"
    )


def register_on_walls(
    cloud: np.ndarray, grid, resection: dict, survey: pd.DataFrame, elements: pd.DataFrame | None, settings, hollow_depth_m: float = 2.0
) -> tuple[np.ndarray, dict, LocalOrigin]:
    """Registered cloud (x/y/z local float32 around the returned origin, plus ``hollow``) and its record.

    cloud : the facade's feature cloud (camera frame of the depth stage, fields u, v); grid : its FacadeGrid;
    resection : the ``resection.json`` record; survey : survey DataFrame (campaign CRS);
    elements : ``elements.csv`` (None: openings are not treated); settings : RegistrationSettings;
    hollow_depth_m : openings deeper than this are hollow (``elements.hollow_depth_m``).
    """
    camera, planes = load_resection(resection)
    origin = LocalOrigin(tuple(float(resection["local_origin"][k]) for k in "ENH"))
    grid = replace(grid, intrinsics=camera.intrinsics)
    uv = np.column_stack([cloud["u"], cloud["v"]]).astype(np.float64)
    rays = grid.rays(uv)
    survey_local = origin.to_local(survey[["E", "N", "H"]].to_numpy())
    by_id = dict(zip(survey["id"].astype(str), survey_local))
    plane_points = [np.array([by_id[i] for i in p.point_ids if i in by_id]).reshape(-1, 3) for p in planes]
    reference = resection["reference_photo"]
    plane_pixels = [grid.from_photo(reference, camera.project(points)[0]) for points in plane_points]
    owner = _plane_of_points(uv, plane_pixels)

    wall = (cloud["class"] == ETRIMS.index("building")) & (cloud["instance"] == 0)  # depth-only features stay on the survey's wall
    depth_z = np.asarray(cloud["z"], dtype=np.float64)  # depth along the optical axis
    on_wall = np.full((len(cloud), 3), np.nan)
    for k, plane in enumerate(planes):
        mine = owner == k
        on_wall[mine] = rays_plane(camera, rays[mine], plane)
    wall_z = camera.to_camera(np.nan_to_num(on_wall))[:, 2]
    wall_z[~np.isfinite(on_wall).all(axis=1)] = np.nan
    usable = wall & np.isfinite(wall_z) & np.isfinite(depth_z) & (depth_z > 0)
    if usable.sum() < max(3, 0.05 * len(cloud)):
        log.warning(
            "only %d wall point(s) in the cloud (see labels_rgb.png): the depth's scale and wall plane are fitted to every point",
            usable.sum(),
        )
        usable = np.isfinite(wall_z) & np.isfinite(depth_z) & (depth_z > 0)
    if usable.sum() < 3:
        raise ValueError(
            f"only {int(usable.sum())} wall point(s) (class building, no feature) meet a wall plane: the segmentation found no "
            "wall (see labels_rgb.png), or the wall planes are not in view"
        )
    scale = float(np.median(wall_z[usable] / depth_z[usable]))
    scaled = scale * depth_z[:, None] * rays  # the depth source's points, scaled to the survey wall (camera frame)
    relief = np.zeros(len(cloud))
    relief_planes = []
    flats = [(on_wall - plane.centre) @ plane_axes(plane.normal).T for plane in planes]  # each point's cut with each plane, in its (s, t)
    for k, plane in enumerate(planes):
        mine = owner == k
        fitted = usable & mine
        if fitted.sum() >= 3:
            normal, offset, inliers = ransac_plane(scaled[fitted], settings.relief_inlier_m, seed=settings.seed)
            normal, offset = (normal, offset) if offset < 0 else (-normal, -offset)  # normal away from the camera (into the wall)
            relief[mine] = scaled[mine] @ normal + offset
            relief_planes.append({"plane": k, "wall_points": int(fitted.sum()), "inliers": int(inliers.sum())})
        else:
            camera_plane_normal = camera.rotation @ -plane.normal
            relief[mine] = scaled[mine] @ camera_plane_normal - (camera.rotation @ (plane.centre - camera.center)) @ camera_plane_normal
            relief_planes.append({"plane": k, "wall_points": int(fitted.sum()), "inliers": 0})
    relief[wall] = 0.0
    relief = np.nan_to_num(relief, nan=0.0)

    hollow = np.zeros(len(cloud), dtype=bool)
    directions = rays @ camera.rotation  # camera -> world
    codes = survey["code"].to_numpy().astype(str)
    openings, surveyed_planes = [], set()
    for k, plane in enumerate(planes):
        mine = owner == k
        found = surveyed_openings(
            survey_local,
            codes,
            plane.centre,
            plane.normal,
            settings.outline_codes,
            outline_on_plane_m(settings.relief_inlier_m),
            settings.outline_link_m,
        )
        if not found:
            continue
        surveyed_planes.add(k)
        which = np.full(len(cloud), -1)
        for j, opening in enumerate(found):
            which[mine & (which < 0) & opening.contains(flats[k], OUTLINE_MARGIN_M)] = j
        relief[mine & (which < 0)] = 0.0  # outside every surveyed opening: the wall, whatever the labels say
        for j, opening in enumerate(found):
            inside = mine & (which == j)
            depth, source = opening.depth_m, f"survey ({opening.back_points} back-face points)"
            revealed = None if np.isfinite(depth) else _revealed(cloud["instance"][inside], elements)
            if revealed is not None:
                depth, source = float(revealed["protrusion_m"]), f"reveal ({revealed['element']} in elements.csv)"
            elif not np.isfinite(depth) and inside.sum() >= 10:
                depth, source = back_face_depth(relief[inside])[0], "depth (back-face mode inside the surveyed outline)"
            entry = {"element": opening.name, "points": int(inside.sum()), "source": source, "protrusion_m": round(float(depth), 4)}
            if np.isfinite(depth) and depth > hollow_depth_m:
                relief[inside] = settings.hollow_offset_m
                hollow |= inside
                entry["treatment"] = f"hollow: {settings.hollow_offset_m} m in, cut from the mesh"
            elif np.isfinite(depth) and depth > 0:
                relief[inside] = prism_relief(
                    on_wall[inside], directions[inside], plane.normal, plane.centre, replace(opening, depth_m=float(depth))
                )
                entry["treatment"] = "recess from the surveyed outline: each ray meets the back face or a reveal"
            else:
                relief[inside] = 0.0
                entry["treatment"] = "no recess measured: on the wall"
            openings.append(entry)
    unsurveyed = ~np.isin(owner, list(surveyed_planes))  # points whose relief the segmentation's elements decide
    if elements is not None and settings.protrude:
        claimed = np.isin(cloud["instance"], elements.get("instance", pd.Series(dtype=int)).to_numpy(dtype=int))
        relief[~claimed & unsurveyed] = 0.0  # the elements stage found no opening there
    raised_records = []
    for k, plane in enumerate(planes):
        mine = owner == k
        for feature in surveyed_raised(survey_local, codes, plane.centre, plane.normal, settings.raised_codes):
            on_it = mine & (relief == 0.0) & feature.contains(flats[k])  # on the wall plane, not in an opening
            relief[on_it] = -feature.proud_m
            raised_records.append(
                {
                    "plane": k,
                    "box_m": [round(v, 3) for v in feature.box],
                    "proud_m": round(feature.proud_m, 4),
                    "survey_points": feature.points,
                    "wall_points": int(on_it.sum()),
                }
            )
    if elements is not None and len(elements) and settings.protrude:
        for _, element in elements.iterrows():
            inside = (cloud["instance"] == int(element["instance"])) & unsurveyed
            if "feature" in cloud.dtype.names:
                inside &= cloud["feature"] > 0
            if not inside.any():
                continue
            entry = {"element": element["element"], "points": int(inside.sum()), "source": element.get("protrusion_source", "depth")}
            share = float(element["area_px"]) / (grid.shape[0] * grid.shape[1])
            if share > settings.max_opening_share:  # no opening covers that much of a wall: the segmentation took wall for it
                relief[inside] = 0.0
                entry["treatment"] = (
                    f"covers {share:.0%} of the facade (over {settings.max_opening_share:.0%}): not an opening, on the wall"
                )
                log.warning(
                    "%s covers %.0f%% of the facade: taken for wall, not an opening (see labels_rgb.png)", element["element"], 100 * share
                )
            elif bool(element["hollow"]):
                relief[inside] = settings.hollow_offset_m
                hollow |= inside
                entry["treatment"] = f"hollow: {settings.hollow_offset_m} m in, cut from the mesh"
            elif (
                entry["source"] == "survey"
                and np.isfinite(element.get("depth_protrusion_m", np.nan))
                and element["depth_protrusion_m"] > 0.01
            ):
                factor = float(element["protrusion_m"]) / float(element["depth_protrusion_m"])
                relief[inside] *= factor
                entry["treatment"] = f"relief scaled by {factor:.3f} to the surveyed back face"
            else:
                entry["treatment"] = "relief from the depth source"
            openings.append(entry)

    points = np.full((len(cloud), 3), np.nan)
    extent = np.zeros(len(cloud), dtype=bool)
    for k, plane in enumerate(planes):
        mine = owner == k
        points[mine] = rays_plane(camera, rays[mine], plane, relief[mine])
        outline = plane_points[k] if len(plane_points[k]) >= 3 else None
        extent[mine] = _inside_extent(on_wall[mine], plane, outline, settings.extent_margin_m) if outline is not None else True
    keep = np.isfinite(points).all(axis=1) & extent
    coverage = float(extent[wall].mean()) if wall.any() else 0.0
    extents = []
    for k, plane in enumerate(planes):
        if len(plane_points[k]) >= 3:
            survey_st = (plane_points[k] - plane.centre) @ plane_axes(plane.normal).T
            extents.append({"plane": k, **extent_disagreement(flats[k][(owner == k) & wall & keep], survey_st)})

    reasons = []
    pose = resection["photos"][reference]
    if not pose["converged"]:
        reasons.append(f"the resection did not converge ({pose['reason']})")
    if coverage < settings.min_coverage:
        reasons.append(
            f"only {coverage:.0%} of the wall points lie within the survey's extent of the wall (minimum {settings.min_coverage:.0%}): "
            "the photo's wall and the survey disagree (wrong corners or segmentation?)"
        )
    for entry in extents:
        if entry["disagreement_m"] > settings.extent_tolerance_m:
            reasons.append(_extent_reason(entry, settings.extent_tolerance_m))
    check_problem = check_points_problem(resection["check_accuracy"], settings.check_tolerance_m)
    if check_problem:
        reasons.append(check_problem)
    converged = not reasons
    reason = "; ".join(reasons) or (
        f"resected from {pose['points_used']} control points ({pose['rms_px']:.2f} px RMS); "
        f"{coverage:.0%} of the wall within the survey's extent"
    )
    if not converged:
        log.warning("registration not converged: %s", reason)
        if settings.on_no_convergence == "fail":
            raise RuntimeError(f"registration did not converge: {reason}")

    registered = np.empty(int(keep.sum()), dtype=cloud.dtype.descr + [("hollow", "u1")])
    for name in cloud.dtype.names:
        registered[name] = cloud[name][keep]
    registered["hollow"] = hollow[keep]
    registered["x"], registered["y"], registered["z"] = points[keep].astype(np.float32).T
    controls = [{"name": p["name"], "residual_m": p["error_m"], "used": p["used"]} for p in resection["control_points"]]
    used_errors = np.array([p["error_m"] for p in resection["control_points"] if p["used"]]).reshape(-1, 3)
    record = {
        "method": "resection",
        "crs": resection["crs"],
        "local_origin": resection["local_origin"],
        "coordinates": "x, y, z of cloud_registered.ply are campaign CRS minus local_origin (float32 metres)",
        "camera_centre_local": camera.center.tolist(),
        "camera": pose,
        "control_points": controls,
        "control_rms_m": float(np.sqrt((used_errors**2).sum(axis=1).mean())) if len(used_errors) else None,
        "rejected_control_points": [p["name"] for p in resection["control_points"] if not p["used"]],
        "unused_control_points": resection["unused_control_points"],
        "check_points": [{"name": p["name"], "error_m": p["error_m"]} for p in resection["check_points"]],
        "check_accuracy": resection["check_accuracy"],
        "wall_planes": [{k: v for k, v in p.items() if k != "point_ids"} for p in resection["wall_planes"]],
        "relief": {"depth_scale": scale, "planes": relief_planes, "inlier_m": settings.relief_inlier_m},
        "points": {
            "in": int(len(cloud)),
            "kept": int(keep.sum()),
            "beyond_survey_extent": int((~extent).sum()),
            "no_intersection": int((~np.isfinite(points).all(axis=1)).sum()),
        },
        "survey_points_on_facade": int(sum(len(p) for p in plane_points)),
        "survey_coverage": round(coverage, 4),
        "extent": extents,
        "refinement": {"converged": converged, "reason": reason, "iterations": []},
        "converged": converged,
        "protrusions": openings,
        "raised_features": raised_records,
    }
    return registered, record, origin
