"""Space resection and the survey's wall planes: the facade's geometry from the survey.

1. Resection: each photo's pose in the campaign CRS (local metres around a
   :class:`~facade3d.crs.LocalOrigin`) from its control points' pixels and surveyed
   coordinates. Every 4-point subset (all of them for up to 12 points, else a seeded
   sample) gives a pose by SQPnP (OpenCV); the pose most points agree with within
   ``blunder_px`` wins and is refined by Levenberg-Marquardt (scipy) on those points.
   With the focal length unknown (no sheet value, no EXIF) and at least
   ``FOCAL_MIN_POINTS`` points it is estimated: the consensus is searched over a range
   of focal lengths and the focal refined with the pose, its standard deviation from
   the Jacobian recorded. Points that disagree are rejected as blunders and named.
2. Wall planes: the survey's wall points that project into the facade's corners'
   quadrilateral (into the photo when the sheet gives none) are split into planes by sequential seeded RANSAC (a corner or a setback
   gives a second plane); the control points on the facade stand in when the survey has
   no wall points there.
3. The wall's outline: the rectangle (horizontal and vertical sides) that the facade plane's
   survey and control points span, projected into the photo, gives the facade's corners when
   the sample sheet has none; given corners are compared with it when its corners are
   surveyed (code ``corner``, or control points there), and a mis-click is warned about.
4. Accuracy: every control and check point's ray is cut with its wall plane; the
   difference to the surveyed coordinates is its 3D error (check points never take
   part in the fit). Every point of the control file that is not used carries its reason.
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .camera import EXIF_FOCAL_SOURCE, PinholeCamera
from .crs import transform_points
from .gcp import RESECTION_MIN_POINTS, control_geometry_problem, sort_by_use
from .plane import fit_plane, inside_hull, plane_axes, ransac_plane

log = logging.getLogger(__name__)

FOCAL_MIN_POINTS = 6
EXHAUSTIVE_MAX_POINTS = 12  # up to this many points every 4-subset is tried (495 subsets)
SAMPLED_SUBSETS = 600
GRAZING_DEG = 80.0  # wall planes seen further than this from their normal are other walls


def rejected_control_points(record: dict) -> list[str]:
    """Names of the control points a ``resection.json`` record rejected as blunders (the other stages leave them out too)."""
    return sorted({p["name"] for p in record.get("control_points", []) if not p.get("used", True)})


def accuracy(errors: np.ndarray) -> dict:
    """Statistics of (n, 3) errors (E, N, H): mean, sigma, RMSE per axis, 3D RMS, CE90, LE90."""
    errors = np.asarray(errors, dtype=np.float64).reshape(-1, 3)
    if not len(errors):
        return {"points": 0}
    rmse = np.sqrt((errors**2).mean(axis=0))
    return {
        "points": int(len(errors)),
        "mean_m": errors.mean(axis=0).tolist(),
        "sigma_m": errors.std(axis=0).tolist(),
        "rmse_m": rmse.tolist(),
        "rms_3d_m": float(np.sqrt((errors**2).sum(axis=1).mean())),
        "ce90_m": float(2.1460 * np.sqrt((rmse[0] ** 2 + rmse[1] ** 2) / 2)),
        "le90_m": float(1.6449 * rmse[2]),
    }


def check_points_problem(check_accuracy: dict, tolerance_m: float) -> str | None:
    """Why a registration whose check points have ``check_accuracy`` (:func:`accuracy`) is not converged, or None."""
    rms = check_accuracy.get("rms_3d_m")
    if rms is None or rms <= tolerance_m:
        return None
    return f"check points RMS {rms:.3f} m exceeds {tolerance_m} m (registration.check_tolerance_m): the georeference is wrong there"


class ResectionError(ValueError):
    """The control points cannot give a pose (too few, collinear, degenerate, diverged)."""


@dataclass(frozen=True)
class ResectionSettings:
    """Settings of the resection and the wall planes (the ``registration.resection`` config section)."""

    blunder_px: float = 8.0
    focal_range: tuple[float, float] = (0.3, 4.0)  # searched focal lengths, times the photo's longer side
    max_evaluations: int = 2000  # Levenberg-Marquardt function evaluations
    wall_codes: tuple[str, ...] = ("wall", "corner", "gcp")
    wall_inlier_m: float = 0.05
    max_planes: int = 3
    min_plane_points: int = 6
    max_setback_m: float = 5.0
    corner_tolerance_px: float = 5.0
    seed: int = 0


@dataclass
class PhotoResection:
    """The pose of one photo and how it was found."""

    photo: str
    camera: PinholeCamera
    focal_source: str
    focal_sigma_px: float | None
    names: list[str]
    reprojection_px: np.ndarray
    used: np.ndarray
    converged: bool
    reason: str

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.reprojection_px[self.used] ** 2)))

    def as_dict(self) -> dict:
        return {
            "photo": self.photo,
            "camera": self.camera.as_dict(),
            "focal_source": self.focal_source,
            "focal_sigma_px": self.focal_sigma_px,
            "points_used": int(self.used.sum()),
            "rms_px": round(self.rms_px, 4),
            "converged": self.converged,
            "reason": self.reason,
        }


def _intrinsics(focal: float, centre: tuple[float, float]) -> np.ndarray:
    return np.array([[focal, 0.0, centre[0]], [0.0, focal, centre[1]], [0.0, 0.0, 1.0]])


def _project(rvec: np.ndarray, tvec: np.ndarray, focal: float, centre: tuple[float, float], world: np.ndarray) -> np.ndarray:
    return cv2.projectPoints(world, rvec, tvec, _intrinsics(focal, centre), None)[0].reshape(-1, 2)


def _agreeing(
    world: np.ndarray, pixels: np.ndarray, rvec: np.ndarray, tvec: np.ndarray, focal: float, centre: tuple[float, float], threshold: float
) -> tuple[np.ndarray, np.ndarray]:
    """Reprojection errors (n,) of a pose and which points agree with it (within ``threshold``, in front of the camera)."""
    error = np.linalg.norm(_project(rvec, tvec, focal, centre, world) - pixels, axis=1)
    depth = (cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))[0] @ world.T + np.reshape(tvec, (3, 1)))[2]
    return error, (error <= threshold) & (depth > 0)


def _consensus(
    world: np.ndarray, pixels: np.ndarray, focal: float, centre: tuple[float, float], threshold: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The SQPnP pose of the 4-point subset most points agree with: rvec, tvec and the agreeing points."""
    K = _intrinsics(focal, centre)
    n = len(world)
    if n <= EXHAUSTIVE_MAX_POINTS:
        subsets = itertools.combinations(range(n), RESECTION_MIN_POINTS)
    else:
        subsets = (rng.choice(n, RESECTION_MIN_POINTS, replace=False) for _ in range(SAMPLED_SUBSETS))
    best, best_key = None, (-1, np.inf)
    for subset in subsets:
        subset = list(subset)
        try:
            ok, rvec, tvec = cv2.solvePnP(world[subset], pixels[subset], K, None, flags=cv2.SOLVEPNP_SQPNP)
        except cv2.error:  # a degenerate subset
            continue
        if not ok:
            continue
        error, agree = _agreeing(world, pixels, rvec, tvec, focal, centre, threshold)
        key = (int(agree.sum()), float(np.sqrt(np.mean(error[agree] ** 2))) if agree.any() else np.inf)
        if key[0] > best_key[0] or (key[0] == best_key[0] and key[1] < best_key[1]):
            best, best_key = (rvec, tvec, agree), key
    return best


def _refine(
    world: np.ndarray,
    pixels: np.ndarray,
    rvec: np.ndarray,
    tvec: np.ndarray,
    focal: float,
    centre: tuple[float, float],
    estimate_focal: bool,
    max_evaluations: int,
):
    """Levenberg-Marquardt on the pose (and the focal length): parameters, sigma of the focal, success, message."""
    from scipy.optimize import least_squares

    start = np.concatenate([np.ravel(rvec), np.ravel(tvec)] + ([[focal]] if estimate_focal else []))

    def residuals(params):
        f = params[6] if estimate_focal else focal
        return (_project(params[:3], params[3:6], f, centre, world) - pixels).ravel()

    result = least_squares(residuals, start, method="lm", max_nfev=max_evaluations, x_scale="jac")
    sigma = None
    if estimate_focal:
        dof = max(result.fun.size - result.x.size, 1)
        variance = float(result.fun @ result.fun) / dof
        try:
            covariance = np.linalg.inv(result.jac.T @ result.jac) * variance
            sigma = float(np.sqrt(max(covariance[6, 6], 0.0)))
        except np.linalg.LinAlgError:
            sigma = float("inf")
    return result.x, sigma, bool(result.success), str(result.message)


def resect_photo(
    photo: str,
    world: np.ndarray,
    pixels: np.ndarray,
    names: list[str],
    size: tuple[int, int],
    intrinsics: np.ndarray,
    focal_source: str,
    focal_known: bool,
    settings: ResectionSettings,
) -> PhotoResection:
    """Pose of one photo from its control points: world (n, 3) local metres, pixels (n, 2) in the photo.

    intrinsics : K; its focal length is estimated (and ``focal_source`` says so) when not
    ``focal_known`` and there are at least ``FOCAL_MIN_POINTS`` points. A focal length from
    EXIF (``focal_source`` is ``EXIF_FOCAL_SOURCE``) that the points refuse is estimated then too, with a
    warning: a cropped or resized copy keeps its camera's EXIF. One from the sample sheet is
    the user's word and is never overridden.
    """
    try:
        return _resect_photo(photo, world, pixels, names, size, intrinsics, focal_source, focal_known, settings)
    except ResectionError as refused:
        if not (focal_known and focal_source == EXIF_FOCAL_SOURCE and len(world) >= FOCAL_MIN_POINTS):
            raise
        log.warning(
            "%s; estimating the focal length from the %d control points instead (a cropped or resized photo keeps its camera's EXIF)",
            refused,
            len(world),
        )
        try:
            return _resect_photo(photo, world, pixels, names, size, intrinsics, focal_source, False, settings)
        except ResectionError:
            raise refused from None


def _resect_photo(
    photo: str,
    world: np.ndarray,
    pixels: np.ndarray,
    names: list[str],
    size: tuple[int, int],
    intrinsics: np.ndarray,
    focal_source: str,
    focal_known: bool,
    settings: ResectionSettings,
) -> PhotoResection:
    """`resect_photo` with the focal length taken as given."""
    world = np.ascontiguousarray(world, dtype=np.float64)
    pixels = np.ascontiguousarray(pixels, dtype=np.float64)
    where = f"photo {photo}"
    problem = control_geometry_problem(world, pixels, names, RESECTION_MIN_POINTS)
    if problem:
        raise ResectionError(f"{where}: {problem}")
    centre = (float(intrinsics[0, 2]), float(intrinsics[1, 2]))
    rng = np.random.default_rng(settings.seed)
    estimate = not focal_known and len(world) >= FOCAL_MIN_POINTS
    if not focal_known and not estimate:
        log.warning(
            "%s: focal length unknown and only %d control points (%d estimate it): using the %s",
            where,
            len(world),
            FOCAL_MIN_POINTS,
            focal_source,
        )
    if estimate:
        longer = max(size)
        trials = []
        for focal in np.geomspace(settings.focal_range[0] * longer, settings.focal_range[1] * longer, 24):
            found = _consensus(world, pixels, float(focal), centre, settings.blunder_px, rng)
            if found is not None:
                trials.append((float(focal), found))
        if not trials:
            raise ResectionError(f"{where}: no pose agrees with the control points at any focal length")
        count = max(int(agree.sum()) for _, (_, _, agree) in trials)
        # of the focal lengths the most points agree with, start from the one whose refined pose reprojects best
        scored = []
        for focal, (rvec, tvec, agree) in trials:
            if agree.sum() == count:
                params, _, _, _ = _refine(world[agree], pixels[agree], rvec, tvec, focal, centre, True, settings.max_evaluations)
                rms = float(np.sqrt(np.mean((_project(params[:3], params[3:6], params[6], centre, world[agree]) - pixels[agree]) ** 2)))
                scored.append((rms, params))
        params = min(scored, key=lambda s: s[0])[1]
        rvec, tvec, focal = params[:3], params[3:6], float(params[6])
        focal_source = f"estimated from {count} control points"
    else:
        focal = float(intrinsics[0, 0])
        found = _consensus(world, pixels, focal, centre, settings.blunder_px, rng)
        if found is None:
            raise ResectionError(f"{where}: SQPnP found no pose for the control points {', '.join(names)}")
        rvec, tvec, _ = found
    used = np.zeros(len(world), dtype=bool)
    converged, reason, sigma = False, "", None
    for _ in range(3):  # refine on the agreeing points, then let rejected points back in if they now agree
        _, agree = _agreeing(world, pixels, rvec, tvec, focal, centre, settings.blunder_px)
        if agree.sum() < max(RESECTION_MIN_POINTS, np.ceil(2 * len(world) / 3)):  # a pose a third of the points reject is not one to trust
            raise ResectionError(
                f"{where}: only {int(agree.sum())} of {len(world)} control point(s) agree within {settings.blunder_px} px "
                f"with focal {focal:.1f} px ({focal_source}): check focal_px and the control points' pixels"
            )
        if np.array_equal(agree, used):
            break
        used = agree
        params, sigma, converged, reason = _refine(world[used], pixels[used], rvec, tvec, focal, centre, estimate, settings.max_evaluations)
        rvec, tvec = params[:3], params[3:6]
        focal = float(params[6]) if estimate else focal
    if focal <= 0 or not np.isfinite(focal):
        raise ResectionError(f"{where}: the resection diverged (focal {focal}): give focal_px in the sample sheet")
    rotation = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))[0]
    camera_centre = -rotation.T @ np.asarray(tvec, dtype=np.float64)
    camera = PinholeCamera(int(size[0]), int(size[1]), focal, centre[0], centre[1], rotation, camera_centre)
    _check_not_degenerate(world[used], camera, names, where)
    error = np.linalg.norm(camera.project(world)[0] - pixels, axis=1)
    rejected = [n for n, u in zip(names, used) if not u]
    if rejected:
        log.warning(
            "%s: control point(s) rejected as blunders (> %g px from the pose of the others): %s",
            where,
            settings.blunder_px,
            ", ".join(rejected),
        )
    if estimate and sigma is not None and sigma > 0.05 * focal:
        log.warning(
            "%s: the focal length is poorly determined (%.0f +- %.0f px): the control points are nearly coplanar and seen frontally; "
            "give focal_px or add points off the wall plane",
            where,
            focal,
            sigma,
        )
    return PhotoResection(photo, camera, focal_source, sigma, list(names), error, used, converged, reason)


def _check_not_degenerate(world: np.ndarray, camera: PinholeCamera, names: list[str], where: str) -> None:
    """ResectionError when the points are coplanar with the camera centre (seen edge-on)."""
    centre = world.mean(axis=0)
    _, spread, axes = np.linalg.svd(world - centre, full_matrices=False)
    if spread[2] < 0.02 * spread[0]:
        distance = abs((camera.center - centre) @ axes[2])
        if distance < 0.05 * np.linalg.norm(camera.center - centre):
            raise ResectionError(
                f"{where}: the control points {', '.join(names)} and the camera lie in one plane (the wall is seen edge-on): "
                "no pose can be found; use a photo taken from in front of the wall"
            )


@dataclass(frozen=True)
class WallPlane:
    """A wall plane in local metres: a point on it, the unit normal pointing out of the wall (to the camera's side),
    and the survey points it was fitted to."""

    centre: np.ndarray
    normal: np.ndarray
    point_ids: tuple[str, ...]
    rms_m: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (n,) of points in front of the wall (negative = behind it, into the wall)."""
        return (np.asarray(points, dtype=np.float64) - self.centre) @ self.normal

    def as_dict(self) -> dict:
        return {
            "centre": self.centre.tolist(),
            "normal": self.normal.tolist(),
            "points": len(self.point_ids),
            "rms_m": round(self.rms_m, 5),
            "point_ids": list(self.point_ids),
        }

    @classmethod
    def from_dict(cls, data: dict) -> WallPlane:
        return cls(
            np.array(data["centre"], dtype=np.float64),
            np.array(data["normal"], dtype=np.float64),
            tuple(data["point_ids"]),
            float(data["rms_m"]),
        )


def fit_wall_planes(points: np.ndarray, ids: list[str], camera_centre: np.ndarray, settings: ResectionSettings) -> list[WallPlane]:
    """Wall planes of a facade's survey points (n, 3) local metres, the facade's own first.

    Sequential seeded RANSAC finds planes of at least ``min_plane_points`` points (3 for the
    first); planes seen at more than ``GRAZING_DEG`` from their normal (another wall, edge-on)
    are dropped. The facade's plane is the one holding most control points (ids starting
    ``gcp:``), then the largest; others are kept within ``max_setback_m`` of it unless the
    facade's wall hides most of their points from the camera (a side wall behind it).
    ValueError when no plane is found.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 3:
        raise ValueError(f"{len(points)} wall point(s) on the facade; a wall plane needs 3")
    remaining = np.arange(len(points))
    found: list[WallPlane] = []
    while len(remaining) >= 3 and len(found) <= settings.max_planes:
        try:
            _, _, inliers = ransac_plane(points[remaining], settings.wall_inlier_m, seed=settings.seed + len(found))
        except ValueError:
            break
        chosen = remaining[inliers]
        if len(chosen) < (3 if not found else settings.min_plane_points):
            break
        remaining = remaining[~inliers]
        centre, axes = fit_plane(points[chosen])
        towards = camera_centre - centre
        normal = axes[2] if towards @ axes[2] > 0 else -axes[2]
        if normal @ towards < np.cos(np.radians(GRAZING_DEG)) * np.linalg.norm(towards):
            log.info("a plane of %d survey points is seen edge-on from the camera: another wall, left out", len(chosen))
            continue
        rms = float(np.sqrt(np.mean(((points[chosen] - centre) @ normal) ** 2)))
        found.append(WallPlane(centre, normal, tuple(ids[i] for i in chosen), rms))
    if not found:
        raise ValueError(f"no wall plane faces the camera among {len(points)} survey point(s) of the facade")
    primary = max(found, key=lambda p: (sum(i.startswith("gcp:") for i in p.point_ids), len(p.point_ids)))
    index = {i: k for k, i in enumerate(ids)}

    def of(plane):
        return points[[index[i] for i in plane.point_ids]]

    others = [
        p
        for p in found
        if p is not primary
        and np.median(np.abs(primary.signed_distance(of(p)))) <= settings.max_setback_m
        and len(p.point_ids) >= max(settings.min_plane_points, 0.15 * len(primary.point_ids))
        and _hidden_behind(of(p), primary, of(primary), camera_centre).mean() < 0.5
    ]
    return [primary] + others[: settings.max_planes - 1]


def _hidden_behind(points: np.ndarray, plane: WallPlane, outline: np.ndarray, camera_centre: np.ndarray, grow_m: float = 0.3) -> np.ndarray:
    """Which points (n, 3) behind ``plane`` the wall spanned by ``outline`` (k, 3) on it hides from the camera
    (their sight line crosses the plane inside the outline's convex hull grown by ``grow_m``)."""
    axes = plane_axes(plane.normal)
    behind = plane.signed_distance(points) < -grow_m
    towards = camera_centre - points
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -plane.signed_distance(points) / (towards @ plane.normal)
    crossing = points + np.where(np.isfinite(t), t, np.nan)[:, None] * towards  # NaN: the sight line runs along the plane
    inside = inside_hull((crossing - plane.centre) @ axes.T, (outline - plane.centre) @ axes.T, grow_m)
    return behind & inside if inside is not None else np.zeros(len(points), dtype=bool)


def ray_plane(camera: PinholeCamera, pixels: np.ndarray, plane: WallPlane, offset_m: np.ndarray | float = 0.0) -> np.ndarray:
    """Where the rays of photo pixels (n, 2) meet the plane moved ``offset_m`` into the wall (local metres, (n, 3));
    NaN where a ray runs parallel to it or meets it behind the camera."""
    pixels = np.asarray(pixels, dtype=np.float64)
    rays = np.column_stack(
        [(pixels[:, 0] - camera.cx) / camera.focal_px, (pixels[:, 1] - camera.cy) / camera.focal_px, np.ones(len(pixels))]
    )
    return rays_plane(camera, rays, plane, offset_m)


def rays_plane(camera: PinholeCamera, rays: np.ndarray, plane: WallPlane, offset_m: np.ndarray | float = 0.0) -> np.ndarray:
    """Like :func:`ray_plane` for camera-frame rays (n, 3) (any length)."""
    directions = np.asarray(rays, dtype=np.float64) @ camera.rotation  # camera -> world
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((plane.centre - camera.center) @ plane.normal - np.asarray(offset_m, dtype=np.float64)) / (directions @ plane.normal)
    t = np.where((t > 0) & np.isfinite(t), t, np.nan)
    return camera.center + t[:, None] * directions


@dataclass
class FacadeResection:
    """A facade's resection record: the poses, the planes, and the fate of every point."""

    reference: str
    photos: dict[str, PhotoResection]
    planes: list[WallPlane]
    control_points: list[dict] = field(default_factory=list)
    check_points: list[dict] = field(default_factory=list)
    unused: list[dict] = field(default_factory=list)
    outline: dict = field(default_factory=dict)

    @property
    def camera(self) -> PinholeCamera:
        return self.photos[self.reference].camera


def point_errors(
    camera: PinholeCamera, planes: list[WallPlane], world: np.ndarray, pixels: np.ndarray, on_wall_m: float
) -> tuple[np.ndarray, list[str]]:
    """3D error (n, 3) of each point seen at ``pixels``: its ray cut with the nearest wall plane (points within ``on_wall_m``
    of one), else the closest point of its ray, minus the surveyed position; and how each was measured."""
    errors, how = np.zeros((len(world), 3)), []
    for k, (point, pixel) in enumerate(zip(world, pixels)):
        distances = [abs(float(p.signed_distance(point[None])[0])) for p in planes]
        if distances and min(distances) <= on_wall_m:
            errors[k] = ray_plane(camera, pixel[None], planes[int(np.argmin(distances))])[0] - point
            how.append("ray cut with the wall plane")
        else:
            direction = (
                np.array([(pixel[0] - camera.cx) / camera.focal_px, (pixel[1] - camera.cy) / camera.focal_px, 1.0]) @ camera.rotation
            )
            direction /= np.linalg.norm(direction)
            along = (point - camera.center) @ direction
            errors[k] = camera.center + along * direction - point
            how.append("closest point of the ray (off the wall planes)")
    return errors, how


def photo_name(photo: str) -> str:
    """The name a control file uses for a photo (its file name)."""
    return Path(photo).name


def resect_facade(
    gcps,
    gcp_path: str,
    photos: list[str],
    sizes: dict[str, tuple[int, int]],
    intrinsics: dict[str, tuple[np.ndarray, str, bool]],
    campaign_crs,
    origin,
    survey,
    corners: np.ndarray | None,
    settings: ResectionSettings,
) -> FacadeResection:
    """Resect every photo of a facade row, fit its wall planes, and account for every control point.

    gcps : GcpList read from ``gcp_path``; photos : the row's photo paths (the first is the reference);
    sizes / intrinsics : per photo file name, (width, height) and (K, focal source, focal known);
    survey : survey DataFrame in the campaign CRS; origin : the LocalOrigin of local metres;
    corners : the facade's corners (4, 2) in the reference photo (the sheet's), whose quadrilateral selects the
    survey points on the facade; None: every survey point in the photo, and the facade's outline comes from the survey.
    ResectionError naming the file and the points when the reference photo cannot be resected.
    """
    names = [photo_name(p) for p in photos]
    reference = names[0]

    def local(points) -> np.ndarray:
        """Local metres (n, 3) of control points, through pyproj from the control file's CRS."""
        return origin.to_local(transform_points(np.array([p.geo for p in points]).reshape(-1, 3), gcps.crs, campaign_crs))

    observed, unused = sort_by_use(gcps, {name: sizes[name] for name in names})
    for point in unused:
        if point["photo"] in names:  # points of other photos are expected in a campaign-wide file
            log.warning("%s: %s point %s in %s not used: %s", gcp_path, point["role"], point["name"], point["photo"], point["reason"])
    world_of = {name: {role: local(chosen) for role, chosen in roles.items()} for name, roles in observed.items()}
    resections: dict[str, PhotoResection] = {}
    for name in names:
        controls = observed[name]["control"]
        world = world_of[name]["control"]
        pixels = np.array([p.pixel for p in controls]).reshape(-1, 2)
        K, source, known = intrinsics[name]
        try:
            resections[name] = resect_photo(name, world, pixels, [p.name for p in controls], sizes[name], K, source, known, settings)
        except ResectionError as exc:
            if name == reference:
                raise ResectionError(f"{gcp_path}: {exc}") from None
            log.warning("%s: %s; the photo is left without a pose", gcp_path, exc)
            unused += [
                {"name": p.name, "photo": name, "role": "control", "reason": f"the photo could not be resected: {exc}"} for p in controls
            ]
    camera = resections[reference].camera
    survey_local = origin.to_local(survey[["E", "N", "H"]].to_numpy())
    _check_survey_near(survey_local, camera, gcp_path)
    on_facade = facade_points(camera, corners, survey_local)
    wall = on_facade & np.isin(survey["code"].to_numpy().astype(str), settings.wall_codes)
    reference_used = resections[reference].used
    used_controls = [p for p, u in zip(observed[reference]["control"], reference_used) if u]
    control_world = world_of[reference]["control"][reference_used]
    control_on_facade = facade_points(camera, corners, control_world)
    points = np.vstack([survey_local[wall], control_world[control_on_facade]])
    ids = list(survey["id"].to_numpy()[wall].astype(str)) + [f"gcp:{p.name}" for p, keep in zip(used_controls, control_on_facade) if keep]
    if len(points) < 3:
        raise ResectionError(
            f"{gcp_path}: no wall plane for the facade: {int(wall.sum())} survey point(s) coded {', '.join(settings.wall_codes)} "
            f"and {int(control_on_facade.sum())} control point(s) project into its rectangle; survey the wall or add control points on it"
        )
    planes = fit_wall_planes(points, ids, camera.center, settings)
    on_plane = [ids.index(i) for i in planes[0].point_ids]
    outline, size = wall_outline(planes[0], points[on_plane])
    code_of = dict(zip(survey["id"].astype(str), survey["code"].astype(str)))
    outline_pixels = camera.project(outline)[0]
    record = FacadeResection(reference, resections, planes, unused=unused)
    record.outline = {
        "corners_local": outline.tolist(),
        "corners_px": outline_pixels.tolist(),
        "size_m": list(size),
        "on_surveyed_corners": outline_on_corners(outline, points[on_plane], [ids[k] for k in on_plane], code_of),
    }
    if corners is not None:
        apart = np.linalg.norm(np.asarray(corners, dtype=np.float64) - outline_pixels, axis=1)
        record.outline["given_corners_px"] = np.asarray(corners, dtype=np.float64).tolist()
        record.outline["given_corners_off_px"] = apart.round(2).tolist()
        if record.outline["on_surveyed_corners"] and apart.max() > settings.corner_tolerance_px:
            log.warning(
                "%s: the sample sheet's corners lie %s px from the surveyed wall corners projected into %s (tolerance %g px): "
                "a mis-clicked corner?",
                gcp_path,
                ", ".join(f"{a:.1f}" for a in apart),
                reference,
                settings.corner_tolerance_px,
            )
    for name in names:
        for role in ("control", "check"):
            chosen = observed[name][role]
            if not chosen or name not in resections:
                continue
            pose = resections[name]
            world = world_of[name][role]
            pixels = np.array([p.pixel for p in chosen])
            errors, how = point_errors(pose.camera, planes, world, pixels, 2 * settings.wall_inlier_m)
            reprojection = np.linalg.norm(pose.camera.project(world)[0] - pixels, axis=1)
            for k, p in enumerate(chosen):
                entry = {
                    "name": p.name,
                    "photo": name,
                    "reprojection_px": round(float(reprojection[k]), 3),
                    "error_m": errors[k].tolist(),
                    "measured": how[k],
                }
                if role == "check":
                    record.check_points.append(entry)
                    continue
                used = bool(pose.used[pose.names.index(p.name)])
                record.control_points.append({**entry, "used": used})
                if not used:
                    record.unused.append(
                        {
                            "name": p.name,
                            "photo": name,
                            "role": "control",
                            "reason": f"rejected as a blunder: {reprojection[k]:.1f} px from the pose of the others (limit {settings.blunder_px:g} px)",
                        }
                    )
    return record


def _check_survey_near(survey_local: np.ndarray, camera: PinholeCamera, gcp_path: str, reach_m: float = 200.0) -> None:
    """ResectionError when no survey point lies within ``reach_m`` of the resected camera (another CRS or place)."""
    nearest = float(np.min(np.linalg.norm(survey_local - camera.center, axis=1)))
    if nearest > reach_m:
        raise ResectionError(
            f"{gcp_path}: the survey and the camera resected from these control points are {nearest / 1000:.2f} km apart: "
            "are the survey and the control points in different CRS (check the gcp header and the config's crs)?"
        )


def facade_points(camera: PinholeCamera, corners: np.ndarray | None, points: np.ndarray, margin: float = 0.1) -> np.ndarray:
    """Which points (n, 3) local metres project, in front of ``camera``, into the facade's quadrilateral ``corners``
    (4, 2) photo pixels grown by ``margin`` of its size about its centre; into the photo when ``corners`` is None."""
    if not len(points):
        return np.zeros(0, dtype=bool)
    pixels, depth = camera.project(points)
    if corners is None:
        inside = (
            (pixels[:, 0] >= -0.5) & (pixels[:, 0] <= camera.width - 0.5) & (pixels[:, 1] >= -0.5) & (pixels[:, 1] <= camera.height - 0.5)
        )
        return (depth > 0) & inside
    corners = np.asarray(corners, dtype=np.float64)
    centre = corners.mean(axis=0)
    return (depth > 0) & inside_hull(np.nan_to_num(pixels, nan=-1e9), centre + (1 + margin) * (corners - centre))


def wall_outline(plane: WallPlane, points: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """The wall rectangle on ``plane`` that the points (n, 3) span: its corners (4, 3) TL, TR, BR, BL as seen
    from outside (sides horizontal and vertical) and its width and height in metres."""
    right, up = plane_axes(plane.normal)
    relative = np.asarray(points, dtype=np.float64) - plane.centre
    s, t = relative @ right, relative @ up
    box = [(s.min(), t.max()), (s.max(), t.max()), (s.max(), t.min()), (s.min(), t.min())]
    return np.array([plane.centre + a * right + b * up for a, b in box]), (float(np.ptp(s)), float(np.ptp(t)))


def outline_on_corners(outline: np.ndarray, points: np.ndarray, ids: list[str], codes: dict[str, str], within_m: float = 0.15) -> bool:
    """Whether each corner of an outline (4, 3) is a surveyed corner or control point (code ``corner`` or ``gcp``,
    or a ``gcp:`` id) within ``within_m``: then the outline is the wall's, not just the survey's extent."""
    marked = np.array([i.startswith("gcp:") or codes.get(i) in ("corner", "gcp") for i in ids])
    if not marked.any():
        return False
    distance = np.linalg.norm(outline[:, None, :] - np.asarray(points)[None, marked], axis=2)
    return bool((distance.min(axis=1) <= within_m).all())


def resection_record(facade: FacadeResection, crs_label: str, origin) -> dict:
    """``resection.json``: poses, wall planes, every point's errors, the unused points and why, check-point accuracy."""
    checks = np.array([p["error_m"] for p in facade.check_points]).reshape(-1, 3)
    controls = np.array([p["error_m"] for p in facade.control_points if p["used"]]).reshape(-1, 3)
    return {
        "crs": crs_label,
        "local_origin": origin.as_dict(),
        "coordinates": "local metres: campaign CRS minus local_origin",
        "reference_photo": facade.reference,
        "photos": {name: pose.as_dict() for name, pose in facade.photos.items()},
        "wall_planes": [plane.as_dict() for plane in facade.planes],
        "control_points": facade.control_points,
        "control_accuracy": accuracy(controls),
        "check_points": facade.check_points,
        "check_accuracy": accuracy(checks),
        "unused_control_points": facade.unused,
        "wall_outline": facade.outline,
    }


def load_resection(record: dict) -> tuple[PinholeCamera, list[WallPlane]]:
    """The reference camera and the wall planes of a ``resection.json`` record."""
    camera = PinholeCamera.from_dict(record["photos"][record["reference_photo"]]["camera"])
    return camera, [WallPlane.from_dict(p) for p in record["wall_planes"]]
