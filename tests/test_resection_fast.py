"""Fast in-memory tests of the facade resection: a synthetic wall y = 0 (x 0..10 m, z 0..7 m), exact observations."""

import json
import logging

import numpy as np
import pandas as pd
import pytest

from facade3d.camera import PinholeCamera
from facade3d.crs import LocalOrigin, parse_crs
from facade3d.gcp import GcpList, GroundControlPoint
from facade3d.resection import (
    ResectionError,
    ResectionSettings,
    WallPlane,
    _check_survey_near,
    facade_points,
    load_resection,
    outline_on_corners,
    point_errors,
    resect_facade,
    resection_record,
    wall_outline,
)

CAMERA = PinholeCamera.look_at([3.0, -12.0, 1.6], [4.0, 0.0, 3.0], 2048, 1536, 1700.0)
SIDE_CAMERA = PinholeCamera.look_at([8.0, -10.0, 2.0], [5.0, 0.0, 3.0], 2048, 1536, 1700.0)
SIZE = (2048, 1536)
ORIGIN = LocalOrigin((400000.0, 4200000.0, 0.0))
CRS = parse_crs("EPSG:2100")
GCP_PATH = "site/gcp_list.txt"
WALL = WallPlane(np.zeros(3), np.array([0.0, -1.0, 0.0]), (), 0.0)
WALL_CORNERS = np.array([[0.0, 0.0, 7.0], [10.0, 0.0, 7.0], [10.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # TL, TR, BR, BL from outside
CORNERS_PX = CAMERA.project(WALL_CORNERS)[0]
CONTROLS = np.array([[1, 0, 1], [9, 0, 1], [9, 0, 6], [1, 0, 6], [5, 0, 3.5], [3, 0, 5], [7, 0, 2], [2, 0, 2.5]], dtype=float)
CHECKS = {"K1": [6.0, 0.0, 4.0], "K2": [4.0, -1.0, 3.0]}  # on the wall, and on a balcony 1 m in front of it


def survey_table(codes_of_corners="corner"):
    """The survey in the campaign CRS: a 5 x 3 grid on the wall (its corners coded ``codes_of_corners``),
    the neighbour's wall at x = -1.5 and an opening's back face."""
    rows = []
    for x in (0.0, 2.5, 5.0, 7.5, 10.0):
        for z in (0.0, 3.5, 7.0):
            corner = x in (0.0, 10.0) and z in (0.0, 7.0)
            rows.append((f"S{len(rows)}", x, 0.0, z, codes_of_corners if corner else "wall"))
    rows += [(f"N{k}", -1.5, 0.0, z, "wall") for k, z in enumerate((1.0, 3.0, 5.0))]
    rows.append(("O1", 5.0, 0.3, 2.0, "opening"))
    table = pd.DataFrame(rows, columns=["id", "E", "N", "H", "code"])
    table[["E", "N", "H"]] = ORIGIN.to_campaign(table[["E", "N", "H"]].to_numpy())
    return table


def gcp(name, local, photo="front.jpg", role="control", camera=CAMERA, shift=(0.0, 0.0)):
    """A control point at local metres ``local`` seen exactly (plus ``shift`` px) by ``camera``."""
    pixel = camera.project(np.array([local], dtype=float))[0][0] + shift
    return GroundControlPoint(name, tuple(ORIGIN.to_campaign(np.array(local, dtype=float))), tuple(pixel), photo, role)


def site_gcps(*extra, blunder=None):
    """The wall's 8 control points and 2 check points in front.jpg, ``blunder`` (a name) moved 30 px."""
    points = [gcp(f"G{k}", p, shift=(30.0, 0.0) if f"G{k}" == blunder else (0.0, 0.0)) for k, p in enumerate(CONTROLS)]
    points += [gcp(name, p, role="check") for name, p in CHECKS.items()]
    return GcpList(CRS, tuple(points) + extra)


def resect(gcps, survey=None, corners=CORNERS_PX, photos=("front.jpg",)):
    return resect_facade(
        gcps,
        GCP_PATH,
        [f"site/{p}" for p in photos],
        dict.fromkeys(photos, SIZE),
        {p: (CAMERA.intrinsics, "sheet", True) for p in photos},
        CRS,
        ORIGIN,
        survey_table() if survey is None else survey,
        corners,
        ResectionSettings(),
    )


def test_the_pose_and_the_wall_plane_are_recovered_exactly():
    facade = resect(site_gcps())
    np.testing.assert_allclose(facade.camera.center, CAMERA.center, atol=1e-6)
    np.testing.assert_allclose(facade.camera.rotation, CAMERA.rotation, atol=1e-8)
    assert facade.reference == "front.jpg" and facade.photos["front.jpg"].used.all()
    (plane,) = facade.planes
    np.testing.assert_allclose(plane.normal, [0.0, -1.0, 0.0], atol=1e-9)
    assert abs(plane.centre[1]) < 1e-9 and plane.rms_m < 1e-9
    # the neighbour's wall (x = -1.5) and the opening lie outside the corners: 15 survey points and the 8 control points
    assert sorted(plane.point_ids) == sorted([f"S{k}" for k in range(15)] + [f"gcp:G{k}" for k in range(8)])


def test_every_used_control_point_is_cut_with_the_wall_plane_without_error():
    facade = resect(site_gcps())
    assert [p["name"] for p in facade.control_points] == [f"G{k}" for k in range(8)]
    for point in facade.control_points:
        assert point["used"] and point["photo"] == "front.jpg" and point["measured"] == "ray cut with the wall plane"
        assert np.abs(point["error_m"]).max() < 1e-6 and point["reprojection_px"] < 1e-3


def test_a_check_point_on_the_wall_is_cut_with_it_and_one_off_the_walls_is_met_by_its_ray():
    checks = {p["name"]: p for p in resect(site_gcps()).check_points}
    assert set(checks) == {"K1", "K2"}
    assert checks["K1"]["measured"] == "ray cut with the wall plane"
    assert checks["K2"]["measured"] == "closest point of the ray (off the wall planes)"
    assert all(np.abs(p["error_m"]).max() < 1e-6 for p in checks.values())


def test_a_blunder_is_listed_unused_with_its_reprojection_and_the_limit(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        facade = resect(site_gcps(blunder="G4"))
    (entry,) = [p for p in facade.control_points if p["name"] == "G4"]
    assert entry["used"] is False and entry["reprojection_px"] == pytest.approx(30.0, abs=0.05)
    assert all(p["used"] for p in facade.control_points if p["name"] != "G4")
    assert facade.unused == [
        {
            "name": "G4",
            "photo": "front.jpg",
            "role": "control",
            "reason": "rejected as a blunder: 30.0 px from the pose of the others (limit 8 px)",
        }
    ]
    np.testing.assert_allclose(facade.camera.center, CAMERA.center, atol=1e-6)
    assert "rejected as blunders" in caplog.text and "G4" in caplog.text


def test_points_of_other_photos_and_outside_the_photo_are_unused_and_only_this_rows_warned_about(caplog):
    outside = GroundControlPoint("OUT", tuple(ORIGIN.to_campaign(CONTROLS[0])), (SIZE[0] + 40.0, 10.0), "front.jpg")
    elsewhere = gcp("ELSE", CONTROLS[1], photo="other.jpg")
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        facade = resect(site_gcps(outside, elsewhere))
    reasons = {u["name"]: u["reason"] for u in facade.unused}
    assert set(reasons) == {"OUT", "ELSE"} and "outside the photo" in reasons["OUT"] and "is not one of this facade's" in reasons["ELSE"]
    assert "point OUT in front.jpg not used" in caplog.text and "ELSE" not in caplog.text


def test_the_outline_is_the_surveyed_wall_and_the_true_corners_are_on_it(caplog):
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        outline = resect(site_gcps()).outline
    assert outline["size_m"] == pytest.approx([10.0, 7.0], abs=1e-9)
    np.testing.assert_allclose(outline["corners_local"], WALL_CORNERS, atol=1e-9)
    np.testing.assert_allclose(outline["corners_px"], CORNERS_PX, atol=1e-4)
    assert outline["on_surveyed_corners"] is True
    assert outline["given_corners_px"] == CORNERS_PX.tolist() and max(outline["given_corners_off_px"]) <= 0.01
    assert "mis-clicked" not in caplog.text


def test_without_corners_the_survey_points_in_the_photo_give_the_outline():
    outline = resect(site_gcps(), corners=None).outline
    assert outline["size_m"] == pytest.approx([11.5, 7.0], abs=1e-9)  # the neighbour's wall at x = -1.5 is in the photo
    assert "given_corners_px" not in outline and "given_corners_off_px" not in outline


@pytest.mark.parametrize(("shift", "warned"), [((12.0, -9.0), True), ((2.4, 3.2), False)])
def test_a_corner_beyond_the_tolerance_is_warned_about(caplog, shift, warned):
    clicked = CORNERS_PX.copy()
    clicked[2] += shift
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        outline = resect(site_gcps(), corners=clicked).outline
    assert outline["given_corners_off_px"][2] == pytest.approx(np.hypot(*shift), abs=0.01)
    assert max(outline["given_corners_off_px"][:2] + outline["given_corners_off_px"][3:]) <= 0.01
    assert ("a mis-clicked corner?" in caplog.text) is warned and (GCP_PATH in caplog.text) is warned


def test_a_misplaced_corner_is_not_warned_about_when_the_wall_corners_are_not_surveyed(caplog):
    clicked = CORNERS_PX.copy()
    clicked[2] += (12.0, -9.0)
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        outline = resect(site_gcps(), survey=survey_table(codes_of_corners="wall"), corners=clicked).outline
    assert outline["on_surveyed_corners"] is False and "mis-clicked" not in caplog.text


def test_without_wall_survey_points_the_control_points_give_the_plane_and_outline():
    facade = resect(site_gcps(), survey=survey_table().assign(code="opening"))
    assert sorted(facade.planes[0].point_ids) == [f"gcp:G{k}" for k in range(8)]
    assert facade.outline["size_m"] == pytest.approx([8.0, 5.0], abs=1e-9)
    assert facade.outline["on_surveyed_corners"] is True  # G0..G3 mark the span's corners


def test_too_few_wall_points_on_the_facade_is_an_error_naming_the_file():
    small = CAMERA.project(np.array([[4.0, 0, 2.8], [6.0, 0, 2.8], [6.0, 0, 1.5], [4.0, 0, 1.5]]))[0]  # holds no control point
    with pytest.raises(
        ResectionError, match=r"^site/gcp_list.txt: no wall plane for the facade: 0 survey point\(s\) coded wall, corner, gcp and 0 control"
    ):
        resect(site_gcps(), survey=survey_table().assign(code="opening"), corners=small)


def test_a_survey_kilometres_away_is_refused():
    survey = survey_table()
    with pytest.raises(ResectionError, match=r"^site/gcp_list.txt: the survey and the camera .* are 5\.0\d km apart"):
        resect(site_gcps(), survey=survey.assign(E=survey["E"] + 5000.0))


def test_the_survey_must_come_within_200_m_of_the_camera():
    _check_survey_near(np.array([CAMERA.center + [0.0, 199.0, 0.0], CAMERA.center + [900.0, 0.0, 0.0]]), CAMERA, GCP_PATH)
    with pytest.raises(ResectionError, match=r"are 0\.20 km apart"):
        _check_survey_near(np.array([CAMERA.center + [0.0, 201.0, 0.0], CAMERA.center + [900.0, 0.0, 0.0]]), CAMERA, GCP_PATH)


def test_a_second_photo_of_the_row_is_resected_and_its_points_accounted():
    side = tuple(gcp(f"G{k}", p, photo="side.jpg", camera=SIDE_CAMERA) for k, p in enumerate(CONTROLS[:6]))
    side += (gcp("K1", CHECKS["K1"], photo="side.jpg", role="check", camera=SIDE_CAMERA),)
    facade = resect(site_gcps(*side), photos=("front.jpg", "side.jpg"))
    assert facade.reference == "front.jpg" and facade.camera is facade.photos["front.jpg"].camera
    np.testing.assert_allclose(facade.photos["side.jpg"].camera.center, SIDE_CAMERA.center, atol=1e-6)
    assert sorted(p["name"] for p in facade.control_points if p["photo"] == "side.jpg") == [f"G{k}" for k in range(6)]
    (check,) = [p for p in facade.check_points if p["photo"] == "side.jpg"]
    assert check["name"] == "K1" and np.abs(check["error_m"]).max() < 1e-6 and facade.unused == []


def test_a_photo_that_cannot_be_resected_is_left_without_a_pose_unless_it_is_the_reference(caplog):
    side = tuple(gcp(f"G{k}", p, photo="side.jpg", camera=SIDE_CAMERA) for k, p in enumerate(CONTROLS[:3]))
    with caplog.at_level(logging.WARNING, logger="facade3d.resection"):
        facade = resect(site_gcps(*side), photos=("front.jpg", "side.jpg"))
    assert set(facade.photos) == {"front.jpg"} and all(p["photo"] == "front.jpg" for p in facade.control_points)
    assert [(u["name"], u["photo"], u["role"]) for u in facade.unused] == [
        ("G0", "side.jpg", "control"),
        ("G1", "side.jpg", "control"),
        ("G2", "side.jpg", "control"),
    ]
    assert all(u["reason"].startswith("the photo could not be resected: photo side.jpg: 3 usable control point(s)") for u in facade.unused)
    assert "the photo is left without a pose" in caplog.text
    with pytest.raises(ResectionError, match=r"^site/gcp_list.txt: photo side.jpg: 3 usable control point\(s\)"):
        resect(site_gcps(*side), photos=("side.jpg", "front.jpg"))


def ray_point_on(plane_y, pixel, camera=CAMERA):
    """The point of the pixel's ray on the plane y = ``plane_y`` (the ray is linear in depth)."""
    near, far = camera.back_project(np.array([pixel, pixel]), np.array([1.0, 2.0]))
    return near + (plane_y - near[1]) / (far[1] - near[1]) * (far - near)


def test_a_point_on_the_wall_seen_off_by_pixels_has_the_error_of_its_ray_cut():
    point = np.array([4.0, 0.0, 3.0])
    pixel = CAMERA.project(point[None])[0][0] + [2.0, -3.0]
    errors, how = point_errors(CAMERA, [WALL], point[None], pixel[None], 0.1)
    np.testing.assert_allclose(errors[0], ray_point_on(0.0, pixel) - point, atol=1e-9)
    assert how == ["ray cut with the wall plane"] and np.linalg.norm(errors[0]) > 0.01


def test_a_point_is_cut_with_its_nearest_wall_plane():
    setback = WallPlane(np.array([0.0, 1.5, 0.0]), np.array([0.0, -1.0, 0.0]), (), 0.0)
    point = np.array([12.0, 1.45, 3.0])
    pixel = CAMERA.project(point[None])[0][0] + [2.0, 0.0]
    errors, _ = point_errors(CAMERA, [WALL, setback], point[None], pixel[None], 0.1)
    np.testing.assert_allclose(errors[0], ray_point_on(1.5, pixel) - point, atol=1e-9)


def test_a_point_off_the_walls_has_the_error_of_the_closest_point_of_its_ray():
    point = np.array([4.0, -1.0, 3.0])
    pixel = CAMERA.project(point[None])[0][0] + [4.0, 3.0]
    errors, how = point_errors(CAMERA, [WALL], point[None], pixel[None], 0.1)
    nearest = point + errors[0]
    np.testing.assert_allclose(CAMERA.project(nearest[None])[0][0], pixel, atol=1e-6)  # on the ray
    assert abs(errors[0] @ (nearest - CAMERA.center)) < 1e-9  # and at its foot
    assert how == ["closest point of the ray (off the wall planes)"] and np.linalg.norm(errors[0]) > 0.01
    assert point_errors(CAMERA, [], point[None], pixel[None], 0.1)[1] == how


def test_a_point_on_wall_m_from_the_plane_counts_as_on_it():
    point = np.array([[4.0, -0.1, 3.0]])
    pixel = CAMERA.project(point)[0]
    assert point_errors(CAMERA, [WALL], point, pixel, 0.1)[1] == ["ray cut with the wall plane"]
    errors, how = point_errors(CAMERA, [WALL], point, pixel, 0.0999)
    assert how == ["closest point of the ray (off the wall planes)"] and np.abs(errors).max() < 1e-9


def test_facade_points_are_those_inside_the_corners_grown_by_the_margin():
    points = np.array([[5.0, 0, 3.5], [10.25, 0, 3.5], [10.8, 0, 3.5], [-0.25, 0, 3.5], [-0.8, 0, 3.5], [5.0, 0, 7.25], [5.0, 0, 7.8]])
    assert facade_points(CAMERA, CORNERS_PX, points).tolist() == [True, True, False, True, False, True, False]
    assert facade_points(CAMERA, CORNERS_PX, points, margin=0.0).tolist() == [True, False, False, False, False, False, False]


def test_points_behind_the_camera_are_not_on_the_facade():
    behind = 2 * CAMERA.center - np.array([[5.0, 0.0, 3.5]])  # projects into the corners, from behind
    assert facade_points(CAMERA, None, behind).tolist() == [False]
    assert facade_points(CAMERA, CORNERS_PX, behind).tolist() == [False]
    assert facade_points(CAMERA, CORNERS_PX, np.zeros((0, 3))).shape == (0,)


def test_without_corners_the_facade_points_are_those_in_the_photo():
    pixels = np.array(
        [[-0.49, 100.0], [-0.51, 100.0], [2047.49, 100.0], [2047.51, 100.0], [10.0, -0.49], [10.0, -0.51], [10.0, 1535.49], [10.0, 1535.51]]
    )
    points = CAMERA.back_project(pixels, np.full(len(pixels), 10.0))
    assert facade_points(CAMERA, None, points).tolist() == [True, False] * 4


def test_the_wall_outline_spans_the_points_projected_on_the_plane():
    points = np.array([[1.0, 0.0, 2.0], [9.0, -0.3, 4.0], [5.0, 0.2, 6.0], [3.0, 0.0, 3.0]])
    corners, size = wall_outline(WALL, points)
    np.testing.assert_allclose(corners, [[1, 0, 6], [9, 0, 6], [9, 0, 2], [1, 0, 2]], atol=1e-12)
    assert size == pytest.approx((8.0, 4.0), abs=1e-12)
    side = WallPlane(np.array([10.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), (), 0.0)  # seen from +x: right is +y
    corners, size = wall_outline(side, np.array([[10.0, -4.0, 1.0], [10.0, 2.0, 5.0]]))
    np.testing.assert_allclose(corners, [[10, -4, 5], [10, 2, 5], [10, 2, 1], [10, -4, 1]], atol=1e-12)
    assert size == pytest.approx((6.0, 4.0), abs=1e-12)


def test_the_outline_is_on_corners_when_each_corner_has_a_marked_point_within_the_bound():
    ids = ["A", "B", "C", "D", "W"]
    codes = {"A": "corner", "B": "corner", "C": "gcp", "D": "corner", "W": "wall"}
    points = np.vstack(
        [WALL_CORNERS + [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.15, 0.0, 0.0]], [5.0, 0.0, 3.0]]
    )  # D 0.15 m off
    assert outline_on_corners(WALL_CORNERS, points, ids, codes)
    assert not outline_on_corners(WALL_CORNERS, points, ids, codes, within_m=0.149)
    assert outline_on_corners(WALL_CORNERS, points, ["A", "B", "gcp:C", "D", "W"], {**codes, "C": "wall"})
    assert not outline_on_corners(WALL_CORNERS, points, ids, {**codes, "C": "wall"})  # then nothing marks corner C
    assert not outline_on_corners(WALL_CORNERS, WALL_CORNERS, list("ABCD"), dict.fromkeys("ABCD", "wall"))


def test_the_record_round_trips_the_camera_and_the_planes_and_counts_used_points():
    facade = resect(site_gcps(blunder="G4"))
    record = json.loads(json.dumps(resection_record(facade, "EPSG:2100", ORIGIN)))
    camera, planes = load_resection(record)
    assert np.array_equal(camera.rotation, facade.camera.rotation) and np.array_equal(camera.center, facade.camera.center)
    assert (camera.width, camera.height, camera.focal_px, camera.cx, camera.cy) == (2048, 1536, 1700.0, CAMERA.cx, CAMERA.cy)
    (plane,) = planes
    assert np.array_equal(plane.centre, facade.planes[0].centre) and np.array_equal(plane.normal, facade.planes[0].normal)
    assert plane.point_ids == facade.planes[0].point_ids
    assert record["reference_photo"] == "front.jpg" and record["local_origin"] == {"E": 400000.0, "N": 4200000.0, "H": 0.0}
    assert record["control_accuracy"]["points"] == 7 and record["check_accuracy"]["points"] == 2
    assert record["unused_control_points"] == facade.unused and record["photos"]["front.jpg"]["points_used"] == 7
