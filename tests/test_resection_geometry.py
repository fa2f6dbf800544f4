"""Fast tests of the resection's wall geometry: wall planes, rays on them, the facade's points and outline, point errors."""

import logging
import re
import warnings

import numpy as np
import pytest
from test_resection_fast import CAMERA, GCP_PATH, WALL, WALL_CORNERS

import facade3d.resection as resection
from facade3d.camera import PinholeCamera
from facade3d.resection import (
    FacadeResection,
    PhotoResection,
    ResectionError,
    ResectionSettings,
    WallPlane,
    _check_survey_near,
    _hidden_behind,
    facade_points,
    fit_wall_planes,
    outline_on_corners,
    photo_name,
    point_errors,
    ray_plane,
    rays_plane,
    wall_outline,
)

# world -> camera for a camera looking along +y (x right, z up): its rays' world directions are exact
FACING_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# a camera at the origin looking along +z whose principal point is off-centre in a 2048 x 1536 photo: pixel (u, v) is the
# ray (x, y, 1) with u = 1024 x + 1023.5 and v = 1024 y + 767.5, so the photo's border pixels -0.5 and W - 0.5, H - 0.5 are exact
AXIS = PinholeCamera(2048, 1536, 1024.0, 1023.5, 767.5, np.eye(3), np.zeros(3))
SKEWED = PinholeCamera(
    640, 480, 500.0, 300.0, 260.0, PinholeCamera.look_at([2.0, -9.0, 1.5], [4.0, 0.0, 3.5], 640, 480, 1.0).rotation, [2.0, -9.0, 1.5]
)


def wall(xs, y, zs):
    """Grid points on the vertical plane y = ``y``."""
    return np.array([[x, y, z] for x in xs for z in zs], dtype=np.float64)


def named(prefix, points):
    return [f"{prefix}{k}" for k in range(len(points))]


def fit(*parts, camera=CAMERA.center, **settings):
    """Wall planes of (prefix, points) parts, their point ids the prefix and the index within the part."""
    points = np.vstack([p for _, p in parts])
    ids = [i for prefix, p in parts for i in named(prefix, p)]
    return fit_wall_planes(points, ids, np.asarray(camera, dtype=np.float64), ResectionSettings(**settings))


def ids_of(plane):
    return sorted({i.rstrip("0123456789") for i in plane.point_ids})


# --- fit_wall_planes -------------------------------------------------------------------------------------------------


def test_fewer_than_three_wall_points_are_refused_with_the_count():
    with pytest.raises(ValueError, match=r"^2 wall point\(s\) on the facade; a wall plane needs 3$"):
        fit_wall_planes(np.zeros((2, 3)), ["a", "b"], CAMERA.center, ResectionSettings())


def test_three_points_give_the_first_plane_through_them_facing_the_camera():
    points = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [2.0, 0.0, 3.0]]  # a list: any (n, 3) array-like
    (plane,) = fit_wall_planes(points, ["a", "b", "c"], CAMERA.center, ResectionSettings())
    assert plane.point_ids == ("a", "b", "c") and plane.rms_m == 0.0
    np.testing.assert_allclose(plane.centre, [2.0, 0.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(plane.normal, [0.0, -1.0, 0.0], atol=1e-12)


def test_the_normal_points_to_the_camera_whichever_side_it_is_on():
    points = wall(np.linspace(0, 10, 5), 0.0, np.linspace(0, 7, 4))
    for side in (-1.0, 1.0):
        (plane,) = fit(("W", points), camera=[3.0, 12.0 * side, 1.6])
        np.testing.assert_allclose(plane.normal, [0.0, side, 0.0], atol=1e-12)
        np.testing.assert_allclose(plane.centre, [5.0, 0.0, 3.5], rtol=1e-12)


def test_the_rms_is_that_of_the_points_distances_to_their_plane():
    # symmetric offsets +-d: the plane is y = 2 exactly and every point lies d from it
    d = 0.01
    points = np.array([[0.0, 2 + d, 0.0], [10.0, 2 - d, 0.0], [0.0, 2 - d, 7.0], [10.0, 2 + d, 7.0]])
    (plane,) = fit(("W", points))
    assert plane.rms_m == pytest.approx(d, rel=1e-9)
    np.testing.assert_allclose(plane.centre, [5.0, 2.0, 3.5], rtol=1e-12)
    assert plane.point_ids == ("W0", "W1", "W2", "W3")


def test_a_later_plane_needs_min_plane_points():
    front = wall(np.linspace(0, 8, 5), 0.0, np.linspace(0, 6, 4))
    bay = wall([10.0, 11.0], -1.0, [1.0, 2.0, 3.0])  # 6 points 1 m in front
    planes = fit(("F", front), ("B", bay))
    assert [ids_of(p) for p in planes] == [["F"], ["B"]] and planes[1].point_ids == tuple(named("B", bay))
    np.testing.assert_allclose(planes[1].normal, [0.0, -1.0, 0.0], atol=1e-12)
    assert [ids_of(p) for p in fit(("F", front), ("B", bay[:5]))] == [["F"]]
    assert [ids_of(p) for p in fit(("F", front), ("B", bay[:5]), min_plane_points=5)] == [["F"], ["B"]]
    assert [ids_of(p) for p in fit(("F", front), ("B", bay[[0, 1, 3]]), min_plane_points=3)] == [["F"], ["B"]]


def test_a_later_plane_of_fewer_than_min_plane_points_is_not_found_even_holding_every_control_point():
    front = wall(np.linspace(0, 8, 5), 0.0, np.linspace(0, 6, 4))
    bay = wall([10.0, 11.0], -1.0, [1.0, 2.0])  # 4 control points 1 m in front: a plane, but not of min_plane_points (6)
    assert [ids_of(p) for p in fit(("F", front), ("gcp:B", bay))] == [["F"]]
    assert [ids_of(p) for p in fit(("F", front), ("gcp:B", bay), min_plane_points=4)] == [["gcp:B"], ["F"]]


# three walls: A the largest, B a bay in front of it, C a small one further out and to the right holding the control points
WALL_A = wall(np.linspace(0, 10, 6), 0.0, np.linspace(0, 7, 5))
WALL_B = wall(np.linspace(12, 16, 5), -1.0, np.linspace(0.5, 6.5, 4))
WALL_C = wall(np.linspace(20, 23, 5), -2.0, [1.0, 4.0])


def test_the_plane_with_most_control_points_comes_first_and_max_planes_bounds_all_of_them():
    planes = fit(("A", WALL_A), ("B", WALL_B), ("gcp:C", WALL_C))
    assert [ids_of(p) for p in planes] == [["gcp:C"], ["A"], ["B"]]
    # C, found third, is still found with max_planes 2 (the loop runs while at most max_planes are found)
    assert [ids_of(p) for p in fit(("A", WALL_A), ("B", WALL_B), ("gcp:C", WALL_C), max_planes=2)] == [["gcp:C"], ["A"]]
    assert [ids_of(p) for p in fit(("A", WALL_A), ("B", WALL_B), ("gcp:C", WALL_C), max_planes=1)] == [["A"]]
    assert [ids_of(p) for p in fit(("A", WALL_A), ("B", WALL_B), ("C", WALL_C))] == [["A"], ["B"], ["C"]]


def test_of_planes_with_as_many_control_points_the_largest_comes_first():
    ids_a, ids_b = named("A", WALL_A), named("B", WALL_B)
    ids_a[0], ids_b[0] = "gcp:A", "gcp:B"
    points = np.vstack([WALL_A, WALL_B])
    planes = fit_wall_planes(points, ids_a + ids_b, CAMERA.center, ResectionSettings())
    assert [p.point_ids for p in planes] == [tuple(ids_a), tuple(ids_b)]
    ids_b[1] = "gcp:B1"
    planes = fit_wall_planes(points, ids_a + ids_b, CAMERA.center, ResectionSettings())
    assert [p.point_ids for p in planes] == [tuple(ids_b), tuple(ids_a)]


def test_other_planes_need_015_of_the_primarys_points():
    primary = wall(np.linspace(0, 10, 6), 0.0, np.linspace(0, 7, 10))  # 60 points: others need 9
    for count, kept in ((9, True), (8, False)):
        bay = wall([12.0, 13.0, 14.0], -1.0, [1.0, 2.0, 3.0])[:count]
        assert [ids_of(p) for p in fit(("F", primary), ("B", bay))] == ([["F"], ["B"]] if kept else [["F"]])


def test_other_planes_are_kept_up_to_max_setback_m_from_the_primary():
    front = wall(np.linspace(0, 8, 5), 0.0, np.linspace(0, 6, 4))
    bay = wall([10.0, 11.0], -1.0, [1.0, 2.0, 3.0, 4.0])
    for setback, kept in ((5.0, True), (5.25, False)):
        planes = fit(("F", front), ("B", bay - [0.0, setback - 1.0, 0.0]))
        assert [ids_of(p) for p in planes] == ([["F"], ["B"]] if kept else [["F"]])
    # a wall further behind than max_setback_m (off to the side, so not hidden) is left out too
    assert [ids_of(p) for p in fit(("F", front), ("B", bay + [20.0, 7.0, 0.0]))] == [["F"]]
    assert [ids_of(p) for p in fit(("F", front), ("B", bay + [20.0, 7.0, 0.0]), max_setback_m=8.0)] == [["F"], ["B"]]


def test_a_plane_half_hidden_behind_the_primary_is_left_out():
    behind = wall([4.0, 6.0], 2.0, [2.0, 3.5, 5.0])  # the facade's wall hides these from the camera
    past = wall([20.0, 22.0], 2.0, [2.0, 3.5, 5.0])  # seen past its right edge
    assert [ids_of(p) for p in fit(("A", WALL_A), ("D", np.vstack([behind, past])))] == [["A"]]
    assert [ids_of(p) for p in fit(("A", WALL_A), ("D", np.vstack([behind[:5], past])))] == [["A"], ["D"]]


def test_a_wall_seen_beyond_80_degrees_from_its_normal_is_left_out_and_logged(caplog):
    side = np.array([[20.0, y, z] for y in (-2.0, -1.0, 1.0, 2.0) for z in (1.0, 3.0, 5.0)])  # the wall x = 20
    for degrees, kept in ((79.0, True), (81.0, False)):
        angle = np.radians(degrees)
        camera = np.array([5.0, 0.0, 3.5]) + 20.0 * np.array([np.sin(angle), -np.cos(angle), 0.0])  # from WALL_A's centre
        caplog.clear()
        with caplog.at_level(logging.INFO, logger="facade3d.resection"):
            planes = fit(("A", WALL_A), ("S", side), camera=camera)
        assert planes[0].point_ids == tuple(named("A", WALL_A)) if kept else [ids_of(p) for p in planes] == [["S"]]
        edge_on = ["a plane of 30 survey points is seen edge-on from the camera: another wall, left out"]
        assert [r.getMessage() for r in caplog.records if r.levelno == logging.INFO] == ([] if kept else edge_on)


def test_no_plane_facing_the_camera_is_an_error_naming_the_point_count():
    points = wall(np.linspace(0, 10, 5), 0.0, np.linspace(0, 7, 4))
    with pytest.raises(ValueError, match=r"^no wall plane faces the camera among 20 survey point\(s\) of the facade$"):
        fit(("W", points), camera=[50.0, -1.0, 3.5])
    collinear = np.column_stack([np.arange(5.0), np.zeros(5), np.zeros(5)])  # RANSAC finds no plane
    with pytest.raises(ValueError, match=r"^no wall plane faces the camera among 5 survey point\(s\) of the facade$"):
        fit(("L", collinear))


def test_each_ransac_round_draws_from_the_seed_plus_the_planes_found(monkeypatch):
    calls = []

    def spy(points, threshold, seed):
        calls.append((len(points), threshold, seed))
        return ransac(points, threshold, seed=seed)

    ransac = resection.ransac_plane
    monkeypatch.setattr(resection, "ransac_plane", spy)
    fit(("A", WALL_A), ("B", WALL_B), ("C", WALL_C), seed=7, wall_inlier_m=0.02)
    assert calls == [(60, 0.02, 7), (30, 0.02, 8), (10, 0.02, 9)]


# --- _hidden_behind ------------------------------------------------------------------------------------------------------

FACADE = WallPlane(np.array([5.0, 0.0, 3.5]), np.array([0.0, -1.0, 0.0]), (), 0.0)
OUTLINE = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.0, 7.0], [0.0, 0.0, 7.0]])


def hidden(points, camera, **kwargs):
    return _hidden_behind(np.array(points, dtype=np.float64), FACADE, OUTLINE, np.array(camera, dtype=np.float64), **kwargs).tolist()


def test_points_more_than_grow_m_behind_the_wall_are_hidden_from_a_camera_straight_in_front():
    points = [[4.0, 0.5, 3.0], [4.0, 0.3, 3.0], [4.0, 0.2, 3.0], [4.0, -0.5, 3.0]]  # 0.5, exactly 0.3 and 0.2 behind; 0.5 in front
    assert hidden(points, [4.0, -12.0, 3.0]) == [True, False, False, False]
    assert hidden(points, [4.0, -12.0, 3.0], grow_m=0.1) == [True, True, True, False]


def test_a_sight_line_crossing_the_wall_within_grow_m_of_its_outline_is_hidden():
    # each seen from straight in front: its sight line crosses the plane at its own s, t
    for x, z, expected in ((10.25, 3.0, True), (10.3, 3.0, False), (-0.25, 3.0, True), (5.0, 7.25, True), (5.0, -0.5, False)):
        assert hidden([[x, 1.0, z]], [x, -12.0, z], grow_m=0.25) == [expected]


def test_a_point_behind_the_wall_seen_past_its_edge_is_not_hidden():
    # 4 m behind the wall's left part: a camera 4 m in front to its right sees it through the wall (at x = 3),
    # one far to the right past the wall's edge (at x = 15.5)
    assert hidden([[1.0, 4.0, 3.0]], [5.0, -4.0, 3.0]) == [True]
    assert hidden([[1.0, 4.0, 3.0]], [30.0, -4.0, 3.0]) == [False]


def test_no_point_is_hidden_by_an_outline_spanning_no_area():
    line = OUTLINE[:2]
    result = _hidden_behind(np.array([[4.0, 0.5, 0.0], [5.0, 2.0, 0.0]]), FACADE, line, np.array([4.0, -12.0, 0.0]))
    assert result.dtype == bool and result.tolist() == [False, False]


def test_a_point_as_far_out_as_the_camera_is_not_hidden_and_raises_no_floating_point_warning():
    # its sight line runs along the wall's plane (t = -12 / 0), with no component along the normal (-inf * 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert hidden([[13.0, -12.0, 3.0], [4.0, 0.5, 3.0]], [4.3, -12.0, 3.1]) == [False, True]


# --- ray_plane, rays_plane -------------------------------------------------------------------------------------------


def test_the_rays_of_pixels_meet_the_plane_where_the_points_they_see_lie():
    plane = WallPlane(np.array([3.0, 1.0, 2.0]), np.array([0.0, -0.8, 0.6]), (), 0.0)  # a wall leaning back: (0, 0.6, 0.8) is up it
    s_t = np.array([[0.0, 0.0], [3.0, 1.0], [-2.0, 2.5]])
    targets = plane.centre + s_t[:, :1] * [1.0, 0.0, 0.0] + s_t[:, 1:] * [0.0, 0.6, 0.8]
    pixels = SKEWED.project(targets)[0]
    np.testing.assert_allclose(ray_plane(SKEWED, pixels, plane), targets, rtol=1e-12, atol=1e-12)


def test_the_offset_moves_the_plane_into_the_wall_per_point_or_for_all():
    pixels = SKEWED.project(np.array([[4.0, 0.0, 3.0], [6.0, 0.0, 1.0]]))[0]
    near = ray_plane(SKEWED, pixels, WALL)
    deep = ray_plane(SKEWED, pixels, WALL, 0.4)
    np.testing.assert_allclose(deep[:, 1], [0.4, 0.4], rtol=1e-12)
    each = ray_plane(SKEWED, pixels, WALL, np.array([0.0, 0.4]))
    np.testing.assert_allclose(each, [near[0], deep[1]], rtol=1e-12, atol=1e-12)
    # and on the ray: 0.4 m deeper along y is (0.4 / 9) of the way from the camera (y = -9) past the wall again
    np.testing.assert_allclose(deep - SKEWED.center, (near - SKEWED.center) * (9.4 / 9.0), rtol=1e-12, atol=1e-12)


def test_rays_of_any_length_in_the_camera_frame_meet_the_plane_at_one_point():
    camera = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, -10.0, 2.0]))
    rays = np.array([[0.0, 0.0, 1.0], [0.2, -0.1, 1.0], [0.6, -0.3, 3.0]])
    np.testing.assert_allclose(rays_plane(camera, rays, WALL), [[1.0, 0.0, 2.0], [3.0, 0.0, 3.0], [3.0, 0.0, 3.0]], rtol=1e-12)
    np.testing.assert_allclose(rays_plane(camera, rays, WALL, 0.5)[1], [3.1, 0.5, 3.05], rtol=1e-12)
    pixels = np.array([[300.0, 260.0], [400.0, 210.0]])  # rays 0 and 1
    np.testing.assert_allclose(ray_plane(camera, pixels, WALL), [[1.0, 0.0, 2.0], [3.0, 0.0, 3.0]], rtol=1e-12)


def test_rays_parallel_to_the_plane_or_meeting_it_behind_or_at_the_camera_give_nan():
    rays = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])  # along the wall, away from it, towards it
    in_front = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, -10.0, 2.0]))
    met = rays_plane(in_front, rays, WALL)
    assert np.isnan(met[:2]).all() and met[2].tolist() == [1.0, 0.0, 2.0]
    # from behind the wall the ray parallel to it has t = 3 / 0 = +inf, and the one looking towards +y meets it behind the camera
    behind = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, 3.0, 2.0]))
    met = rays_plane(behind, rays, WALL)
    assert np.isnan(met[[0, 2]]).all() and met[1].tolist() == [1.0, 0.0, 2.0]
    on_it = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, 0.0, 2.0]))
    assert np.isnan(rays_plane(on_it, rays, WALL)).all()  # t = 0 is not in front


def test_rays_along_the_plane_or_from_a_camera_on_it_raise_no_floating_point_warnings():
    rays = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # t = -10 / 0, then 0 / 0 from the camera on the wall
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for y in (-10.0, 0.0):
            rays_plane(PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, y, 2.0])), rays, WALL)


def test_pixels_given_as_float32_meet_the_plane_where_the_same_pixels_in_float64_do():
    pixels = SKEWED.project(np.array([[4.3, 0.0, 3.1], [6.7, 0.0, 1.3], [0.9, 0.0, 5.9]]))[0].astype(np.float32)
    np.testing.assert_array_equal(ray_plane(SKEWED, pixels, WALL), ray_plane(SKEWED, pixels.astype(np.float64), WALL))


def test_a_plane_nearer_than_the_rays_length_is_met():
    camera = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, -0.5, 2.0]))  # 0.5 m in front of the wall
    met = rays_plane(camera, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.25]]), WALL)  # t = 0.5 and 2
    np.testing.assert_allclose(met, [[1.0, 0.0, 2.0], [1.0, 0.0, 2.0]], rtol=1e-12)


# --- facade_points ---------------------------------------------------------------------------------------------------


def test_no_points_are_no_facade_points():
    result = facade_points(CAMERA, None, np.zeros((0, 3)))
    assert result.dtype == bool and result.shape == (0,)
    assert facade_points(CAMERA, WALL_CORNERS, np.zeros((0, 3))).dtype == bool


def test_without_corners_the_photo_reaches_half_a_pixel_past_the_border_pixels_inclusive():
    # pixel u = 1024 x / z + 1023.5, v = 1024 y / z + 767.5 exactly
    border = [[-1.0, 0.0], [1.0, 0.0], [0.0, -0.75], [0.0, 0.75]]  # u = -0.5, u = 2047.5, v = -0.5, v = 1535.5
    beyond = [[-1024.5 / 1024, 0.0], [1024.5 / 1024, 0.0], [0.0, -768.5 / 1024], [0.0, 768.5 / 1024]]  # half a pixel more
    points = np.array([[x, y, 1.0] for x, y in border + beyond] + [[0.2, 0.1, 0.5], [0.2, 0.1, -0.5]])
    assert AXIS.project(points)[0][:4].tolist() == [[-0.5, 767.5], [2047.5, 767.5], [1023.5, -0.5], [1023.5, 1535.5]]
    assert facade_points(AXIS, None, points).tolist() == [True] * 4 + [False] * 4 + [True, False]


def test_with_corners_the_points_in_front_inside_the_grown_quadrilateral_are_on_the_facade():
    corners = np.array([[100.0, 100.0], [300.0, 100.0], [300.0, 200.0], [100.0, 200.0]])  # centre (200, 150)
    # grown by 0.1: x 90 .. 310, y 95 .. 205
    pixels = np.array([[200.0, 150.0], [305.0, 150.0], [315.0, 150.0], [95.0, 150.0], [200.0, 204.0], [200.0, 206.0], [200.0, 96.0]])
    points = AXIS.back_project(pixels, np.full(len(pixels), 2.0))
    assert facade_points(AXIS, corners, points).tolist() == [True, True, False, True, True, False, True]
    assert facade_points(AXIS, corners, points, margin=0.2).tolist() == [True, True, True, True, True, True, True]
    assert facade_points(AXIS, corners, points, margin=0.0).tolist() == [True, False, False, False, False, False, False]
    assert facade_points(AXIS, corners, -points).tolist() == [False] * 7  # behind the camera


def test_points_whose_pixels_are_undefined_are_off_the_facade():
    # seen at infinite depth straight ahead, the pixel is nan / nan
    camera = PinholeCamera.look_at([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 640, 480, 500.0)
    infinite = np.array([[np.inf, np.inf, np.inf]])
    with np.errstate(invalid="ignore"):
        pixels, depth = camera.project(infinite)
        assert np.isnan(pixels).all() and depth[0] == np.inf
        assert facade_points(camera, np.array([[0.0, 0.0], [640.0, 0.0], [640.0, 480.0], [0.0, 480.0]]), infinite).tolist() == [False]
        assert facade_points(camera, None, infinite).tolist() == [False]


def test_a_point_half_a_metre_in_front_of_the_camera_is_on_the_facade():
    point = np.array([[0.1, 0.05, 0.5]])  # pixel (1228.3, 869.9)
    assert facade_points(AXIS, None, point).tolist() == [True]
    assert facade_points(AXIS, np.array([[1000.0, 800.0], [1300.0, 800.0], [1300.0, 900.0], [1000.0, 900.0]]), point).tolist() == [True]


def test_a_trapezoid_is_grown_about_its_centre_not_turned_over():
    corners = np.array([[100.0, 100.0], [300.0, 100.0], [250.0, 200.0], [150.0, 200.0]])  # wide at the top; centre (200, 150)
    # grown by 0.1: (90, 95), (310, 95), (255, 205), (145, 205); at v = 110 it spans u 97.5 .. 302.5, at v = 200 u 142.5 .. 257.5
    pixels = np.array([[120.0, 110.0], [280.0, 110.0], [120.0, 200.0], [280.0, 200.0], [200.0, 200.0]])
    points = AXIS.back_project(pixels, np.full(len(pixels), 2.0))
    assert facade_points(AXIS, corners, points).tolist() == [True, True, False, False, True]


# --- wall_outline, outline_on_corners ------------------------------------------------------------------------------


def test_the_outline_on_a_leaning_offset_plane_spans_its_points_from_outside():
    # normal (0, -0.6, 0.8): right is +x, up is (0, 0.8, 0.6)
    plane = WallPlane(np.array([2.0, 5.0, 1.0]), np.array([0.0, -0.6, 0.8]), (), 0.0)
    right, up, normal = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.8, 0.6]), plane.normal
    s_t_d = np.array([[-1.0, 0.5, 0.2], [3.0, -2.0, 0.0], [1.0, 4.0, -0.3], [2.0, 1.0, 0.0]])
    points = plane.centre + s_t_d[:, :1] * right + s_t_d[:, 1:2] * up + s_t_d[:, 2:] * normal
    corners, size = wall_outline(plane, points)
    expected = [plane.centre + s * right + t * up for s, t in ((-1.0, 4.0), (3.0, 4.0), (3.0, -2.0), (-1.0, -2.0))]
    np.testing.assert_allclose(corners, expected, rtol=1e-12, atol=1e-12)
    assert size == pytest.approx((4.0, 6.0), rel=1e-12) and all(type(v) is float for v in size)


def test_the_outline_is_on_corners_only_when_each_corner_has_a_marked_point_near_it():
    codes = {"A": "corner", "B": "corner", "C": "gcp", "D": "corner", "M": "corner", "W": "wall"}
    inner = np.array([[5.0, 0.0, 3.5]])
    # a marked point in the middle is near no corner, and needs not be
    assert outline_on_corners(WALL_CORNERS, np.vstack([WALL_CORNERS, inner]), list("ABCDM"), codes)
    off = WALL_CORNERS + [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.16]]
    assert not outline_on_corners(WALL_CORNERS, off, list("ABCD"), codes)  # D 0.16 m off
    assert outline_on_corners(WALL_CORNERS, off, list("ABCD"), codes, within_m=0.16)
    # only codes corner and gcp, and gcp: ids, mark
    assert not outline_on_corners(WALL_CORNERS, WALL_CORNERS, ["A", "B", "C", "W"], codes)
    assert outline_on_corners(WALL_CORNERS, WALL_CORNERS, ["A", "B", "C", "gcp:W"], codes)
    assert not outline_on_corners(WALL_CORNERS, WALL_CORNERS, ["A", "B", "C", "xgcp:W"], codes)
    assert not outline_on_corners(WALL_CORNERS, WALL_CORNERS, list("WWWW"), codes)
    assert outline_on_corners(WALL_CORNERS, WALL_CORNERS, ["gcp:1", "gcp:2", "gcp:3", "gcp:4"], {})


# --- _check_survey_near, point_errors, photo_name, FacadeResection.camera -----------------------------------------


def test_a_survey_exactly_reach_m_from_the_camera_is_near_enough():
    _check_survey_near(np.array([CAMERA.center + [200.0, 0.0, 0.0]]), CAMERA, GCP_PATH)
    _check_survey_near(np.array([CAMERA.center + [10.0, 0.0, 0.0], CAMERA.center - 500.0]), CAMERA, GCP_PATH, reach_m=10.0)
    with pytest.raises(ResectionError):
        _check_survey_near(np.array([CAMERA.center + [10.5, 0.0, 0.0]]), CAMERA, GCP_PATH, reach_m=10.0)
    with pytest.raises(ResectionError):
        _check_survey_near(np.array([CAMERA.center + [200.5, 0.0, 0.0]]), CAMERA, GCP_PATH)


def test_a_survey_far_from_the_camera_is_refused_with_its_distance_in_km():
    message = (
        "site/gcp_list.txt: the survey and the camera resected from these control points are 7.99 km apart: "
        "are the survey and the control points in different CRS (check the gcp header and the config's crs)?"
    )
    survey = np.array([CAMERA.center + [0.0, 7990.0, 0.0], CAMERA.center + [0.0, 0.0, 9000.0]])
    with pytest.raises(ResectionError, match=f"^{re.escape(message)}$"):
        _check_survey_near(survey, CAMERA, GCP_PATH)


def test_a_point_behind_a_plane_by_more_than_on_wall_m_is_met_by_its_ray():
    point = np.array([[4.0, 0.5, 3.0]])  # 0.5 m into the wall
    errors, how = point_errors(CAMERA, [WALL], point, CAMERA.project(point)[0], 0.1)
    assert how == ["closest point of the ray (off the wall planes)"] and np.abs(errors).max() < 1e-9


def test_the_error_off_the_walls_is_the_foot_of_the_point_on_its_ray():
    # a camera looking along +y from y = -10: pixel (400, 210) is the world direction (0.2, 1, 0.1), which meets the wall
    # at (3, 0, 3); the point lies 0.12 m in front of the wall, 0.3 m right of there
    camera = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, -10.0, 2.0]))
    point = np.array([[3.0 + 0.3, -0.12, 3.0]])
    errors, how = point_errors(camera, [WALL], point, np.array([[400.0, 210.0]]), 0.1)
    direction = np.array([0.2, 1.0, 0.1]) / np.sqrt(1.05)
    foot = camera.center + ((point[0] - camera.center) @ direction) * direction
    np.testing.assert_allclose(errors[0], foot - point[0], rtol=1e-12)
    assert how == ["closest point of the ray (off the wall planes)"]
    errors, how = point_errors(camera, [WALL], point, np.array([[400.0, 210.0]]), 0.12)
    np.testing.assert_allclose(errors[0], [3.0, 0.0, 3.0] - point[0], rtol=1e-12, atol=1e-15)
    assert how == ["ray cut with the wall plane"]


def test_each_point_is_measured_on_its_own_nearest_plane():
    setback = WallPlane(np.array([0.0, 1.5, 0.0]), np.array([0.0, -1.0, 0.0]), (), 0.0)
    camera = PinholeCamera(640, 480, 500.0, 300.0, 260.0, FACING_Y, np.array([1.0, -10.0, 2.0]))
    world = np.array([[3.0, 1.45, 3.0], [3.0, 0.05, 3.0], [3.0, -3.0, 3.0]])
    pixels = np.array([[400.0, 210.0]] * 3)
    errors, how = point_errors(camera, [WALL, setback], world, pixels, 0.1)
    # the ray meets the setback at (3.3, 1.5, 3.15) and the wall at (3, 0, 3)
    np.testing.assert_allclose(errors[:2], [[0.3, 0.05, 0.15], [0.0, -0.05, 0.0]], rtol=1e-12, atol=1e-12)
    assert how == ["ray cut with the wall plane"] * 2 + ["closest point of the ray (off the wall planes)"]


def test_a_photo_is_named_by_its_file_name():
    assert photo_name("a/b/c.jpg") == "c.jpg" and photo_name("front.jpg") == "front.jpg"


def test_a_facade_resections_camera_is_its_reference_photos():
    def pose(photo, camera):
        return PhotoResection(photo, camera, "sheet", None, [], np.zeros(0), np.zeros(0, dtype=bool), True, "")

    photos = {"a.jpg": pose("a.jpg", CAMERA), "b.jpg": pose("b.jpg", SKEWED)}
    assert FacadeResection("b.jpg", photos, []).camera is SKEWED
    assert FacadeResection("a.jpg", photos, []).camera is CAMERA


def test_a_wall_seen_at_exactly_80_degrees_from_its_normal_is_kept():
    points = wall([-1.0, 0.0, 1.0], 0.0, [-1.0, 0.0, 1.0])
    (ahead,) = fit(("W", points), camera=[0.0, -5.0, 0.0])
    # cameras near (x, -x cot 80, 0) from its centre: take one at exactly 80 degrees from its normal, to the last bit
    cos80 = np.cos(np.radians(80.0))
    candidates = [
        np.array([x, -b, 0.0])
        for x in (1.0, 2.0, 3.0, 5.0, 7.0)
        for b in x / np.tan(np.radians(80.0)) + np.spacing(x / np.tan(np.radians(80.0))) * np.arange(-100, 101)
    ]
    exact = [c for c in candidates if ahead.normal @ (c - ahead.centre) == cos80 * np.linalg.norm(c - ahead.centre)]
    (plane,) = fit(("W", points), camera=exact[0])
    assert plane.point_ids == tuple(named("W", points))
