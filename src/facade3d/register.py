"""Georeferencing the facade cloud on the survey.

1. Similarity from control points: each control point's grid pixel, back-projected
   with the facade's depth, is paired with its surveyed coordinates (local metres
   around a :class:`LocalOrigin` of the campaign CRS); scale, rotation and
   translation follow by Umeyama's closed form. ``robust`` tries every triple of
   control points (RANSAC, exhaustive and so deterministic for the few control
   points a facade has), keeps the largest set agreeing within ``inlier_m`` and
   names the points it rejects. Check points never take part; their errors are the
   accuracy report (mean, sigma, RMS, CE90 and LE90 after the NSSDA: 2.1460 x the
   horizontal RMSE per axis, 1.6449 x the vertical RMSE).
2. Refinement (the paper's point-to-surface iteration): the facade's survey points
   are triangulated on the facade plane; every wall point that the surface covers is
   moved along the surface normal by its signed distance to it. Points of raised
   features (``raised_codes``: ledges) get a surface of their own, onto which the wall
   points it covers are moved afterwards, so the wall between them and the wall
   survey points is not bent towards them. The loop stops when
   the largest distance changes by less than ``tolerance`` (relative) between two
   iterations, when it grows (divergence), or after ``max_iterations``; the reason
   and ``converged`` are recorded. A refinement whose wall extent disagrees with the
   survey's outline by more than ``extent_tolerance_m`` is not converged.
3. Protrusions (:mod:`facade3d.protrusion`): each feature region is put on the wall
   and moved its element's protrusion into it inside the survey's outline of the
   opening; hollow openings are flagged (field ``hollow``) for the mesh to cut out.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay

from .cloud import wall_mask
from .gcp import MIN_CONTROL_POINTS
from .plane import extent_disagreement, fit_plane
from .protrusion import ProtrusionSettings, protrude_features
from .resection import accuracy, check_points_problem

log = logging.getLogger(__name__)

ON_SURFACE_M = 1e-4  # distances below this count as on the survey surface


@dataclass(frozen=True)
class Similarity:
    """x' = scale * R x + t; rotation (3, 3), translation (3,)."""

    scale: float
    rotation: np.ndarray
    translation: np.ndarray

    def apply(self, points: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(points, dtype=np.float64) @ self.rotation.T + self.translation

    def as_dict(self) -> dict:
        return {"scale": self.scale, "rotation": self.rotation.tolist(), "translation": self.translation.tolist()}


def umeyama(source: np.ndarray, target: np.ndarray) -> Similarity:
    """Least-squares similarity mapping source (n, 3) onto target (n, 3) (Umeyama 1991).

    ValueError for fewer than 3 points or points on one line.
    """
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 3:
        raise ValueError(f"source and target must be the same (n, 3), got {source.shape} and {target.shape}")
    if len(source) < MIN_CONTROL_POINTS:
        raise ValueError(f"{len(source)} control point(s); a similarity needs at least {MIN_CONTROL_POINTS}")
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    xs, xt = source - mu_s, target - mu_t
    singular = np.linalg.svd(xs, compute_uv=False)
    if singular[1] < 1e-6 * max(singular[0], 1e-12):
        raise ValueError("the control points are collinear: no rotation about their line can be found")
    u, d, vt = np.linalg.svd(xt.T @ xs / len(source))
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rotation = u @ sign @ vt
    scale = float(np.trace(np.diag(d) @ sign) / (xs**2).sum(axis=1).mean())
    return Similarity(scale, rotation, mu_t - scale * rotation @ mu_s)


def robust_similarity(source: np.ndarray, target: np.ndarray, inlier_m: float) -> tuple[Similarity, np.ndarray]:
    """Similarity from the largest subset of points agreeing within ``inlier_m`` (every triple tried)."""
    best = np.ones(len(source), dtype=bool)
    best_count, best_error = -1, np.inf
    for triple in itertools.combinations(range(len(source)), 3):
        try:
            guess = umeyama(source[list(triple)], target[list(triple)])
        except ValueError:
            continue
        error = np.linalg.norm(guess.apply(source) - target, axis=1)
        inliers = error <= inlier_m
        count, total = int(inliers.sum()), float(error[inliers].sum())
        if count > best_count or (count == best_count and total < best_error):
            best, best_count, best_error = inliers, count, total
    if best_count < MIN_CONTROL_POINTS:
        raise ValueError(f"no 3 control points agree within {inlier_m} m")
    return umeyama(source[best], target[best]), best


@dataclass
class Refinement:
    """Outcome of the point-to-surface iteration."""

    converged: bool
    reason: str
    iterations: list[dict] = field(default_factory=list)


class SurveySurface:
    """The facade's survey points triangulated on their best-fit plane (2.5D Delaunay)."""

    def __init__(self, points: np.ndarray, max_edge_m: float = 3.0) -> None:
        import open3d as o3d

        points = np.asarray(points, dtype=np.float64)
        if len(points) < 3:
            raise ValueError(f"{len(points)} survey point(s) on the facade; a surface needs 3")
        self.centre, axes = fit_plane(points)
        self.axes = axes[:2]
        flat = (points - self.centre) @ self.axes.T
        self._delaunay = Delaunay(flat)
        triangles = self._delaunay.simplices
        edges = np.stack([np.linalg.norm(flat[triangles[:, i]] - flat[triangles[:, (i + 1) % 3]], axis=1) for i in range(3)], axis=1)
        self._kept = edges.max(axis=1) <= max_edge_m  # no long slivers across gaps in the survey
        self.triangles = triangles[self._kept]
        self.vertices = points
        mesh = o3d.t.geometry.TriangleMesh()
        mesh.vertex.positions = o3d.core.Tensor(points.astype(np.float32))
        mesh.triangle.indices = o3d.core.Tensor(self.triangles.astype(np.int32))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(mesh)
        a, b, c = (points[self.triangles[:, k]] for k in range(3))
        normals = np.cross(b - a, c - a)
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        self.normals = normals

    def covers(self, points: np.ndarray) -> np.ndarray:
        """Which points project onto a triangle of the surface (on the facade plane)."""
        flat = (np.asarray(points) - self.centre) @ self.axes.T
        simplex = self._delaunay.find_simplex(flat)
        return (simplex >= 0) & self._kept[np.maximum(simplex, 0)]

    def signed_distance(self, points: np.ndarray, towards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (n,) of points to the surface and the normal (n, 3) used, oriented
        so that positive is on the side of ``towards`` (the camera)."""
        import open3d as o3d

        query = o3d.core.Tensor(np.asarray(points, dtype=np.float32))
        closest = self.scene.compute_closest_points(query)
        ids = closest["primitive_ids"].numpy().astype(np.int64)
        nearest = closest["points"].numpy().astype(np.float64)
        normals = self.normals[ids]
        flip = np.einsum("ij,ij->i", normals, towards - nearest) < 0
        normals[flip] *= -1
        return np.einsum("ij,ij->i", points - nearest, normals), normals


def refine(
    points: np.ndarray,
    movable: np.ndarray,
    surface: SurveySurface,
    camera_centre: np.ndarray,
    tolerance: float = 0.005,
    max_iterations: int = 20,
) -> tuple[np.ndarray, Refinement]:
    """Move ``movable`` points (n,) bool onto the survey surface, iterating as the paper does."""
    points = np.asarray(points, dtype=np.float64).copy()
    moving = movable & surface.covers(points)
    outcome = Refinement(False, "max_iterations")
    previous = None
    for iteration in range(1, max_iterations + 1):
        distance, normals = surface.signed_distance(points[moving], camera_centre)
        largest = float(np.abs(distance).max()) if len(distance) else 0.0
        outcome.iterations.append(
            {
                "iteration": iteration,
                "points": int(moving.sum()),
                "max_abs_m": largest,
                "mean_abs_m": float(np.abs(distance).mean()) if len(distance) else 0.0,
                "rms_m": float(np.sqrt(np.mean(distance**2))) if len(distance) else 0.0,
            }
        )
        if largest <= ON_SURFACE_M:
            outcome.converged, outcome.reason = True, f"every point within {ON_SURFACE_M * 1000:g} mm of the surface"
            break
        if previous is not None and largest > previous * (1 + tolerance):
            outcome.reason = "diverged: the largest distance grew"
            break
        if previous is not None and abs(previous - largest) <= tolerance * previous:
            outcome.converged, outcome.reason = True, f"largest distance changed by <= {tolerance:.1%}"
            break
        points[moving] -= distance[:, None] * normals
        previous = largest
    if not outcome.converged:
        log.warning("refinement did not converge: %s after %d iterations", outcome.reason, len(outcome.iterations))
    return points, outcome


@dataclass(frozen=True)
class RegistrationSettings:
    """Settings of :func:`register_facade` (the ``registration`` config section)."""

    method: str = "resection"
    robust: bool = True
    inlier_m: float = 0.25
    tolerance: float = 0.005
    max_iterations: int = 20
    survey_distance_m: float = 0.2
    raised_codes: tuple[str, ...] = ("ledge",)
    raised_max_edge_m: float = 1.0
    min_coverage: float = 0.5
    on_no_convergence: str = "warn"
    protrude: bool = True
    outline_codes: tuple[str, ...] = ("opening",)
    outline_reach_m: float = 0.25
    hollow_offset_m: float = 0.3
    relief_inlier_m: float = 0.05
    outline_link_m: float = 0.6
    max_opening_share: float = 0.25
    extent_margin_m: float = 0.75
    check_tolerance_m: float = 0.05
    extent_tolerance_m: float = 0.25
    seed: int = 0


def register_facade(
    cloud: np.ndarray, grid, depth: np.ndarray, gcps, survey, photos: list[str], campaign_crs, settings: RegistrationSettings, elements=None
):
    """Registered cloud (structured, x/y/z local float32 around the returned origin, plus ``hollow``) and the record.

    cloud : the facade's feature cloud (camera frame); grid : its FacadeGrid; depth : (h, w) grid depth;
    gcps : GcpList; survey : survey DataFrame (campaign CRS); campaign_crs : pyproj CRS;
    elements : the ``elements.csv`` table, for the protrusions (none: no protrusion step).
    """
    from .crs import LocalOrigin, crs_label, transform_points
    from .depth.facade import control_points_on_grid
    from .depth.scale import sample_depth

    pairs, unused = {}, []
    for role, of_photo in (("control", gcps.controls), ("check", gcps.checks)):
        pixels, geo, names = control_points_on_grid(grid, gcps, photos, role)
        camera = sample_depth(depth, pixels)[:, None] * grid.rays(pixels) if len(names) else np.zeros((0, 3))
        usable = np.isfinite(camera).all(axis=1)
        pairs[role] = (camera[usable], transform_points(geo[usable], gcps.crs, campaign_crs), [n for n, u in zip(names, usable) if u])
        unused += [
            {"name": n, "role": role, "reason": "no depth at its pixel (sky, or a hole in depth.npy)"}
            for n, u in zip(names, usable)
            if not u
        ]
        in_photos = [p.name for photo in photos for p in of_photo(Path(photo).name)]
        unused += [
            {"name": n, "role": role, "reason": "outside the facade's grid (beyond its corners)"} for n in in_photos if n not in names
        ]
    source, target_campaign, names = pairs["control"]
    origin = LocalOrigin.around(survey[["E", "N", "H"]].to_numpy())
    target = origin.to_local(target_campaign)
    robust_note = ""
    similarity, inliers = None, np.ones(len(names), dtype=bool)
    if settings.robust and len(names) > MIN_CONTROL_POINTS:
        try:
            similarity, inliers = robust_similarity(source, target, settings.inlier_m)
        except ValueError as exc:
            robust_note = f"{exc}: all control points used"
            log.warning("robust fit: %s", robust_note)
    if similarity is None:
        similarity = umeyama(source, target)
    rejected = [n for n, keep in zip(names, inliers) if not keep]
    if rejected:
        log.warning("control point(s) rejected as inconsistent: %s", ", ".join(rejected))
    residuals = similarity.apply(source) - target
    check_source, check_target, check_names = pairs["check"]
    check_errors = similarity.apply(check_source) - origin.to_local(check_target) if len(check_names) else np.zeros((0, 3))

    xyz = similarity.apply(np.column_stack([cloud["x"], cloud["y"], cloud["z"]]))
    survey_local = origin.to_local(survey[["E", "N", "H"]].to_numpy())
    wall = wall_mask(cloud)
    if wall.sum() < 3:
        raise ValueError(
            f"only {int(wall.sum())} wall point(s) (class building, no feature) in the cloud: the segmentation found no wall "
            "(see labels_rgb.png); no plane to refine on"
        )
    centre, axes = fit_plane(xyz[wall])
    normal = axes[2]
    near = np.abs((survey_local - centre) @ normal) <= settings.survey_distance_m
    low, high = xyz[wall].min(axis=0) - 0.5, xyz[wall].max(axis=0) + 0.5
    near &= ((survey_local >= low) & (survey_local <= high)).all(axis=1)
    coverage = 0.0
    raised = near & np.isin(survey["code"].to_numpy().astype(str), settings.raised_codes)
    raised_points = 0
    camera_centre = similarity.apply(np.zeros((1, 3)))[0]
    if (near & ~raised).sum() >= 3:
        surface = SurveySurface(survey_local[near & ~raised])
        refined, outcome = refine(xyz, wall, surface, camera_centre, settings.tolerance, settings.max_iterations)
        if raised.sum() >= 3:  # ledges: their own surface, so the wall beside them stays flat
            ledges = SurveySurface(survey_local[raised], max_edge_m=settings.raised_max_edge_m)
            on_ledge = wall & ledges.covers(refined)
            refined[on_ledge], _ = refine(
                refined[on_ledge],
                np.ones(int(on_ledge.sum()), dtype=bool),
                ledges,
                camera_centre,
                settings.tolerance,
                settings.max_iterations,
            )
            raised_points = int(on_ledge.sum())
        coverage = float(surface.covers(xyz[wall]).mean()) if wall.any() else 0.0
        if coverage < settings.min_coverage:
            outcome = Refinement(
                False,
                f"the survey surface covers only {coverage:.0%} of the wall points (minimum {settings.min_coverage:.0%}): "
                "the cloud does not match the survey (a distorted or wrongly rectified photo?)",
                outcome.iterations,
            )
            log.warning("refinement not converged: %s", outcome.reason)
        extent = extent_disagreement((refined[wall] - centre) @ axes[:2].T, (survey_local[near & ~raised] - centre) @ axes[:2].T)
        if outcome.converged and extent["disagreement_m"] > settings.extent_tolerance_m:
            outcome = Refinement(
                False,
                f"the model's extent on the wall (box {extent['model_box_m']} m) disagrees with the survey's outline "
                f"({extent['survey_box_m']} m) by {extent['disagreement_m']:.2f} m (tolerance {settings.extent_tolerance_m} m)",
                outcome.iterations,
            )
            log.warning("refinement not converged: %s", outcome.reason)
    else:
        refined = xyz
        extent = extent_disagreement(np.zeros((0, 2)), np.zeros((0, 2)))
        outcome = Refinement(
            False,
            f"only {int(near.sum())} survey point(s) lie within {settings.survey_distance_m} m of the registered facade: no surface to refine on",
        )
        log.warning("refinement skipped: %s", outcome.reason)
    check_problem = check_points_problem(accuracy(check_errors), settings.check_tolerance_m)
    if outcome.converged and check_problem:
        outcome = Refinement(False, check_problem, outcome.iterations)
        log.warning("registration not converged: %s", check_problem)
    if not outcome.converged and settings.on_no_convergence == "fail":
        raise RuntimeError(f"registration refinement did not converge: {outcome.reason}")
    keep, hollow, protrusions = np.ones(len(cloud), dtype=bool), np.zeros(len(cloud), dtype=bool), []
    if settings.protrude and elements is not None:
        protrusion = ProtrusionSettings(tuple(settings.outline_codes), settings.outline_reach_m, settings.hollow_offset_m)
        refined, keep, hollow, protrusions = protrude_features(
            refined, cloud, wall, camera_centre, elements, survey_local[near], survey["code"].to_numpy()[near], protrusion
        )
    registered = np.empty(int(keep.sum()), dtype=cloud.dtype.descr + [("hollow", "u1")])
    for name in cloud.dtype.names:
        registered[name] = cloud[name][keep]
    registered["hollow"] = hollow[keep]
    local = refined[keep].astype(np.float32)
    registered["x"], registered["y"], registered["z"] = local.T
    record = {
        "crs": crs_label(campaign_crs),
        "method": "similarity",
        "local_origin": origin.as_dict(),
        "coordinates": "x, y, z of cloud_registered.ply are campaign CRS minus local_origin (float32 metres)",
        "camera_centre_local": camera_centre.tolist(),
        "similarity": similarity.as_dict(),
        "control_points": [{"name": n, "residual_m": r.tolist(), "used": bool(k)} for n, r, k in zip(names, residuals, inliers)],
        "control_rms_m": float(np.sqrt((residuals[inliers] ** 2).sum(axis=1).mean())),
        "rejected_control_points": rejected,
        "unused_control_points": unused,
        "robust_fit": robust_note or ("used" if settings.robust else "off"),
        "check_points": [{"name": n, "error_m": e.tolist()} for n, e in zip(check_names, check_errors)],
        "check_accuracy": accuracy(check_errors),
        "survey_points_on_facade": int(near.sum()),
        "survey_coverage": round(coverage, 4),
        "extent": extent,
        "raised_points": raised_points,
        "refinement": {
            "converged": outcome.converged,
            "reason": outcome.reason,
            "iterations": outcome.iterations,
            "tolerance": settings.tolerance,
            "max_iterations": settings.max_iterations,
        },
        "converged": outcome.converged,
        "protrusions": protrusions,
    }
    return registered, record, origin
