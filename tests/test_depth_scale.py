"""Scale (and shift) of a depth map from control-point distances: a plane seen obliquely, exact depth."""

import numpy as np
import pytest

from facade3d.camera import PinholeCamera
from facade3d.depth.scale import ScaleFit, fit_depth_scale, sample_depth

CAMERA = PinholeCamera.look_at([3.0, -12.0, 1.7], [7.0, 0.0, 4.0], 320, 240, 280.0)
PIXELS = np.array(
    [[20.5, 30.25], [300.0, 25.0], [160.0, 120.0], [40.0, 220.0], [290.75, 210.5], [100.0, 80.0], [230.0, 160.0], [180.0, 40.0]]
)


def plane_depth(camera: PinholeCamera) -> np.ndarray:
    """Depth (h, w) along the optical axis of the wall y = 0, NaN where the ray misses it."""
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    rays = np.stack([(u - camera.cx) / camera.focal_px, (v - camera.cy) / camera.focal_px, np.ones_like(u, dtype=float)], axis=-1)
    world = rays @ camera.rotation
    with np.errstate(divide="ignore"):
        z = -camera.center[1] / world[..., 1]
    return np.where(z > 0, z, np.nan).astype(np.float32)


def survey(pixels: np.ndarray) -> np.ndarray:
    """True positions of the pixels' wall points in a rotated, far-away survey frame (like a national grid)."""
    u, v = pixels[:, 0], pixels[:, 1]
    world = np.column_stack([(u - CAMERA.cx) / CAMERA.focal_px, (v - CAMERA.cy) / CAMERA.focal_px, np.ones(len(u))]) @ CAMERA.rotation
    points = CAMERA.center + (-CAMERA.center[1] / world[:, 1])[:, None] * world
    angle = np.radians(37.0)
    turn = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    return points @ turn.T + [502000.0, 3930000.0, 7.5]


TRUE = plane_depth(CAMERA)


def test_scale_only_is_recovered():
    assert np.isfinite(TRUE).all() and np.ptp(sample_depth(TRUE, PIXELS)) > 3.0
    fit = fit_depth_scale(TRUE / 1.7, PIXELS, survey(PIXELS), CAMERA)
    assert fit.scale == pytest.approx(1.7, abs=1e-3)
    assert fit.shift == 0.0 and not fit.with_shift
    assert fit.residual_rms_m < 1e-3
    assert (fit.points, fit.pairs) == (8, 28)
    assert np.allclose(fit.apply(TRUE / 1.7), TRUE, rtol=1e-3)
    assert fit.as_dict() == {
        "scale": fit.scale,
        "shift": 0.0,
        "residual_rms_m": fit.residual_rms_m,
        "pairs": 28,
        "points": 8,
        "with_shift": False,
        "outliers": [],
    }


def test_scale_and_shift_are_recovered():
    predicted = (TRUE - 0.8) / 1.3
    fit = fit_depth_scale(predicted, PIXELS, survey(PIXELS), CAMERA, with_shift=True)
    assert fit.scale == pytest.approx(1.3, abs=1e-3)
    assert fit.shift == pytest.approx(0.8, abs=1e-3)
    assert fit.residual_rms_m < 1e-3
    scale_only = fit_depth_scale(predicted, PIXELS, survey(PIXELS), CAMERA)
    assert scale_only.residual_rms_m > 10 * fit.residual_rms_m


def test_points_without_depth_are_skipped():
    predicted = TRUE / 1.7
    predicted[118:123, 158:163] = np.nan  # around PIXELS[2]
    pixels = np.vstack([PIXELS, [[-5.0, 10.0]]])  # outside the image
    xyz = np.vstack([survey(PIXELS), [[0.0, 0.0, 0.0]]])
    fit = fit_depth_scale(predicted, pixels, xyz, CAMERA)
    assert fit.points == 7 and fit.pairs == 21
    assert fit.scale == pytest.approx(1.7, abs=1e-3)
    with pytest.raises(ValueError, match=r">= 3 control points with depth, got 2 of 2"):
        fit_depth_scale(predicted, PIXELS[:2], survey(PIXELS[:2]), CAMERA)
    with pytest.raises(ValueError, match=r"got 2 of 3"):
        fit_depth_scale(predicted, PIXELS[[0, 1, 2]], survey(PIXELS[[0, 1, 2]]), CAMERA)


@pytest.mark.parametrize("blunder_m", [0.5, 2.0])
def test_a_wrong_survey_point_is_left_out(blunder_m):
    """A control point surveyed off by a blunder is named and left out; the others give the exact scale (10 points)."""
    pixels = np.vstack([PIXELS, [[60.0, 150.0], [260.0, 90.0]]])
    xyz = survey(pixels)
    xyz[3] += [blunder_m, 0.0, 0.0]
    fit = fit_depth_scale(TRUE / 1.7, pixels, xyz, CAMERA)
    assert fit.outliers == (3,) and (fit.points, fit.pairs) == (9, 36)
    assert fit.scale == pytest.approx(1.7, rel=1e-4) and fit.residual_rms_m < 1e-3
    assert fit.as_dict()["outliers"] == [3]


def test_depth_noise_is_not_a_blunder():
    """Depth off by up to 5 cm at every point (a network's) leaves every point in; two blunders both go."""
    rng = np.random.default_rng(4)
    pixels = np.vstack([PIXELS, [[60.0, 150.0], [260.0, 90.0]]])
    noisy = TRUE / 1.7 + rng.uniform(-0.05, 0.05, TRUE.shape).astype(np.float32)
    assert fit_depth_scale(noisy, pixels, survey(pixels), CAMERA).outliers == ()
    xyz = survey(pixels)
    xyz[[1, 6]] += [[0.0, 0.0, 1.0], [-1.5, 0.0, 0.0]]
    fit = fit_depth_scale(TRUE / 1.7, pixels, xyz, CAMERA)
    assert fit.outliers == (1, 6) and fit.scale == pytest.approx(1.7, rel=1e-4)


def test_three_points_are_never_thinned():
    """With 4 points one blunder can go; 3 are the minimum and stay whatever their errors."""
    xyz = survey(PIXELS[:4])
    xyz[0] += [1.0, 0.0, 0.0]
    assert fit_depth_scale(TRUE / 1.7, PIXELS[:4], xyz, CAMERA).outliers == (0,)
    assert fit_depth_scale(TRUE / 1.7, PIXELS[:3], xyz[:3], CAMERA).outliers == ()


def test_bad_input():
    with pytest.raises(ValueError, match="depth map is"):
        fit_depth_scale(TRUE[:-1], PIXELS, survey(PIXELS), CAMERA)
    with pytest.raises(ValueError, match=r"survey_xyz must be \(8, 3\)"):
        fit_depth_scale(TRUE, PIXELS, survey(PIXELS)[:-1], CAMERA)
    flat = np.full_like(TRUE, 10.0)
    with pytest.raises(ValueError, match="different predicted depths"):
        fit_depth_scale(flat, PIXELS, survey(PIXELS), CAMERA, with_shift=True)


def test_bilinear_sampling():
    ramp = np.add.outer(np.arange(4.0), 10 * np.arange(5.0))  # value = y + 10 x
    got = sample_depth(ramp, np.array([[0.0, 0.0], [4.0, 3.0], [1.5, 2.25], [4.5, 0.0], [-0.1, 1.0]]))
    assert np.allclose(got[:3], [0.0, 43.0, 17.25]) and np.isnan(got[3:]).all()
    ramp[1, 2] = np.nan
    got = sample_depth(ramp, np.array([[2.0, 1.0], [2.5, 1.0], [3.0, 1.0], [3.0, 1.5]]))
    assert np.isnan(got[:2]).all() and np.allclose(got[2:], [31.0, 31.5])
    assert np.isnan(ScaleFit(2.0, 0.5, 0.0, 3, 3, True).apply(ramp)[1, 2])
