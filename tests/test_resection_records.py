"""The resection's records and statistics: accuracy, the check-point verdict, rejected points, as_dict / from_dict, resection.json."""

import json
import math

import numpy as np
import pytest
from test_resection_fast import CAMERA, ORIGIN, SIDE_CAMERA

from facade3d.resection import (
    FacadeResection,
    PhotoResection,
    WallPlane,
    accuracy,
    check_points_problem,
    load_resection,
    rejected_control_points,
    resection_record,
)

ERRORS = [[1.0, 2.0, 2.0], [3.0, 2.0, 0.0]]
ERRORS_ACCURACY = {
    "points": 2,
    "mean_m": [2.0, 2.0, 1.0],
    "sigma_m": [1.0, 0.0, 1.0],
    "rmse_m": [math.sqrt(5.0), 2.0, math.sqrt(2.0)],
    "rms_3d_m": math.sqrt(11.0),
    "ce90_m": 2.1460 * math.sqrt(4.5),
    "le90_m": 1.6449 * math.sqrt(2.0),
}


def assert_same_accuracy(stats, expected):
    assert stats.keys() == expected.keys()
    for key, value in expected.items():
        assert stats[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_accuracy_gives_the_population_statistics_of_the_errors_per_axis_and_in_3d():
    stats = accuracy(np.array(ERRORS))
    assert_same_accuracy(stats, ERRORS_ACCURACY)
    assert type(stats["points"]) is int
    assert all(type(stats[k]) is float for k in ("rms_3d_m", "ce90_m", "le90_m"))
    assert all(type(v) is float for k in ("mean_m", "sigma_m", "rmse_m") for v in stats[k])


def test_accuracy_computes_in_double_precision_from_float32_errors():
    # sqrt(5) and sqrt(11) in float32 are off by ~1e-8 relative
    assert_same_accuracy(accuracy(np.array(ERRORS, dtype=np.float32)), ERRORS_ACCURACY)


def test_accuracy_reads_a_flat_list_as_points_of_three_coordinates():
    assert_same_accuracy(accuracy([1, 2, 2, 3, 2, 0]), ERRORS_ACCURACY)


def test_accuracy_of_no_errors_counts_no_points():
    assert accuracy([]) == {"points": 0}
    assert accuracy(np.zeros((0, 3))) == {"points": 0}


def test_accuracy_of_one_point_is_its_error():
    stats = accuracy([[3.0, -4.0, 12.0]])
    assert_same_accuracy(
        stats,
        {
            "points": 1,
            "mean_m": [3.0, -4.0, 12.0],
            "sigma_m": [0.0, 0.0, 0.0],
            "rmse_m": [3.0, 4.0, 12.0],
            "rms_3d_m": 13.0,
            "ce90_m": 2.1460 * math.sqrt(12.5),
            "le90_m": 1.6449 * 12.0,
        },
    )


def test_check_points_within_the_tolerance_are_no_problem():
    assert check_points_problem({"points": 0}, 0.1) is None
    assert check_points_problem({"points": 2, "rms_3d_m": 0.05}, 0.1) is None
    assert check_points_problem({"points": 2, "rms_3d_m": 0.1}, 0.1) is None  # at the tolerance


def test_check_points_beyond_the_tolerance_say_the_georeference_is_wrong():
    problem = check_points_problem({"points": 2, "rms_3d_m": 0.12345}, 0.1)
    assert problem == "check points RMS 0.123 m exceeds 0.1 m (registration.check_tolerance_m): the georeference is wrong there"


def test_rejected_control_points_are_those_not_used_sorted_once_each():
    record = {
        "control_points": [
            {"name": "G7", "photo": "a.jpg", "used": False},
            {"name": "G2", "photo": "a.jpg", "used": True},
            {"name": "G3", "photo": "a.jpg"},  # no "used": a point the resection used
            {"name": "G1", "photo": "a.jpg", "used": False},
            {"name": "G7", "photo": "b.jpg", "used": False},
        ]
    }
    assert rejected_control_points(record) == ["G1", "G7"]


def test_a_record_without_control_points_rejects_none():
    assert rejected_control_points({}) == []
    assert rejected_control_points({"control_points": [{"name": "G1"}]}) == []


def photo_resection(photo="front.jpg", camera=CAMERA, residuals=(0.12345678, 40.0), used=(True, False), names=("G1", "G2")):
    return PhotoResection(
        photo,
        camera,
        "sheet",
        2.5,
        list(names),
        np.array(residuals, dtype=np.float64),
        np.array(used, dtype=bool),
        True,
        "`xtol` termination condition is satisfied.",
    )


def test_the_rms_of_a_pose_is_over_its_used_points_only():
    pose = photo_resection(residuals=(3.0, 100.0, 4.0), used=(True, False, True), names=("G1", "G2", "G3"))
    assert pose.rms_px == pytest.approx(math.sqrt(12.5), rel=1e-12)
    assert type(pose.rms_px) is float


def test_a_pose_as_a_dict_counts_its_used_points_and_rounds_its_rms_to_4_decimals():
    pose = photo_resection(residuals=(0.12345678, 40.0, 0.12345678), used=(True, False, True), names=("G1", "G2", "G3"))
    record = pose.as_dict()
    assert record == {
        "photo": "front.jpg",
        "camera": CAMERA.as_dict(),
        "focal_source": "sheet",
        "focal_sigma_px": 2.5,
        "points_used": 2,
        "rms_px": 0.1235,
        "converged": True,
        "reason": "`xtol` termination condition is satisfied.",
    }
    assert type(record["points_used"]) is int


def test_a_plane_measures_distances_positive_in_front_and_negative_behind():
    plane = WallPlane(np.array([1, 2, 0]), np.array([0, -1, 0]), ("S1",), 0.0)  # integer coordinates
    distance = plane.signed_distance([[1, -1, 5], [4, 5, 0], [7, 2, 3]])
    assert distance.dtype == np.float64
    assert distance.tolist() == [3.0, -3.0, 0.0]


def test_a_plane_as_a_dict_counts_its_points_and_rounds_its_rms_to_5_decimals():
    plane = WallPlane(np.array([1.5, 0.0, 3.0]), np.array([0.0, -1.0, 0.0]), ("S1", "S2", "gcp:G1"), 0.0123456789)
    assert plane.as_dict() == {
        "centre": [1.5, 0.0, 3.0],
        "normal": [0.0, -1.0, 0.0],
        "points": 3,
        "rms_m": 0.01235,
        "point_ids": ["S1", "S2", "gcp:G1"],
    }


def test_a_plane_from_a_dict_has_float_arrays_a_float_rms_and_a_tuple_of_ids():
    plane = WallPlane.from_dict({"centre": [1, 0, 3], "normal": [0, -1, 0], "points": 2, "rms_m": 0, "point_ids": ["S1", "gcp:G1"]})
    assert plane.centre.dtype == np.float64 and plane.normal.dtype == np.float64
    assert plane.centre.tolist() == [1.0, 0.0, 3.0] and plane.normal.tolist() == [0.0, -1.0, 0.0]
    assert type(plane.rms_m) is float and plane.rms_m == 0.0
    assert plane.point_ids == ("S1", "gcp:G1")


def point_entry(name, error, photo="front.jpg", **extra):
    return {"name": name, "photo": photo, "reprojection_px": 0.5, "error_m": error, "measured": "ray cut with the wall plane", **extra}


def hand_made_facade():
    """A facade record built by hand: two photos seen by different cameras, two planes, a rejected control point."""
    planes = [
        WallPlane(np.array([5.0, 0.0, 3.5]), np.array([0.0, -1.0, 0.0]), ("S1", "S2", "S3"), 0.00123456),
        WallPlane(np.array([12.0, 3.0, 3.5]), np.array([-1.0, 0.0, 0.0]), ("S4", "S5", "S6"), 0.002),
    ]
    photos = {
        "side.jpg": photo_resection("side.jpg", SIDE_CAMERA, residuals=(1.0, 2.0), used=(True, True)),
        "front.jpg": photo_resection("front.jpg", CAMERA),
    }
    controls = [
        point_entry("G1", ERRORS[0], used=True),
        point_entry("G2", [100.0, 100.0, 100.0], used=False),  # a blunder: not in the control accuracy
        point_entry("G3", ERRORS[1], photo="side.jpg", used=True),
    ]
    checks = [point_entry("K1", [0.0, 0.0, 3.0]), point_entry("K2", [0.0, 4.0, 0.0])]
    unused = [{"name": "G2", "photo": "front.jpg", "role": "control", "reason": "rejected as a blunder"}]
    outline = {"corners_local": [[0.0, 0.0, 7.0]], "size_m": [10.0, 7.0], "on_surveyed_corners": True}
    return FacadeResection("front.jpg", photos, planes, controls, checks, unused, outline)


def test_the_record_holds_the_poses_planes_points_and_their_accuracy():
    facade = hand_made_facade()
    record = resection_record(facade, "EPSG:2100 + EGM2008 height", ORIGIN)
    control_accuracy, check_accuracy = record.pop("control_accuracy"), record.pop("check_accuracy")
    assert record == {
        "crs": "EPSG:2100 + EGM2008 height",
        "local_origin": {"E": 400000.0, "N": 4200000.0, "H": 0.0},
        "coordinates": "local metres: campaign CRS minus local_origin",
        "reference_photo": "front.jpg",
        "photos": {"side.jpg": facade.photos["side.jpg"].as_dict(), "front.jpg": facade.photos["front.jpg"].as_dict()},
        "wall_planes": [facade.planes[0].as_dict(), facade.planes[1].as_dict()],
        "control_points": facade.control_points,
        "check_points": facade.check_points,
        "unused_control_points": facade.unused,
        "wall_outline": facade.outline,
    }
    assert_same_accuracy(control_accuracy, ERRORS_ACCURACY)  # the used G1 and G3, not the blunder G2
    assert_same_accuracy(check_accuracy, accuracy([[0.0, 0.0, 3.0], [0.0, 4.0, 0.0]]))
    assert check_accuracy["points"] == 2 and check_accuracy["rms_3d_m"] == pytest.approx(math.sqrt(12.5), rel=1e-12)


def test_a_record_without_points_has_no_accuracy_to_give():
    facade = hand_made_facade()
    facade.control_points, facade.check_points = [], []
    record = resection_record(facade, "EPSG:2100", ORIGIN)
    assert record["control_accuracy"] == {"points": 0} and record["check_accuracy"] == {"points": 0}


def test_loading_a_record_gives_the_reference_photos_camera_and_the_planes():
    facade = hand_made_facade()
    camera, planes = load_resection(json.loads(json.dumps(resection_record(facade, "EPSG:2100", ORIGIN))))
    assert camera.as_dict() == CAMERA.as_dict() and camera.as_dict() != SIDE_CAMERA.as_dict()
    assert [p.as_dict() for p in planes] == [p.as_dict() for p in facade.planes]
    assert planes[1].rms_m == 0.002 and planes[1].point_ids == ("S4", "S5", "S6")
