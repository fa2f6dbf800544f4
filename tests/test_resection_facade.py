"""The facade row's resection (resect_facade): its warnings, the outline record, the wall plane's points and every point's fate."""

import logging
import re

import numpy as np
import pandas as pd
import pytest
from test_resection_fast import CAMERA, CONTROLS, CORNERS_PX, CRS, GCP_PATH, ORIGIN, SIDE_CAMERA, SIZE, gcp, resect, site_gcps, survey_table

from facade3d.crs import parse_crs, transform_points
from facade3d.gcp import GcpList, GroundControlPoint
from facade3d.resection import ResectionError, ResectionSettings, resect_facade

LOGGER = "facade3d.resection"
OUTSIDE = GroundControlPoint("OUT", tuple(ORIGIN.to_campaign(CONTROLS[0])), (SIZE[0] + 40.0, 10.0), "front.jpg")  # 40 px right of the photo
NOT_RESECTED = (
    "photo side.jpg: 3 usable control point(s) (G0, G1, G2); at least 4 are needed, spread over the facade (add points near its corners)"
)


def resect_with(gcps, settings, corners):
    """resect() of test_resection_fast with other settings."""
    return resect_facade(
        gcps,
        GCP_PATH,
        ["site/front.jpg"],
        {"front.jpg": SIZE},
        {"front.jpg": (CAMERA.intrinsics, "sheet", True)},
        CRS,
        ORIGIN,
        survey_table(),
        corners,
        settings,
    )


def survey_of(rows):
    """A survey table in the campaign CRS of (id, local x, y, z, code) rows."""
    table = pd.DataFrame(rows, columns=["id", "E", "N", "H", "code"])
    table[["E", "N", "H"]] = ORIGIN.to_campaign(table[["E", "N", "H"]].to_numpy())
    return table


def warnings_of(caplog):
    return [r.getMessage() for r in caplog.records if r.name == LOGGER and r.levelno == logging.WARNING]


def side_photo_without_a_pose():
    """Three control points in side.jpg: too few for its pose."""
    return tuple(gcp(f"G{k}", p, photo="side.jpg", camera=SIDE_CAMERA) for k, p in enumerate(CONTROLS[:3]))


def test_an_unused_point_of_this_rows_photo_is_warned_about_with_the_file_its_role_and_the_reason(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        resect(site_gcps(OUTSIDE))
    assert warnings_of(caplog) == [
        "site/gcp_list.txt: control point OUT in front.jpg not used: pixel (2088.0, 10.0) outside the photo (2048x1536)"
    ]


def test_a_photo_left_without_a_pose_is_warned_about_and_its_points_join_the_earlier_unused_ones(caplog):
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        facade = resect(site_gcps(OUTSIDE, *side_photo_without_a_pose()), photos=("front.jpg", "side.jpg"))
    assert f"site/gcp_list.txt: {NOT_RESECTED}; the photo is left without a pose" in warnings_of(caplog)
    assert facade.unused == [
        {"name": "OUT", "photo": "front.jpg", "role": "control", "reason": "pixel (2088.0, 10.0) outside the photo (2048x1536)"}
    ] + [
        {"name": f"G{k}", "photo": "side.jpg", "role": "control", "reason": f"the photo could not be resected: {NOT_RESECTED}"}
        for k in range(3)
    ]


def test_the_photos_focal_source_is_recorded():
    assert resect(site_gcps()).photos["front.jpg"].focal_source == "sheet"


def test_a_mis_clicked_corner_is_warned_about_with_each_corners_offset(caplog):
    clicked = CORNERS_PX.copy()
    clicked[1] += (12.0, 0.0)
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        outline = resect(site_gcps(), corners=clicked).outline
    assert outline["given_corners_off_px"] == [0.0, 12.0, 0.0, 0.0]
    assert warnings_of(caplog) == [
        "site/gcp_list.txt: the sample sheet's corners lie 0.0, 12.0, 0.0, 0.0 px from the surveyed wall corners projected into "
        "front.jpg (tolerance 5 px): a mis-clicked corner?"
    ]


def test_a_corner_exactly_the_tolerance_away_is_not_warned_about(caplog):
    clicked = CORNERS_PX.copy()
    clicked[1] += (12.0, 0.0)
    outline = resect(site_gcps(), corners=clicked).outline
    apart = float(np.linalg.norm(clicked - np.array(outline["corners_px"]), axis=1).max())  # as resect_facade measures it
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        resect_with(site_gcps(), ResectionSettings(corner_tolerance_px=apart), corners=clicked)
    assert warnings_of(caplog) == []
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        resect_with(site_gcps(), ResectionSettings(corner_tolerance_px=float(np.nextafter(apart, 0.0))), corners=clicked)
    assert len(warnings_of(caplog)) == 1


def test_the_given_corners_offsets_are_rounded_to_hundredths_of_a_pixel():
    clicked = CORNERS_PX.copy()
    clicked[1] += (1.23456, 0.0)
    assert resect(site_gcps(), corners=clicked).outline["given_corners_off_px"] == [0.0, 1.23, 0.0, 0.0]


def test_integer_sheet_corners_are_recorded_as_float_pixels():
    clicked = np.rint(CORNERS_PX).astype(np.int64)
    given = resect(site_gcps(), corners=clicked).outline["given_corners_px"]
    assert given == clicked.tolist() and all(type(v) is float for corner in given for v in corner)


def test_the_outline_records_the_rectangle_its_pixels_its_size_and_the_given_corners():
    facade = resect(site_gcps())
    outline = facade.outline
    assert list(outline) == ["corners_local", "corners_px", "size_m", "on_surveyed_corners", "given_corners_px", "given_corners_off_px"]
    assert outline["corners_px"] == facade.camera.project(np.array(outline["corners_local"]))[0].tolist()
    assert outline["size_m"] == pytest.approx([10.0, 7.0], rel=1e-9)
    assert outline["given_corners_px"] == CORNERS_PX.tolist() and outline["given_corners_off_px"] == [0.0, 0.0, 0.0, 0.0]


# the facade's corners in the photo around x 4..6 m, z 2.5..4.5 m of the wall: they hold control point G4 (5, 0, 3.5) only
SMALL = CAMERA.project(np.array([[4.0, 0, 4.5], [6.0, 0, 4.5], [6.0, 0, 2.5], [4.0, 0, 2.5]]))[0]
SMALL_SURVEY = [
    ("A", 4.5, 0.0, 3.0, "wall"),
    ("B", 5.5, 0.0, 3.0, "corner"),
    ("C", 5.0, 0.0, 4.0, "opening"),  # on the facade, not a wall code
    ("D", 8.0, 0.0, 1.0, "wall"),  # a wall point off the facade
]


def test_three_wall_points_on_the_facade_give_its_plane():
    facade = resect(site_gcps(), survey=survey_of(SMALL_SURVEY), corners=SMALL)
    (plane,) = facade.planes
    assert sorted(plane.point_ids) == ["A", "B", "gcp:G4"]
    np.testing.assert_allclose(plane.normal, [0.0, -1.0, 0.0], atol=1e-9)


def test_two_wall_points_on_the_facade_are_an_error_counting_survey_and_control_points():
    message = (
        "site/gcp_list.txt: no wall plane for the facade: 1 survey point(s) coded wall, corner, gcp and 1 control point(s) "
        "project into its rectangle; survey the wall or add control points on it"
    )
    with pytest.raises(ResectionError, match="^" + re.escape(message) + "$"):
        resect(site_gcps(), survey=survey_of([r for r in SMALL_SURVEY if r[0] != "B"]), corners=SMALL)


def test_a_rejected_blunder_on_the_wall_is_not_one_of_the_planes_points():
    facade = resect(site_gcps(blunder="G4"))
    assert "gcp:G4" not in facade.planes[0].point_ids and "gcp:G3" in facade.planes[0].point_ids


def test_a_blunders_reprojection_is_recorded_to_a_thousandth_of_a_pixel_and_its_reason_to_a_tenth():
    points = list(site_gcps().points)
    points[4] = gcp("G4", CONTROLS[4], shift=(12.3456, 0.0))
    facade = resect(GcpList(CRS, tuple(points)))
    (entry,) = [p for p in facade.control_points if p["name"] == "G4"]
    assert list(entry) == ["name", "photo", "reprojection_px", "error_m", "measured", "used"]
    assert entry["reprojection_px"] == 12.346 and entry["used"] is False and entry["measured"] == "ray cut with the wall plane"
    assert facade.unused == [
        {
            "name": "G4",
            "photo": "front.jpg",
            "role": "control",
            "reason": "rejected as a blunder: 12.3 px from the pose of the others (limit 8 px)",
        }
    ]


def test_a_check_point_within_twice_the_inlier_distance_is_cut_with_the_wall_and_one_beyond_is_met_by_its_ray():
    near, off = gcp("NEAR", [6.0, -0.08, 4.0], role="check"), gcp("OFF", [6.0, -0.12, 4.0], role="check")
    checks = {p["name"]: p for p in resect(site_gcps(near, off)).check_points}
    assert list(checks["OFF"]) == ["name", "photo", "reprojection_px", "error_m", "measured"]
    assert checks["OFF"]["measured"] == "closest point of the ray (off the wall planes)" and np.abs(checks["OFF"]["error_m"]).max() < 1e-6
    assert checks["NEAR"]["measured"] == "ray cut with the wall plane"
    assert checks["NEAR"]["error_m"][1] == pytest.approx(0.08, abs=1e-6)  # the ray goes on to the wall


def test_the_control_points_may_be_given_in_another_crs_than_the_campaigns():
    ggrs87 = parse_crs("EPSG:4121")  # longitude, latitude on the Greek Grid's own datum: pyproj's round trip is exact to micrometres
    points = [
        GroundControlPoint(p.name, tuple(transform_points(np.array([p.geo]), CRS, ggrs87)[0]), p.pixel, p.image, p.role)
        for p in site_gcps().points
    ]
    facade = resect(GcpList(ggrs87, tuple(points)))
    np.testing.assert_allclose(facade.camera.center, CAMERA.center, atol=1e-5)
    assert all(np.abs(p["error_m"]).max() < 1e-5 for p in facade.control_points + facade.check_points)
