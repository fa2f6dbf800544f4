"""Make a predicted depth map metric with surveyed control points.

Monocular depth is only roughly metric. With a few control points seen in the
photo and surveyed (total station, GNSS), the map's scale, and optionally a
shift, follow from the distances between the points: back-projected with the
corrected depth, the points must lie as far apart as the survey says. Distances
do not depend on the survey's frame, so the camera pose is not needed, only its
intrinsics.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from ..camera import PinholeCamera

log = logging.getLogger(__name__)

MIN_POINTS = 3
#: A control point is a blunder when the median error of its distances to the others exceeds the
#: points' typical one by this many robust standard deviations of them, and by ``loss_scale_m``.
OUTLIER_SIGMAS = 3.0


@dataclass(frozen=True)
class ScaleFit:
    """Corrected depth = ``scale * depth + shift`` (metres).

    residual_rms_m : RMS over point pairs of (fitted distance - surveyed distance), metres
    pairs, points : how many pairs / control points the fit used; with_shift : whether the shift was fitted
    outliers : indices (into the points given) left out as blunders (:func:`fit_scale_along_rays`)
    """

    scale: float
    shift: float
    residual_rms_m: float
    pairs: int
    points: int
    with_shift: bool
    outliers: tuple[int, ...] = ()

    def apply(self, depth: np.ndarray) -> np.ndarray:
        """Depth map (any shape, metres) -> corrected depth, same shape; NaN stays NaN."""
        return self.scale * np.asarray(depth) + self.shift

    def as_dict(self) -> dict:
        return {**asdict(self), "outliers": list(self.outliers)}


def sample_depth(depth: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Bilinear depth (n,) at pixels (n, 2) (x, y; integer = pixel centre) of a depth map (h, w).

    NaN where the pixel is outside the map or a neighbour it draws on is NaN.
    """
    depth = np.asarray(depth, dtype=np.float64)
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    height, width = depth.shape
    x, y = pixels[:, 0], pixels[:, 1]
    out = np.full(len(pixels), np.nan)
    inside = (x >= 0) & (x <= width - 1) & (y >= 0) & (y <= height - 1)
    x, y = x[inside], y[inside]
    x0 = np.minimum(np.floor(x).astype(int), width - 2) if width > 1 else np.zeros(len(x), dtype=int)
    y0 = np.minimum(np.floor(y).astype(int), height - 2) if height > 1 else np.zeros(len(y), dtype=int)
    fx, fy = x - x0, y - y0
    value = np.zeros(len(x))
    for dx, dy, weight in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        used = weight > 0
        neighbour = np.zeros(len(x))
        neighbour[used] = depth[np.minimum(y0[used] + dy, height - 1), np.minimum(x0[used] + dx, width - 1)]
        value += weight * neighbour
    out[inside] = value
    return out


def fit_depth_scale(
    depth: np.ndarray,
    pixels: np.ndarray,
    survey_xyz: np.ndarray,
    camera: PinholeCamera,
    with_shift: bool = False,
    *,
    loss_scale_m: float = 0.1,
) -> ScaleFit:
    """Scale (and shift) that make the depth map agree with surveyed control points.

    depth : (h, w) predicted depth along the optical axis, metres, NaN = unknown; the size of ``camera``
    pixels : (n, 2) control points (x, y) in the same image; survey_xyz : (n, 3) their surveyed
        coordinates, metres, in any Cartesian frame (e.g. local E, N, H)
    camera : the intrinsics of the image (its pose is not used)
    with_shift : also fit an additive shift (needs control points at different depths)
    loss_scale_m : residual size where the soft-L1 loss turns from quadratic to linear, metres

    Each control point is back-projected with depth ``scale * d_i + shift`` (``d_i``
    sampled bilinearly; points without depth are skipped) and the parameters
    minimise, with a soft-L1 robust loss, the differences between all pairwise
    distances of the back-projected points and those of the survey. The
    scale-only least-squares optimum (closed form) starts the iteration. Then the
    worst point is left out and the fit redone while one is a blunder (``OUTLIER_SIGMAS``)
    and at least 3 would remain: at most n - 3 refits (``ScaleFit.outliers`` names them).
    ValueError with fewer than 3 usable points.
    """
    depth = np.asarray(depth)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth map is {depth.shape}, the camera's image is {(camera.height, camera.width)}")
    pixels = np.asarray(pixels, dtype=np.float64)
    survey_xyz = np.asarray(survey_xyz, dtype=np.float64)
    if pixels.ndim != 2 or pixels.shape[1] != 2:
        raise ValueError(f"pixels must be (n, 2), got {pixels.shape}")
    if survey_xyz.shape != (len(pixels), 3):
        raise ValueError(f"survey_xyz must be ({len(pixels)}, 3) like pixels, got {survey_xyz.shape}")
    rays = np.column_stack([(pixels - [camera.cx, camera.cy]) / camera.focal_px, np.ones(len(pixels))])
    return fit_scale_along_rays(sample_depth(depth, pixels), rays, survey_xyz, with_shift, loss_scale_m=loss_scale_m)


def fit_scale_along_rays(
    depths: np.ndarray, rays: np.ndarray, survey_xyz: np.ndarray, with_shift: bool = False, *, loss_scale_m: float = 0.1
) -> ScaleFit:
    """The fit of :func:`fit_depth_scale` for points given as depths (n,) along camera rays (n, 3)
    whose z is 1 (point = depth * ray, camera frame) — for maps that are not a plain pinhole image,
    such as a rectified view (rays through the rectification's inverse homography)."""
    sampled = np.asarray(depths, dtype=np.float64)
    rays = np.asarray(rays, dtype=np.float64)
    survey_xyz = np.asarray(survey_xyz, dtype=np.float64)
    if rays.shape != (len(sampled), 3) or survey_xyz.shape != (len(sampled), 3):
        raise ValueError(f"rays and survey_xyz must be ({len(sampled)}, 3), got {rays.shape} and {survey_xyz.shape}")
    usable = np.isfinite(sampled) & (sampled > 0) & np.isfinite(rays).all(axis=1) & np.isfinite(survey_xyz).all(axis=1)
    count = int(usable.sum())
    if count < MIN_POINTS:
        raise ValueError(f"fitting the depth scale needs >= {MIN_POINTS} control points with depth, got {count} of {len(sampled)}")
    if count < len(sampled):
        log.info(
            "depth scale: skipped %d of %d control points without depth: %s",
            len(sampled) - count,
            len(sampled),
            np.flatnonzero(~usable).tolist(),
        )
    d = sampled[usable]
    if with_shift and np.ptp(d) <= 1e-6 * d.max():
        raise ValueError("fitting a depth shift needs control points at different predicted depths; all are equal")
    rays = rays[usable]
    if loss_scale_m <= 0:
        raise ValueError(f"loss_scale_m must be > 0, got {loss_scale_m}")
    indices, survey_used = np.flatnonzero(usable), survey_xyz[usable]
    outliers: list[int] = []
    while True:
        kept = np.isin(indices, outliers, invert=True)
        params, pair_errors, pairs = _fit_pairs(d[kept], rays[kept], survey_used[kept], with_shift, loss_scale_m)
        worst = _worst_point(pair_errors, pairs, int(kept.sum()), loss_scale_m)
        if worst is None or kept.sum() <= MIN_POINTS:
            break
        outliers.append(int(indices[kept][worst]))
        log.warning("depth scale: control point %d's distances disagree with the others'; left out as a blunder", outliers[-1])
    scale = float(params[0])
    shift = float(params[1]) if with_shift else 0.0
    rms = float(np.sqrt(np.mean(pair_errors**2)))
    count = int(kept.sum())
    fit = ScaleFit(scale, shift, rms, len(pair_errors), count, with_shift, tuple(sorted(outliers)))
    log.info("depth scale: %.4f, shift %.3f m, distance RMS %.3f m over %d pairs of %d points", scale, shift, rms, len(pair_errors), count)
    if with_shift and np.any(scale * d + shift <= 0):
        log.warning("depth scale: the fitted shift puts %d control point(s) behind the camera", int(np.sum(scale * d + shift <= 0)))
    return fit


def _worst_point(pair_errors: np.ndarray, pairs: tuple[np.ndarray, np.ndarray], count: int, loss_scale_m: float) -> int | None:
    """The point (index among ``count``) whose median absolute pair error marks it a blunder, or None."""
    i, j = pairs
    errors = np.abs(pair_errors)
    medians = np.array([np.median(errors[(i == k) | (j == k)]) for k in range(count)])
    spread = 1.4826 * np.median(np.abs(medians - np.median(medians)))
    worst = int(np.argmax(medians))
    threshold = max(OUTLIER_SIGMAS * spread, loss_scale_m)
    return worst if medians[worst] - np.median(medians) > threshold else None


def _fit_pairs(
    d: np.ndarray, rays: np.ndarray, survey_xyz: np.ndarray, with_shift: bool, loss_scale_m: float
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Robust fit of (scale[, shift]) to the pairwise distances: parameters, each pair's error, the pairs (i, j)."""
    count = len(d)
    survey = survey_xyz - survey_xyz.mean(axis=0)
    i, j = np.triu_indices(count, k=1)
    target = np.linalg.norm(survey[i] - survey[j], axis=1)
    ray_gap = rays[i] - rays[j]
    unscaled = rays * d[:, None]
    unscaled_gap = unscaled[i] - unscaled[j]
    unscaled_distance = np.linalg.norm(unscaled_gap, axis=1)
    if not unscaled_distance.any():
        raise ValueError("the control points back-project onto one point; no scale can be fitted")
    start = float(unscaled_distance @ target / (unscaled_distance @ unscaled_distance))

    def gaps(params: np.ndarray) -> np.ndarray:
        return params[0] * unscaled_gap + (params[1] * ray_gap if with_shift else 0.0)

    def residuals(params: np.ndarray) -> np.ndarray:
        return np.linalg.norm(gaps(params), axis=1) - target

    def jacobian(params: np.ndarray) -> np.ndarray:
        gap = gaps(params)
        length = np.linalg.norm(gap, axis=1)
        unit = gap / np.where(length > 0, length, 1.0)[:, None]
        columns = [np.einsum("ij,ij->i", unit, unscaled_gap)]
        if with_shift:
            columns.append(np.einsum("ij,ij->i", unit, ray_gap))
        return np.column_stack(columns)

    x0 = np.array([start, 0.0] if with_shift else [start])
    lower = [1e-12, -np.inf] if with_shift else [1e-12]
    result = least_squares(
        residuals,
        x0,
        jac=jacobian,
        bounds=(lower, np.inf),
        loss="soft_l1",
        f_scale=loss_scale_m,
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    return result.x, residuals(result.x), (i, j)
