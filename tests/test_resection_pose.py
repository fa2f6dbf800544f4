"""Fast in-memory tests of the resection of one photo: the 4-point consensus, the refinement, the pose's checks and warnings."""

import itertools
import logging
import re
import warnings

import cv2
import numpy as np
import pytest
import scipy.optimize
from test_resection_fast import CAMERA, CONTROLS, SIZE

from facade3d import resection
from facade3d.camera import PinholeCamera
from facade3d.resection import (
    ResectionError,
    ResectionSettings,
    _agreeing,
    _check_not_degenerate,
    _consensus,
    _intrinsics,
    _project,
    _refine,
    resect_photo,
)

CENTRE = (CAMERA.cx, CAMERA.cy)
RVEC = cv2.Rodrigues(CAMERA.rotation)[0].ravel()
TVEC = -CAMERA.rotation @ CAMERA.center
# points in general position (no four coplanar): off the wall by up to 3 m towards the camera
SPREAD = np.column_stack([CONTROLS[:, 0], [0.0, -1.0, -2.5, -0.4, -3.0, -1.7, -0.8, -2.1], CONTROLS[:, 2]])
# a simple pose for exact arithmetic: no rotation, the camera 4 m behind the plane z = 0
SIMPLE_K = (1000.0, (500.0, 400.0))
SIMPLE_T = np.array([0.5, -0.25, 4.0])
POORLY_DETERMINED = (
    "photo p.jpg: the focal length is poorly determined ({:.0f} +- {:.0f} px): the control points are nearly coplanar and seen "
    "frontally; give focal_px or add points off the wall plane"
)
SCIPY_SUCCESS = re.compile(r"`[a-z]+` termination condition is satisfied\.|Both `ftol` and `xtol` termination conditions are satisfied\.")


def noisy(points, sigma=0.5, seed=1, camera=CAMERA):
    return camera.project(points)[0] + np.random.default_rng(seed).normal(0.0, sigma, (len(points), 2))


def resect(world, pixels, names=None, intrinsics=None, focal_source="sheet", focal_known=True, **settings):
    names = [f"G{k}" for k in range(len(world))] if names is None else names
    intrinsics = CAMERA.intrinsics if intrinsics is None else intrinsics
    return resect_photo("p.jpg", world, pixels, names, SIZE, intrinsics, focal_source, focal_known, ResectionSettings(**settings))


def unknown_focal(factor=1.2):
    guess = CAMERA.intrinsics.copy()
    guess[0, 0] = guess[1, 1] = factor * SIZE[0]
    return guess


def test_the_calibration_matrix_holds_the_focal_and_the_principal_point():
    assert _intrinsics(1700.0, (1023.5, 767.25)).tolist() == [[1700.0, 0.0, 1023.5], [0.0, 1700.0, 767.25], [0.0, 0.0, 1.0]]


def test_a_pose_projects_points_as_its_camera_does():
    projected = _project(RVEC, TVEC, CAMERA.focal_px, CENTRE, CONTROLS)
    assert projected.shape == (8, 2)
    np.testing.assert_allclose(projected, CAMERA.project(CONTROLS)[0], rtol=0, atol=1e-9)


def test_the_errors_are_the_euclidean_reprojection_errors_and_a_point_at_the_threshold_agrees():
    world = np.array([[0.0, 0.0, 1.0], [1.0, 0.5, 0.0], [-1.0, 1.0, 2.0], [0.5, -1.0, -1.0]])
    exact = _project(np.zeros(3), SIMPLE_T, *SIMPLE_K, world)
    pixels = exact + [[3.0, 4.0], [0.0, -2.0], [0.0, 0.0], [-6.0, 8.0]]
    error, _ = _agreeing(world, pixels, np.zeros(3), SIMPLE_T, *SIMPLE_K, 100.0)
    assert error.shape == (4,)
    np.testing.assert_allclose(error, [5.0, 2.0, 0.0, 10.0], rtol=1e-9, atol=1e-9)
    _, agree = _agreeing(world, pixels, np.zeros(3), SIMPLE_T, *SIMPLE_K, float(error[0]))
    assert agree.tolist() == [True, True, True, False]
    _, agree = _agreeing(world, pixels, np.zeros(3), SIMPLE_T, *SIMPLE_K, float(np.nextafter(error[0], 0.0)))
    assert agree.tolist() == [False, True, True, False]


def test_only_points_in_front_of_the_camera_agree():
    # depths 5 m, 0.5 m, exactly 0 (OpenCV then projects without dividing) and -5 m, each seen where it projects
    world = np.array([[0.0, 0.0, 1.0], [0.1, 0.2, -3.5], [1.0, 1.0, -4.0], [0.5, 0.5, -9.0]])
    pixels = _project(np.zeros(3), SIMPLE_T, *SIMPLE_K, world)
    assert np.isfinite(pixels).all()
    error, agree = _agreeing(world, pixels, np.zeros(3), SIMPLE_T, *SIMPLE_K, 1.0)
    assert error.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert agree.tolist() == [True, True, False, False]


def test_a_rotated_pose_agrees_with_its_own_projections():
    error, agree = _agreeing(CONTROLS, CAMERA.project(CONTROLS)[0], RVEC, TVEC, CAMERA.focal_px, CENTRE, 1e-6)
    assert agree.all() and error.max() < 1e-9
    behind = 2 * CAMERA.center - CONTROLS  # mirrored through the camera: the same pixels, behind it
    error, agree = _agreeing(behind, CAMERA.project(CONTROLS)[0], RVEC, TVEC, CAMERA.focal_px, CENTRE, 1e-6)
    assert not agree.any() and error.max() < 1e-9


def brute_force(world, pixels, focal, threshold, skip=()):
    """The consensus by its definition: of the 4-subsets' SQPnP poses, the first with most agreeing points, then least RMS."""
    K = _intrinsics(focal, CENTRE)
    best, best_key = None, None
    for k, subset in enumerate(itertools.combinations(range(len(world)), 4)):
        if k in skip:
            continue
        ok, rvec, tvec = cv2.solvePnP(world[list(subset)], pixels[list(subset)], K, None, flags=cv2.SOLVEPNP_SQPNP)
        rotation = cv2.Rodrigues(rvec)[0]
        error = np.linalg.norm(cv2.projectPoints(world, rvec, tvec, K, None)[0].reshape(-1, 2) - pixels, axis=1)
        agree = (error <= threshold) & ((world @ rotation.T + tvec.ravel())[:, 2] > 0)
        key = (-int(agree.sum()), np.sqrt(np.mean(error[agree] ** 2)) if agree.any() else np.inf)
        if best_key is None or key < best_key:
            best, best_key = (rvec, tvec, agree), key
    return best


@pytest.mark.parametrize("threshold", [2.0, 6.0])
def test_the_consensus_is_the_pose_most_points_agree_with_and_of_those_the_least_rms(threshold):
    world = np.vstack([CONTROLS, [[4.0, 0.0, 1.5], [6.0, 0.0, 5.5]]])
    pixels = noisy(world, sigma=1.0, seed=10)  # where the least RMS is not the least mean error, nor the least mean cube
    pixels[[2, 7]] += [[60.0, -20.0], [-15.0, 60.0]]  # two blunders
    rvec, tvec, agree = _consensus(world, pixels, CAMERA.focal_px, CENTRE, threshold, np.random.default_rng(0))
    expected = brute_force(world, pixels, CAMERA.focal_px, threshold)
    np.testing.assert_array_equal(rvec, expected[0])
    np.testing.assert_array_equal(tvec, expected[1])
    assert agree.tolist() == expected[2].tolist() and not agree[[2, 7]].any()


def test_of_poses_as_good_as_each_other_the_first_is_kept_and_none_agreeing_warns_of_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mean of an empty slice
        rvec, tvec, agree = _consensus(CONTROLS, noisy(CONTROLS), CAMERA.focal_px, CENTRE, -1.0, np.random.default_rng(0))
    K = _intrinsics(CAMERA.focal_px, CENTRE)
    _, first_rvec, first_tvec = cv2.solvePnP(CONTROLS[:4], noisy(CONTROLS)[:4], K, None, flags=cv2.SOLVEPNP_SQPNP)
    np.testing.assert_array_equal(rvec, first_rvec)
    np.testing.assert_array_equal(tvec, first_tvec)
    assert not agree.any()


def test_points_off_a_plane_are_resected_by_sqpnp():
    # OpenCV's default (iterative) solver needs six points off a plane; SQPnP takes four
    rvec, tvec, agree = _consensus(SPREAD, CAMERA.project(SPREAD)[0], CAMERA.focal_px, CENTRE, 1.0, np.random.default_rng(0))
    assert agree.all()
    np.testing.assert_allclose(rvec.ravel(), RVEC, atol=1e-8)
    np.testing.assert_allclose(tvec.ravel(), TVEC, atol=1e-6)


def test_a_subset_sqpnp_fails_on_is_skipped_and_the_search_goes_on(monkeypatch):
    solve, calls = cv2.solvePnP, []

    def failing_first_two(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise cv2.error("degenerate")
        if len(calls) == 2:
            return False, np.zeros((3, 1)), np.zeros((3, 1))
        return solve(*args, **kwargs)

    monkeypatch.setattr(cv2, "solvePnP", failing_first_two)
    pixels = noisy(CONTROLS)
    rvec, tvec, agree = _consensus(CONTROLS, pixels, CAMERA.focal_px, CENTRE, 2.0, np.random.default_rng(0))
    monkeypatch.setattr(cv2, "solvePnP", solve)
    expected = brute_force(CONTROLS, pixels, CAMERA.focal_px, 2.0, skip=(0, 1))
    assert len(calls) == 70 and agree.all()
    np.testing.assert_array_equal(rvec, expected[0])
    np.testing.assert_array_equal(tvec, expected[1])


def test_without_any_pose_there_is_no_consensus(monkeypatch):
    def degenerate(*args, **kwargs):
        raise cv2.error("degenerate")

    monkeypatch.setattr(cv2, "solvePnP", degenerate)
    assert _consensus(CONTROLS, noisy(CONTROLS), CAMERA.focal_px, CENTRE, 8.0, np.random.default_rng(0)) is None


class NoDraws:
    def choice(self, *args, **kwargs):
        raise AssertionError("the generator was drawn from")


def test_up_to_twelve_points_every_subset_is_tried_without_drawing_from_the_generator(monkeypatch):
    world = np.vstack([CONTROLS, [[4.0, 0.0, 1.5], [6.0, 0.0, 5.5], [8.0, 0.0, 4.0], [2.0, 0.0, 4.5]]])
    solve, subsets = cv2.solvePnP, []
    monkeypatch.setattr(cv2, "solvePnP", lambda w, *args, **kwargs: subsets.append(w.copy()) or solve(w, *args, **kwargs))
    _, _, agree = _consensus(world, CAMERA.project(world)[0], CAMERA.focal_px, CENTRE, 1.0, NoDraws())
    assert agree.all() and len(subsets) == 495
    np.testing.assert_array_equal(subsets[-1], world[8:])


def test_beyond_twelve_points_600_subsets_of_four_distinct_points_are_drawn(monkeypatch):
    world = np.vstack([CONTROLS, [[4.0, 0.0, 1.5], [6.0, 0.0, 5.5], [8.0, 0.0, 4.0], [2.0, 0.0, 4.5], [5.0, 0.0, 6.5]]])
    solve, subsets = cv2.solvePnP, []
    monkeypatch.setattr(cv2, "solvePnP", lambda w, *args, **kwargs: subsets.append(w.copy()) or solve(w, *args, **kwargs))
    _, _, agree = _consensus(world, CAMERA.project(world)[0], CAMERA.focal_px, CENTRE, 1.0, np.random.default_rng(5))
    assert agree.all() and len(subsets) == 600
    draws = np.random.default_rng(5)
    for subset in subsets:
        np.testing.assert_array_equal(subset, world[draws.choice(13, 4, replace=False)])
        assert len(np.unique(subset, axis=0)) == 4


def test_the_refinement_recovers_pose_and_focal_from_exact_points_off_a_plane():
    start_rvec, start_tvec = RVEC + [0.01, -0.02, 0.01], TVEC + [0.2, -0.1, 0.3]
    params, sigma, converged, reason = _refine(SPREAD, CAMERA.project(SPREAD)[0], start_rvec, start_tvec, 1500.0, CENTRE, True, 2000)
    assert params.shape == (7,)
    np.testing.assert_allclose(params, np.r_[RVEC, TVEC, 1700.0], rtol=1e-8, atol=1e-8)
    assert 0.0 <= sigma < 1e-3 and converged is True
    assert SCIPY_SUCCESS.fullmatch(reason)


def test_with_the_focal_known_only_the_pose_is_refined():
    params, sigma, converged, reason = _refine(
        CONTROLS, CAMERA.project(CONTROLS)[0], RVEC + 0.01, TVEC + 0.1, CAMERA.focal_px, CENTRE, False, 2000
    )
    assert params.shape == (6,) and sigma is None and converged
    np.testing.assert_allclose(params, np.r_[RVEC, TVEC], atol=1e-8)


def jacobian(params, world, step=1e-6):
    """Central differences of the reprojection residuals by the parameters (rvec, tvec, focal)."""

    def residuals(p):
        return cv2.projectPoints(world, p[:3], p[3:6], _intrinsics(p[6], CENTRE), None)[0].ravel()

    columns = []
    for k in range(len(params)):
        h = step * max(1.0, abs(params[k]))
        up, down = params.copy(), params.copy()
        up[k] += h
        down[k] -= h
        columns.append((residuals(up) - residuals(down)) / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("n", [4, 6])
def test_the_focals_sigma_is_the_residuals_variance_times_its_covariance(n):
    world = SPREAD[:n]
    pixels = noisy(world, sigma=1.0, seed=3)
    params, sigma, _, _ = _refine(world, pixels, RVEC, TVEC, 1700.0, CENTRE, True, 2000)
    residuals = (_project(params[:3], params[3:6], params[6], CENTRE, world) - pixels).ravel()
    J = jacobian(params, world)
    variance = residuals @ residuals / (2 * n - 7)  # degrees of freedom: 2 per point less 7 parameters
    assert sigma == pytest.approx(np.sqrt(variance * np.linalg.inv(J.T @ J)[6, 6]), rel=1e-3)


def test_a_focal_the_points_cannot_tell_has_an_infinite_sigma():
    on_axis = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, 3.0], [0.0, 0.0, 4.0]])  # all seen at the principal point
    params, sigma, _, _ = _refine(
        on_axis, np.tile([500.0, 400.0], (4, 1)), np.zeros(3), [0.0, 0.0, 5.0], 1000.0, (500.0, 400.0), True, 2000
    )
    assert sigma == float("inf") and params[6] == 1000.0


def test_the_refinement_stops_after_max_evaluations_unconverged_with_scipys_message():
    _, _, converged, reason = _refine(SPREAD, noisy(SPREAD), RVEC + 0.01, TVEC + 0.1, 1500.0, CENTRE, True, 1)
    assert converged is False and reason == "The maximum number of function evaluations is exceeded."


def test_the_refinement_is_levenberg_marquardt_within_the_evaluations_given(monkeypatch):
    solve, seen = scipy.optimize.least_squares, []
    monkeypatch.setattr(scipy.optimize, "least_squares", lambda *args, **kwargs: seen.append(kwargs) or solve(*args, **kwargs))
    _refine(SPREAD, noisy(SPREAD), RVEC, TVEC, 1700.0, CENTRE, True, 321)
    assert [(k["method"], k["max_nfev"]) for k in seen] == [("lm", 321)]


def test_the_result_holds_every_points_reprojection_and_the_refinements_outcome(caplog):
    world = np.vstack([CONTROLS, [[4.0, 0.0, 1.5], [6.0, 0.0, 5.5]]])
    pixels = noisy(world, sigma=0.3)
    pixels[3] += [30.0, 0.0]
    pixels[6] += [0.0, -20.0]
    names = [f"P{k}" for k in range(10)]
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(world, pixels, names=names)
    assert result.photo == "p.jpg" and result.names == names and result.names is not names
    assert result.focal_source == "sheet" and result.focal_sigma_px is None
    assert result.used.tolist() == [True] * 3 + [False] + [True] * 2 + [False] + [True] * 3
    np.testing.assert_allclose(result.reprojection_px, np.linalg.norm(result.camera.project(world)[0] - pixels, axis=1), rtol=1e-12)
    assert result.reprojection_px[3] == pytest.approx(30.0, abs=1.0) and result.reprojection_px[6] == pytest.approx(20.0, abs=1.0)
    assert result.converged is True and SCIPY_SUCCESS.fullmatch(result.reason)
    camera = result.camera
    assert (camera.width, camera.height, camera.focal_px, camera.cx, camera.cy) == (2048, 1536, 1700.0, CAMERA.cx, CAMERA.cy)
    np.testing.assert_allclose(camera.center, CAMERA.center, atol=0.05)
    assert caplog.messages == ["photo p.jpg: control point(s) rejected as blunders (> 8 px from the pose of the others): P3, P6"]


def test_whole_metres_and_whole_pixels_are_resected_as_floats():
    world = np.rint(CONTROLS).astype(int)
    pixels = np.rint(CAMERA.project(world)[0]).astype(int)
    result = resect(world, pixels)
    expected = resect(world.astype(float), pixels.astype(float))
    np.testing.assert_array_equal(result.camera.center, expected.camera.center)
    assert result.used.all() and result.reprojection_px.max() < 1.0


def test_the_consensus_draws_from_one_generator_seeded_by_the_settings(monkeypatch):
    consensus, generators = resection._consensus, []

    def spy(*args):
        generators.append((args[-1], args[-1].bit_generator.state if not generators else None))
        return consensus(*args)

    monkeypatch.setattr(resection, "_consensus", spy)
    for focal_known in (True, False):
        generators.clear()
        resect(SPREAD, CAMERA.project(SPREAD)[0], intrinsics=unknown_focal(1700.0 / 2048), focal_known=focal_known, seed=7)
        assert len(generators) == (1 if focal_known else 24)
        assert generators[0][1] == np.random.default_rng(7).bit_generator.state
        assert all(rng is generators[0][0] for rng, _ in generators)


def test_a_principal_point_off_the_centre_is_kept():
    off = PinholeCamera(2048, 1536, 1700.0, 1000.0, 800.0, CAMERA.rotation, CAMERA.center)
    result = resect(CONTROLS, off.project(CONTROLS)[0], intrinsics=off.intrinsics)
    assert (result.camera.cx, result.camera.cy) == (1000.0, 800.0)
    np.testing.assert_allclose(result.camera.center, CAMERA.center, atol=1e-6)
    np.testing.assert_allclose(result.camera.rotation, CAMERA.rotation, atol=1e-9)
    assert result.reprojection_px.max() < 1e-6 and result.rms_px < 1e-6


def test_a_pose_no_point_agrees_with_is_refused_naming_the_focal_and_its_source():
    message = (
        "photo p.jpg: only 0 of 8 control point(s) agree within 1e-09 px with focal 1700.0 px (sheet): "
        "check focal_px and the control points' pixels"
    )
    with pytest.raises(ResectionError, match=f"^{re.escape(message)}$"):
        resect(CONTROLS, noisy(CONTROLS), blunder_px=1e-9)


NINE = np.vstack([CONTROLS, [[4.0, 0.0, 5.5]]])
SHIFTS = [[30.0, 0.0], [0.0, 30.0], [-30.0, 0.0], [0.0, -30.0]]


def test_a_pose_two_thirds_of_the_points_agree_with_is_kept():
    pixels = noisy(NINE, sigma=0.2)
    pixels[[1, 4, 7]] += SHIFTS[:3]
    assert resect(NINE, pixels).used.sum() == 6


def test_a_pose_fewer_than_two_thirds_of_the_points_agree_with_is_refused():
    pixels = noisy(NINE, sigma=0.2)
    pixels[[1, 4, 7, 8]] += SHIFTS
    with pytest.raises(ResectionError, match=r"^photo p\.jpg: only 5 of 9 control point\(s\) agree within 8\.0 px with focal 1700\.0 px"):
        resect(NINE, pixels)


def test_of_five_points_the_four_that_agree_are_enough():
    pixels = noisy(CONTROLS[:5], sigma=0.2)
    pixels[0] += [150.0, -120.0]
    assert resect(CONTROLS[:5], pixels).used.tolist() == [False, True, True, True, True]


def test_with_the_focal_unknown_and_too_few_points_to_estimate_it_the_guess_is_used_and_warned_about(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(
            SPREAD[:5], CAMERA.project(SPREAD[:5])[0], intrinsics=CAMERA.intrinsics, focal_source="EXIF guess", focal_known=False
        )
    assert caplog.messages == ["photo p.jpg: focal length unknown and only 5 control points (6 estimate it): using the EXIF guess"]
    assert result.focal_source == "EXIF guess" and result.camera.focal_px == 1700.0 and result.focal_sigma_px is None


def test_a_known_focal_is_neither_estimated_nor_warned_about(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(SPREAD, CAMERA.project(SPREAD)[0])
    assert caplog.messages == [] and result.focal_source == "sheet" and result.focal_sigma_px is None


def test_an_exif_focal_the_points_refuse_is_estimated_instead_and_warned_about(caplog):
    cropped = unknown_focal(1700.0 / 1.5 / SIZE[0])  # a copy cropped to two thirds keeps the camera's 35 mm focal
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(SPREAD, CAMERA.project(SPREAD)[0], intrinsics=cropped, focal_source="EXIF")
    assert result.focal_source == "estimated from 8 control points"
    assert result.camera.focal_px == pytest.approx(1700.0, rel=1e-6)
    assert len(caplog.messages) == 1 and caplog.messages[0].startswith("photo p.jpg: only ")
    assert caplog.messages[0].endswith(
        "(EXIF): check focal_px and the control points' pixels; estimating the focal length from "
        "the 8 control points instead (a cropped or resized photo keeps its camera's EXIF)"
    )


@pytest.mark.parametrize("source, points", [("sheet", 8), ("EXIF", 5)])
def test_a_sheet_focal_or_too_few_points_to_estimate_it_keeps_the_refusal(source, points):
    cropped = unknown_focal(1700.0 / 1.5 / SIZE[0])
    with pytest.raises(ResectionError, match=rf"^photo p\.jpg: only \d of {points} control point\(s\) agree .* \({source}\): check"):
        resect(SPREAD[:points], CAMERA.project(SPREAD[:points])[0], intrinsics=cropped, focal_source=source)


def test_six_points_off_a_plane_estimate_the_focal(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(SPREAD[:6], CAMERA.project(SPREAD[:6])[0], intrinsics=unknown_focal(), focal_source="default", focal_known=False)
    assert result.focal_source == "estimated from 6 control points" and caplog.messages == []
    assert result.camera.focal_px == pytest.approx(1700.0, rel=1e-8) and 0.0 <= result.focal_sigma_px < 1e-3
    np.testing.assert_allclose(result.camera.center, CAMERA.center, atol=1e-6)
    np.testing.assert_allclose(result.camera.rotation, CAMERA.rotation, atol=1e-9)


def test_the_focal_search_spans_the_range_times_the_longer_side_in_24_steps(monkeypatch):
    consensus, focals = resection._consensus, []
    monkeypatch.setattr(resection, "_consensus", lambda w, p, focal, *args: focals.append(focal) or consensus(w, p, focal, *args))
    resect(SPREAD, CAMERA.project(SPREAD)[0], intrinsics=unknown_focal(), focal_known=False, focal_range=(0.5, 2.0))
    np.testing.assert_allclose(focals, np.geomspace(1024.0, 4096.0, 24), rtol=1e-12)
    assert all(type(f) is float for f in focals)


def test_the_estimated_focal_counts_the_points_most_focals_agree_with(caplog):
    pixels = CAMERA.project(SPREAD)[0]
    pixels[5] += [0.0, 40.0]
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(SPREAD, pixels, intrinsics=unknown_focal(), focal_known=False)
    assert result.focal_source == "estimated from 7 control points" and not result.used[5]
    assert result.camera.focal_px == pytest.approx(1700.0, rel=1e-8)
    assert caplog.messages == ["photo p.jpg: control point(s) rejected as blunders (> 8 px from the pose of the others): G5"]


def test_of_the_focals_most_points_agree_with_the_refinement_starts_from_the_best_reprojecting(monkeypatch):
    masks = [np.arange(8) != 0, np.arange(8) != 1]  # 7 points agree either way
    trials, refine, refined = [], resection._refine, []

    def consensus(*args):
        trials.append(1)
        return RVEC.copy(), TVEC.copy(), masks[len(trials) % 2]

    def spy(*args):
        refined.append((args, refine(*args)))
        return refined[-1][1]

    monkeypatch.setattr(resection, "_consensus", consensus)
    monkeypatch.setattr(resection, "_refine", spy)
    result = resect(SPREAD, noisy(SPREAD), intrinsics=unknown_focal(), focal_known=False)
    scored, (first, last) = refined[:24], (refined[24][0], refined[-1])
    rms = [np.sqrt(np.mean((_project(p[:3], p[3:6], p[6], CENTRE, w) - x) ** 2)) for (w, x, *_), (p, *_) in scored]
    best = scored[int(np.argmin(rms))][1][0]
    np.testing.assert_array_equal(first[2], best[:3])
    np.testing.assert_array_equal(first[3], best[3:6])
    assert first[4] == best[6] and len(first[0]) == 8  # then every point agrees
    assert result.camera.focal_px == last[1][0][6] != best[6] and result.focal_sigma_px == last[1][1]


def test_a_pose_whose_agreeing_points_do_not_change_is_refined_once(monkeypatch):
    refine, calls = resection._refine, []
    monkeypatch.setattr(resection, "_refine", lambda *args: calls.append(len(args[0])) or refine(*args))
    resect(CONTROLS, noisy(CONTROLS))
    assert calls == [8]


def test_every_refinement_is_levenberg_marquardt_within_max_evaluations(monkeypatch):
    solve, seen = scipy.optimize.least_squares, []
    monkeypatch.setattr(scipy.optimize, "least_squares", lambda *args, **kwargs: seen.append(kwargs) or solve(*args, **kwargs))
    resect(SPREAD, noisy(SPREAD), intrinsics=unknown_focal(), focal_known=False, max_evaluations=1234)
    assert len(seen) >= 2 and all((k["method"], k["max_nfev"]) == ("lm", 1234) for k in seen)


def test_the_pose_is_refined_at_most_three_times_while_its_agreeing_points_change(monkeypatch):
    pixels = CAMERA.project(CONTROLS)[0]
    pixels[7] += [8.5, 0.0]  # 8.5 px off the true pose, 7.5 px off one 7 mm to the camera's right
    poses, calls = [np.r_[RVEC, TVEC + [0.007, 0.0, 0.0]], np.r_[RVEC, TVEC]], []

    def alternating(world, *args):
        calls.append(len(world))
        return poses[(len(calls) - 1) % 2].copy(), None, True, "fake"

    monkeypatch.setattr(resection, "_consensus", lambda *args: (RVEC.copy(), TVEC.copy(), None))
    monkeypatch.setattr(resection, "_refine", alternating)
    result = resect(CONTROLS, pixels)
    assert calls == [7, 8, 7]
    assert result.used.tolist() == [True] * 7 + [False] and result.reason == "fake"
    np.testing.assert_allclose(result.camera.center, CAMERA.center - CAMERA.rotation.T @ [0.007, 0.0, 0.0], atol=1e-9)


def alternating_refinements(monkeypatch, last_focal):
    """Refinements that alternate between the true pose and one 7 mm to the camera's right (which takes G7 back in), the
    fourth with focal ``last_focal``; the consensus finds the true pose at one focal only."""
    poses, calls = [np.r_[RVEC, TVEC, 1700.0], np.r_[RVEC, TVEC + [0.007, 0.0, 0.0], 1700.0]], []
    found = iter([(RVEC.copy(), TVEC.copy(), np.ones(8, dtype=bool))])
    monkeypatch.setattr(resection, "_consensus", lambda *args: next(found, None))

    def alternating(*args):
        calls.append(1)
        return poses[len(calls) % 2].copy() if len(calls) < 4 else np.r_[RVEC, TVEC, last_focal], 1.0, True, "fake"

    monkeypatch.setattr(resection, "_refine", alternating)
    pixels = CAMERA.project(CONTROLS)[0]
    pixels[7] += [8.5, 0.0]  # 8.5 px off the true pose, 7.5 px off the other
    return pixels


@pytest.mark.parametrize("focal", [0.0, -1700.0, float("inf"), float("nan")])
def test_a_diverged_focal_is_refused(monkeypatch, focal):
    pixels = alternating_refinements(monkeypatch, focal)
    message = f"photo p.jpg: the resection diverged (focal {focal}): give focal_px in the sample sheet"
    with pytest.raises(ResectionError, match=f"^{re.escape(message)}$"):
        resect(CONTROLS, pixels, intrinsics=unknown_focal(), focal_known=False)


def test_a_small_positive_focal_is_not_diverged(monkeypatch):
    pixels = alternating_refinements(monkeypatch, 0.5)
    result = resect(CONTROLS, pixels, intrinsics=unknown_focal(), focal_known=False)
    assert result.camera.focal_px == 0.5 and result.focal_source == "estimated from 8 control points"


def test_a_focal_poorly_determined_by_a_wall_seen_frontally_is_warned_about(caplog):
    frontal = PinholeCamera.look_at([5.0, -15.0, 3.5], [5.0, 0.0, 3.5], 2048, 1536, 1700.0)
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(CONTROLS, noisy(CONTROLS, sigma=1.0, camera=frontal), intrinsics=unknown_focal(), focal_known=False)
    focal, sigma = result.camera.focal_px, result.focal_sigma_px
    assert 0.05 * focal < sigma < focal
    assert caplog.messages == [POORLY_DETERMINED.format(focal, sigma)]


@pytest.mark.parametrize(("sigma", "warned"), [(85.0, False), (np.nextafter(85.0, 86.0), True)])
def test_a_focal_sigma_beyond_5_percent_is_warned_about(monkeypatch, caplog, sigma, warned):
    monkeypatch.setattr(resection, "_refine", lambda *args: (np.r_[RVEC, TVEC, 1700.0], sigma, True, "fake"))
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(CONTROLS, CAMERA.project(CONTROLS)[0], intrinsics=unknown_focal(), focal_known=False)
    assert result.camera.focal_px == 1700.0 and result.focal_sigma_px == sigma  # 85 px is 5 % of it
    assert caplog.messages == ([POORLY_DETERMINED.format(1700.0, 85.0)] if warned else [])


def test_a_focal_well_determined_by_points_off_a_plane_is_not_warned_about(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        result = resect(SPREAD, noisy(SPREAD, sigma=0.3), intrinsics=unknown_focal(), focal_known=False)
    assert 0.0 < result.focal_sigma_px < 0.05 * result.camera.focal_px and caplog.messages == []
    assert result.camera.focal_px == pytest.approx(1700.0, rel=0.02)


def test_without_any_pose_at_any_focal_length_the_resection_is_refused(monkeypatch):
    monkeypatch.setattr(resection, "_consensus", lambda *args: None)
    with pytest.raises(ResectionError, match=r"^photo p\.jpg: no pose agrees with the control points at any focal length$"):
        resect(SPREAD, CAMERA.project(SPREAD)[0], intrinsics=unknown_focal(), focal_known=False)
    with pytest.raises(ResectionError, match=r"^photo p\.jpg: SQPnP found no pose for the control points G0, G1, G2, G3, G4, G5, G6, G7$"):
        resect(SPREAD, CAMERA.project(SPREAD)[0])


def test_a_wall_and_camera_in_one_plane_are_refused_naming_the_points():
    grazing = PinholeCamera.look_at([-15.0, -0.5, 3.5], [5.0, 0.0, 3.5], 2048, 1536, 1700.0)
    message = (
        "photo p.jpg: the control points G0, G1, G2, G3, G4, G5, G6, G7 and the camera lie in one plane (the wall is seen edge-on): "
        "no pose can be found; use a photo taken from in front of the wall"
    )
    with pytest.raises(ResectionError, match=f"^{re.escape(message)}$"):
        resect(CONTROLS, grazing.project(CONTROLS)[0], intrinsics=grazing.intrinsics)


def flat(thickness):
    """12 points around the origin spanning 2 x 1 x ``2 * thickness`` m: singular values exactly 2, 1 and 2 * thickness."""
    axes = [[1.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, thickness]]
    return np.array([sign * np.array(axis) for sign in (1.0, -1.0) for axis in axes for _ in range(2)])


def camera_at(center, target=(0.0, 0.0, 0.0)):
    return PinholeCamera.look_at(center, target, 640, 480, 500.0, up=(0.0, 1.0, 0.0))


@pytest.mark.parametrize(
    ("thickness", "offset", "refused"),
    [
        (0.0, 0.0, True),
        (0.01, 0.5, True),  # 1 % thick, the camera 2.5 % of its distance off the plane
        (0.015, 0.5, True),  # thinner than 2 % of the points' length, not of their width
        (0.02, 0.0, False),  # exactly 2 % thick is not flat
        (0.04, 0.0, False),
        (0.0, 1.0, False),  # the camera exactly 5 % of its distance off the plane
        (0.0, 0.99, True),
        (0.0, 12.0, False),  # seen at 37 degrees
    ],
)
def test_points_flat_with_the_camera_in_their_plane_are_refused(thickness, offset, refused):
    camera = camera_at([np.sqrt(400.0 - offset**2), 0.0, offset])  # 20 m from the points' centre, offset m off their plane
    if not refused:
        _check_not_degenerate(flat(thickness), camera, list("ABCDEFGHIJKL"), "photo p.jpg")
        return
    message = (
        "photo p.jpg: the control points A, B, C, D, E, F, G, H, I, J, K, L and the camera lie in one plane (the wall is seen edge-on): "
        "no pose can be found; use a photo taken from in front of the wall"
    )
    with pytest.raises(ResectionError, match=f"^{re.escape(message)}$"):
        _check_not_degenerate(flat(thickness), camera, list("ABCDEFGHIJKL"), "photo p.jpg")


def test_the_plane_test_is_about_the_points_centre_not_the_origin():
    shift = np.array([3.0, 4.0, 50.0])
    _check_not_degenerate(flat(0.0) + shift, camera_at(shift + [np.sqrt(391.0), 0.0, 3.0], shift), ["A"], "here")  # 15 % of 20 m above
    with pytest.raises(ResectionError, match="^here: the control points A and the camera lie in one plane"):
        _check_not_degenerate(flat(0.0) + shift, camera_at(shift + [20.0, 0.0, 0.5], shift), ["A"], "here")
