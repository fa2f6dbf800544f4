"""Protrusion refinement on a small in-memory wall: what moves, by how much, what is dropped, and each feature's record."""

import numpy as np
import pandas as pd
import pytest

from facade3d.protrusion import ProtrusionSettings, protrude_features

STEP = 0.05


def wall_cloud(boxes):
    """A 6 x 3 m wall on z = 0 sampled every 5 cm; ``boxes``: (feature, instance, (x0, x1, y0, y1)) marked on it."""
    x, y = np.meshgrid(np.arange(0, 6 + STEP / 2, STEP), np.arange(0, 3 + STEP / 2, STEP))
    xyz = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    cloud = np.zeros(len(xyz), dtype=[("feature", "i4"), ("instance", "i4")])
    for feature, instance, (x0, x1, y0, y1) in boxes:
        inside = (xyz[:, 0] >= x0 - 1e-9) & (xyz[:, 0] <= x1 + 1e-9) & (xyz[:, 1] >= y0 - 1e-9) & (xyz[:, 1] <= y1 + 1e-9)
        cloud["feature"][inside] = feature
        cloud["instance"][inside] = instance
    return xyz, cloud


def rectangle(x0, x1, y0, y1):
    return np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])


def in_box(xyz, x0, x1, y0, y1):
    return (xyz[:, 0] >= x0 - 1e-9) & (xyz[:, 0] <= x1 + 1e-9) & (xyz[:, 1] >= y0 - 1e-9) & (xyz[:, 1] <= y1 + 1e-9)


#: feature 1: a window whose survey outline (1.0-2.0 x 1.0-2.0) is smaller than its region, with a hole of
#: wall points inside the outline; 2: a hollow opening; 3: a door without survey points; 4: an element
#: without a protrusion; 5: a region of no element. Instances 1-4 are the elements' rows.
BOXES = [(1, 1, (0.9, 2.1, 0.9, 2.1)), (2, 2, (3.0, 3.5, 1.0, 2.0)), (3, 3, (4.0, 4.5, 0.0, 2.0)), (4, 4, (5.0, 5.5, 1.0, 2.0))]
ELEMENTS = pd.DataFrame(
    {
        "instance": [1, 2, 3, 4],
        "element": ["window_1", "window_2", "door_1", "window_3"],
        "protrusion_m": [0.2, np.nan, 0.4, np.nan],
        "hollow": [False, True, False, False],
    }
)


def run(camera_z=10.0, settings=None, lift=0.0):
    xyz, cloud = wall_cloud(BOXES)
    hole = in_box(xyz, 1.4, 1.6, 1.4, 1.6)
    cloud["feature"][hole] = 0  # wall points inside the window's outline
    cloud["instance"][hole] = 0
    cloud["feature"][in_box(xyz, 0.0, 0.2, 2.8, 3.0)] = 5  # a region of no instance
    xyz[cloud["feature"] > 0, 2] += lift  # the network put the features off the wall
    wall = cloud["feature"] == 0
    survey = np.vstack([rectangle(1.0, 2.0, 1.0, 2.0), rectangle(3.0, 3.5, 1.0, 2.0), rectangle(0, 6, 0, 3), [[1.5, 2.6, 0.0]]])
    codes = np.array(["opening"] * 8 + ["wall"] * 4 + ["opening"])  # the last: an opening point 0.5 m above window_1
    settings = settings or ProtrusionSettings()
    return xyz, cloud, protrude_features(xyz, cloud, wall, np.array([3.0, 1.5, camera_z]), ELEMENTS, survey, codes, settings)


def test_a_window_moves_into_the_wall_inside_its_survey_outline_only():
    xyz, cloud, (moved, keep, hollow, records) = run(lift=0.07)
    by_feature = {r["feature"]: r for r in records}
    window = cloud["feature"] == 1
    inside = in_box(xyz, 1.0, 2.0, 1.0, 2.0)
    assert np.allclose(moved[window & inside, 2], -0.2)  # onto the wall (z = 0), then 0.2 m into it, away from the camera
    assert np.array_equal(moved[window & inside, :2], xyz[window & inside, :2])
    assert not keep[window & ~inside].any() and keep[window & inside].all()  # outside the outline: dropped
    hole = inside & ~window & (cloud["feature"] == 0)
    assert hole.sum() == 25 and not keep[hole].any()  # wall points inside the outline: dropped
    assert by_feature[1] == {
        "feature": 1,
        "points": int(window.sum()),
        "element": "window_1",
        "protrusion_m": 0.2,
        "hollow": False,
        "survey_outline_points": 4,  # the opening point 0.5 m away is beyond outline_reach_m
        "status": "protruded inside the survey outline",
        "outline_area_m2": 1.0,
        "protruded_points": int((window & inside).sum()),
        "dropped_outside": int((window & ~inside).sum()),
        "dropped_inside": 25,
    }
    assert not hollow[window].any()


def test_hollow_openings_take_the_hollow_offset_and_are_flagged():
    xyz, cloud, (moved, keep, hollow, records) = run(settings=ProtrusionSettings(hollow_offset_m=0.35))
    opening = cloud["feature"] == 2
    assert np.allclose(moved[opening, 2], -0.35) and hollow[opening].all() and keep[opening].all()
    assert hollow.sum() == opening.sum()
    record = next(r for r in records if r["feature"] == 2)
    assert record["hollow"] is True and record["status"] == "protruded inside the survey outline" and record["outline_area_m2"] == 0.5


def test_a_feature_without_an_outline_moves_whole_and_one_without_a_protrusion_stays():
    xyz, cloud, (moved, keep, hollow, records) = run()
    by_feature = {r["feature"]: r for r in records}
    door = cloud["feature"] == 3
    assert np.allclose(moved[door, 2], -0.4) and keep[door].all()
    assert by_feature[3]["status"] == "no survey outline: whole feature protruded" and by_feature[3]["survey_outline_points"] == 0
    assert by_feature[3]["protruded_points"] == door.sum() and by_feature[3]["dropped_outside"] == 0
    for feature, element in ((4, "window_3"), (5, None)):
        assert by_feature[feature]["status"] == "no protrusion" and by_feature[feature]["element"] == element
        assert np.array_equal(moved[cloud["feature"] == feature], xyz[cloud["feature"] == feature])
    assert [r["feature"] for r in records] == [1, 2, 3, 4, 5]
    assert keep[cloud["feature"] == 0].sum() == (cloud["feature"] == 0).sum() - 25  # only the window's hole is dropped


def test_into_the_wall_is_away_from_the_camera_on_either_side():
    _, cloud, (moved, *_rest) = run(camera_z=-10.0)
    assert np.allclose(moved[cloud["feature"] == 3, 2], 0.4)


def test_a_wider_reach_takes_the_far_survey_point_into_the_outline():
    _, _, (*_rest, records) = run(settings=ProtrusionSettings(outline_reach_m=0.6))
    window = next(r for r in records if r["feature"] == 1)
    assert window["survey_outline_points"] == 5 and window["outline_area_m2"] == pytest.approx(1.3)  # a triangle of 0.3 m2 above it


def test_outline_codes_choose_the_survey_points():
    _, _, (*_rest, records) = run(settings=ProtrusionSettings(outline_codes=("window",)))
    assert {r["status"] for r in records if r["feature"] in (1, 2, 3)} == {"no survey outline: whole feature protruded"}


def test_nothing_moves_without_features_or_wall():
    xyz, cloud = wall_cloud([])
    wall = np.ones(len(xyz), bool)
    args = (np.array([3.0, 1.5, 10.0]), ELEMENTS, rectangle(1, 2, 1, 2), np.array(["opening"] * 4), ProtrusionSettings())
    for c, w in ((cloud, wall), (wall_cloud(BOXES)[1], np.zeros(len(xyz), bool)), (np.zeros(len(xyz), dtype=[("x", "f4")]), wall)):
        moved, keep, hollow, records = protrude_features(xyz, c, w, *args)
        assert np.array_equal(moved, xyz) and keep.all() and not hollow.any() and records == []


def test_a_wall_away_from_the_origin_in_float32_moves_the_same():
    """The wall 5 m from the local origin, a float32 cloud (as a PLY reader gives): the same protrusions, in float64."""
    xyz, cloud = wall_cloud(BOXES)
    shifted = (xyz + [100.0, 50.0, 5.0]).astype(np.float32)
    wall = cloud["feature"] == 0
    survey = np.vstack([rectangle(1.0, 2.0, 1.0, 2.0), rectangle(3.0, 3.5, 1.0, 2.0)]) + [100.0, 50.0, 5.0]
    codes = np.array(["opening"] * 8)
    moved, keep, hollow, records = protrude_features(
        shifted, cloud, wall, np.array([103.0, 51.5, 15.0]), ELEMENTS, survey, codes, ProtrusionSettings()
    )
    assert moved.dtype == np.float64
    assert np.allclose(moved[cloud["feature"] == 3, 2], 5.0 - 0.4, atol=1e-6)  # a door without outline: whole
    window = (cloud["feature"] == 1) & in_box(xyz, 1.0, 2.0, 1.0, 2.0)
    assert np.allclose(moved[window, 2], 5.0 - 0.2, atol=1e-6) and keep[window].all()
    behind = protrude_features(shifted, cloud, wall, np.array([103.0, 51.5, -3.0]), ELEMENTS, survey, codes, ProtrusionSettings())[0]
    assert np.allclose(behind[cloud["feature"] == 3, 2], 5.0 + 0.4, atol=1e-6)  # seen from z < 5: into the wall is +z


def test_a_feature_takes_the_element_of_most_of_its_labelled_points():
    """Points of no instance (0) in a feature do not outvote its element; records of no element are not hollow;
    elements without a hollow column are not hollow."""
    xyz, cloud = wall_cloud([(1, 1, (4.0, 4.5, 0.0, 2.0))])
    cloud["instance"][in_box(xyz, 4.0, 4.5, 0.5, 2.0)] = 0  # three quarters of the door's points: no instance
    elements = ELEMENTS.drop(columns="hollow")
    wall = cloud["feature"] == 0
    moved, keep, hollow, records = protrude_features(
        xyz, cloud, wall, np.array([3.0, 1.5, 10.0]), elements, np.zeros((0, 3)), np.array([], str), ProtrusionSettings()
    )
    assert records[0]["element"] == "window_1" and records[0]["hollow"] is False and not hollow.any()
    assert np.allclose(moved[cloud["feature"] == 1, 2], -0.2)
    _, _, (*_rest, records) = run()
    assert next(r for r in records if r["feature"] == 5)["hollow"] is False


def test_each_protruded_feature_is_logged_with_its_counts(caplog):
    with caplog.at_level("INFO", logger="facade3d.protrusion"):
        _, _, (*_rest, records) = run(settings=ProtrusionSettings(hollow_offset_m=0.35))
    window, opening = (next(r for r in records if r["feature"] == f) for f in (1, 2))
    dropped = window["dropped_outside"] + window["dropped_inside"]
    assert caplog.messages[:2] == [
        f"feature 1 (window_1): protruded inside the survey outline, {window['protruded_points']} points protruded by 0.200 m, {dropped} dropped",
        f"feature 2 (window_2): protruded inside the survey outline, {opening['protruded_points']} points protruded by 0.350 m, 0 dropped",
    ]
    assert len(caplog.messages) == 3  # and the door; nothing for the features left where they are
