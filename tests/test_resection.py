"""Space resection, the survey's wall planes, openings' back faces, and the registration on them."""

import json

import numpy as np
import pandas as pd
import pytest
from test_register import oracle_view, true_distance

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.crs import LocalOrigin, parse_crs
from facade3d.elements import back_face_depth
from facade3d.gcp import GcpList, GroundControlPoint, read_gcp_list
from facade3d.georeference import register_on_walls
from facade3d.register import RegistrationSettings
from facade3d.resection import (
    ResectionError,
    ResectionSettings,
    WallPlane,
    fit_wall_planes,
    ray_plane,
    resect_facade,
    resect_photo,
    resection_record,
)
from facade3d.survey import read_survey

CAMERA = PinholeCamera.look_at([3.0, -12.0, 1.6], [4.0, 0.0, 3.0], 2048, 1536, 1700.0)


def wall_points(n=8, seed=0, corner=False):
    """Points on the wall y = 0 (x 0..10, z 0..7), and on a side wall x = 10 when ``corner``."""
    rng = np.random.default_rng(seed)
    points = np.column_stack([rng.uniform(0, 10, n), np.zeros(n), rng.uniform(0, 7, n)])
    if corner:
        side = np.column_stack([np.full(n, 10.0), rng.uniform(-4, 0, n), rng.uniform(0, 7, n)])
        points = np.vstack([points, side])
    return points


def observe(points, camera=CAMERA, sigma=0.3, seed=1):
    return camera.project(points)[0] + np.random.default_rng(seed).normal(0, sigma, (len(points), 2))


def test_resection_recovers_the_pose_from_coplanar_points():
    world = wall_points()
    result = resect_photo(
        "p.jpg", world, observe(world), [f"G{i}" for i in range(8)], (2048, 1536), CAMERA.intrinsics, "sheet", True, ResectionSettings()
    )
    assert np.linalg.norm(result.camera.center - CAMERA.center) < 0.03
    assert np.abs(result.camera.rotation - CAMERA.rotation).max() < 2e-3 and np.linalg.det(result.camera.rotation) > 0.999
    assert result.used.all() and result.rms_px < 0.6 and result.converged


def test_a_blunder_is_rejected_and_named():
    world = wall_points(10)
    pixels = observe(world)
    pixels[3] += [25.0, -10.0]
    result = resect_photo(
        "p.jpg", world, pixels, [f"G{i}" for i in range(10)], (2048, 1536), CAMERA.intrinsics, "sheet", True, ResectionSettings()
    )
    assert [n for n, u in zip(result.names, result.used) if not u] == ["G3"]
    assert np.linalg.norm(result.camera.center - CAMERA.center) < 0.05


def test_an_unknown_focal_is_estimated_from_points_on_two_walls():
    world = wall_points(6, corner=True)
    guess = CAMERA.intrinsics.copy()
    guess[0, 0] = guess[1, 1] = 1.2 * 2048
    result = resect_photo(
        "p.jpg", world, observe(world), [f"G{i}" for i in range(12)], (2048, 1536), guess, "default", False, ResectionSettings()
    )
    assert abs(result.camera.focal_px - 1700.0) < 17.0 and result.focal_source.startswith("estimated")
    assert result.focal_sigma_px is not None and result.focal_sigma_px < 20.0


def test_collinear_and_too_few_points_are_refused_with_their_names():
    line = np.column_stack([np.linspace(0, 10, 5), np.zeros(5), np.full(5, 0.3)])
    with pytest.raises(ResectionError, match="lie on one line.*add points above or below"):
        resect_photo("p.jpg", line, observe(line), list("ABCDE"), (2048, 1536), CAMERA.intrinsics, "sheet", True, ResectionSettings())
    three = wall_points(3)
    with pytest.raises(ResectionError, match=r"3 usable control point\(s\) \(G0, G1, G2\).*at least 4"):
        resect_photo(
            "p.jpg", three, observe(three), ["G0", "G1", "G2"], (2048, 1536), CAMERA.intrinsics, "sheet", True, ResectionSettings()
        )


def test_a_wrong_focal_length_is_refused_not_fitted():
    world = wall_points(10, corner=True)
    wrong = CAMERA.intrinsics.copy()
    wrong[0, 0] = wrong[1, 1] = 600.0  # the sheet says 600 px, the lens has 1700
    with pytest.raises(ResectionError, match=r"of 20 control point\(s\) agree within 8.0 px with focal 600.0 px \(sheet\): check focal_px"):
        resect_photo("p.jpg", world, observe(world), [f"G{i}" for i in range(20)], (2048, 1536), wrong, "sheet", True, ResectionSettings())


def test_a_wall_seen_edge_on_is_refused():
    edge_on = PinholeCamera.look_at([-12.0, 0.0, 3.0], [5.0, 0.0, 3.0], 2048, 1536, 1700.0)
    world = np.column_stack([np.linspace(0, 10, 8), np.zeros(8), np.tile([1.0, 5.0], 4)])
    with pytest.raises(ResectionError):
        resect_photo(
            "p.jpg",
            world,
            observe(world, edge_on, 0.0),
            [f"G{i}" for i in range(8)],
            (2048, 1536),
            edge_on.intrinsics,
            "sheet",
            True,
            ResectionSettings(),
        )


def test_wall_planes_prefer_the_plane_of_the_control_points_and_drop_walls_seen_edge_on():
    rng = np.random.default_rng(3)
    front = np.column_stack([rng.uniform(0, 10, 60), np.zeros(60), rng.uniform(0, 7, 60)])
    edge_on = np.column_stack([np.zeros(80), rng.uniform(-30, -10, 80), rng.uniform(0, 7, 80)])  # x = 0, the camera near x = 3
    setback = np.column_stack([rng.uniform(10, 14, 20), np.full(20, 1.5), rng.uniform(0, 7, 20)])
    points = np.vstack([front, edge_on, setback])
    ids = [f"gcp:{i}" if i < 6 else f"P{i}" for i in range(len(points))]
    planes = fit_wall_planes(points, ids, CAMERA.center, ResectionSettings())
    assert len(planes) == 2 and len(planes[0].point_ids) >= 58 and planes[0].point_ids[0] == "gcp:0"
    assert abs(planes[0].normal @ [0, -1, 0] - 1) < 1e-9 and abs(planes[1].signed_distance(np.array([[12.0, 1.5, 3.0]]))[0]) < 1e-9


def test_rays_meet_the_plane_and_its_offset():
    plane = WallPlane(np.zeros(3), np.array([0.0, -1.0, 0.0]), (), 0.0)
    target = np.array([[2.0, 0.0, 3.0], [5.0, 0.4, 1.0]])
    pixels = CAMERA.project(target)[0]
    np.testing.assert_allclose(ray_plane(CAMERA, pixels[:1], plane)[0], target[0], atol=1e-9)
    np.testing.assert_allclose(ray_plane(CAMERA, pixels[1:], plane, 0.4)[0], target[1], atol=1e-9)


def test_the_back_face_is_the_densest_depth_not_the_median():
    rng = np.random.default_rng(0)
    back = rng.normal(1.8, 0.003, 2000)
    reveals = rng.uniform(0.0, 1.8, 3000)
    value, spread = back_face_depth(np.concatenate([back, reveals]))
    assert abs(value - 1.8) < 0.005 and spread < 0.01
    assert np.median(np.concatenate([back, reveals])) < 1.6


@pytest.fixture(scope="module")
def demo_front(small_campaign):
    outdir, _ = small_campaign
    view = oracle_view(outdir, "historic_front", "front", (14.0, 9.0))
    _, row, grid, _, _, _ = view
    survey = read_survey(row["survey"])
    gcps = read_gcp_list(row["gcp"])
    width, height = 2 * int(grid.intrinsics[0, 2] + 0.5), 2 * int(grid.intrinsics[1, 2] + 0.5)
    origin = LocalOrigin.around(survey[["E", "N", "H"]].to_numpy())
    return view, survey, gcps, (width, height), origin


def resect_demo(demo_front, gcps=None):
    (outdir, row, grid, *_), survey, demo_gcps, size, origin = demo_front
    facade = resect_facade(
        gcps or demo_gcps,
        row["gcp"],
        [row["image"]],
        {"front.jpg": size},
        {"front.jpg": (grid.intrinsics, "sheet", True)},
        parse_crs("EPSG:2100"),
        origin,
        survey,
        grid.rectification.corners,
        ResectionSettings(),
    )
    return resection_record(facade, "EPSG:2100", origin)


def test_every_control_point_is_used_or_has_a_reason(demo_front):
    (_, row, *_), _, gcps, size, _ = demo_front
    front = gcps.controls("front.jpg")
    outside = GroundControlPoint("OUT", front[0].geo, (size[0] + 40.0, 10.0), "front.jpg")
    blunder = GroundControlPoint("BAD", front[1].geo, (front[1].pixel[0] + 60.0, front[1].pixel[1]), "front.jpg", "control")
    points = tuple(p for p in gcps.points if p is not front[1]) + (outside, blunder)
    record = resect_demo(demo_front, GcpList(gcps.crs, points))
    reasons = {u["name"]: u["reason"] for u in record["unused_control_points"]}
    assert "outside the photo" in reasons["OUT"] and "rejected as a blunder" in reasons["BAD"]
    assert any("is not one of this facade's" in r for r in reasons.values())  # the side view's points
    used = [p["name"] for p in record["control_points"] if p["used"]]
    listed = set(used) | set(reasons) | {p["name"] for p in record["check_points"]}
    assert listed == {p.name for p in points}


def test_check_points_from_the_resection_are_within_twice_the_expected_noise(demo_front):
    (_, _, grid, *_), *_ = demo_front
    record = resect_demo(demo_front)
    distance = np.linalg.norm(np.array(record["photos"]["front.jpg"]["camera"]["center"]) - record["wall_planes"][0]["centre"])
    expected = np.hypot(0.005, 0.3 * distance / grid.intrinsics[0, 0])  # survey sigma 5 mm per axis, clicks 0.3 px (a 480 px photo here)
    assert record["check_accuracy"]["points"] >= 1
    assert max(record["check_accuracy"]["rmse_m"]) <= 2 * expected
    assert len(record["wall_planes"]) == 1 and record["wall_planes"][0]["rms_m"] < 0.01


def test_oracle_registration_on_the_survey_wall_lands_on_the_true_mesh(demo_front):
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    record = resect_demo(demo_front)
    registered, result, origin = register_on_walls(features, grid, record, survey, elements, RegistrationSettings())
    xyz = np.column_stack([registered[k] for k in "xyz"])
    distance = true_distance(outdir, xyz, origin.offset)
    wall = (registered["class"] == ETRIMS.index("building")) & (registered["feature"] == 0)
    assert result["converged"] and result["method"] == "resection"
    assert np.percentile(distance[wall], 95) < 0.01 and np.percentile(distance, 95) < 0.02
    assert abs(result["relief"]["depth_scale"] - 1.0) < 0.01


def test_a_scaled_and_tilted_depth_leaves_the_wall_on_the_survey(demo_front):
    """What a weak network does: depth 30 % too far and tilted. The wall is still the survey's."""
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    bent = features.copy()
    factor = 1.3 * (1 + 0.02 * (bent["u"] / 256.0))
    for k in "xyz":
        bent[k] = bent[k] * factor
    registered, result, origin = register_on_walls(bent, grid, resect_demo(demo_front), survey, None, RegistrationSettings())
    wall = (registered["class"] == ETRIMS.index("building")) & (registered["feature"] == 0)
    distance = true_distance(outdir, np.column_stack([registered[k][wall] for k in "xyz"]), origin.offset)
    assert np.percentile(distance, 95) < 0.01 and result["converged"]


def test_a_survey_far_from_the_control_points_is_refused(demo_front):
    """A survey 5 km off (another CRS, or another site): a clear error, not a wrong model."""
    (outdir, row, grid, *_), survey, gcps, size, origin = demo_front
    with pytest.raises(ResectionError, match="km apart: are the survey and the control points in different CRS"):
        resect_facade(
            gcps,
            row["gcp"],
            [row["image"]],
            {"front.jpg": size},
            {"front.jpg": (grid.intrinsics, "sheet", True)},
            parse_crs("EPSG:2100"),
            origin,
            survey.assign(E=survey["E"] + 5000.0),
            grid.rectification.corners,
            ResectionSettings(),
        )


def test_without_wall_points_the_control_points_give_the_plane(demo_front):
    (outdir, row, grid, *_), survey, gcps, size, origin = demo_front
    facade = resect_facade(
        gcps,
        row["gcp"],
        [row["image"]],
        {"front.jpg": size},
        {"front.jpg": (grid.intrinsics, "sheet", True)},
        parse_crs("EPSG:2100"),
        origin,
        survey.assign(code="opening"),
        grid.rectification.corners,
        ResectionSettings(),
    )
    assert (
        len(facade.planes) == 1 and all(i.startswith("gcp:") for i in facade.planes[0].point_ids) and len(facade.planes[0].point_ids) >= 4
    )


def unseen_resection(unseen_campaign, facade, corners):
    outdir, _ = unseen_campaign
    row = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade").loc[facade]
    camera = PinholeCamera.from_dict(json.loads((outdir / facade.split("_")[0] / "photo_camera.json").read_text())["camera"])
    survey = read_survey(row["survey"])
    origin = LocalOrigin.around(survey[["E", "N", "H"]].to_numpy())
    facade_record = resect_facade(
        read_gcp_list(row["gcp"]),
        row["gcp"],
        [row["image"]],
        {"photo.jpg": (640, 480)},
        {"photo.jpg": (camera.intrinsics, "sheet", True)},
        parse_crs("EPSG:2100"),
        origin,
        survey,
        corners,
        ResectionSettings(),
    )
    true_corners = np.array([[float(v) for v in p.split(",")] for p in row["corners"].split(";")])
    return facade_record, true_corners


@pytest.mark.parametrize("facade", ["facade01_front", "facade02_front"])
def test_corners_from_the_survey_fall_on_the_true_corners(unseen_campaign, facade):
    record, true_corners = unseen_resection(unseen_campaign, facade, None)
    assert record.outline["on_surveyed_corners"]
    assert np.linalg.norm(np.array(record.outline["corners_px"]) - true_corners, axis=1).max() < 1.5  # 640 px wide: 3 px at 2048


def test_a_misclicked_corner_is_warned_about(unseen_campaign, caplog):
    _, true_corners = unseen_resection(unseen_campaign, "facade01_front", None)
    clicked = true_corners.copy()
    clicked[2] += [12.0, -9.0]
    with caplog.at_level("WARNING"):
        record, _ = unseen_resection(unseen_campaign, "facade01_front", clicked)
    assert max(record.outline["given_corners_off_px"]) == pytest.approx(15.0, abs=1.5)
    assert "a mis-clicked corner?" in caplog.text


def test_ledges_stand_proud_of_the_survey_wall(small_campaign):
    outdir, _ = small_campaign
    outdir, row, grid, depth, features, elements = oracle_view(outdir, "historic_side", "side", (10.0, 9.0))
    survey, gcps = read_survey(row["survey"]), read_gcp_list(row["gcp"])
    origin = LocalOrigin.around(survey[["E", "N", "H"]].to_numpy())
    size = (2 * int(grid.intrinsics[0, 2] + 0.5), 2 * int(grid.intrinsics[1, 2] + 0.5))
    facade = resect_facade(
        gcps,
        row["gcp"],
        [row["image"]],
        {"side.jpg": size},
        {"side.jpg": (grid.intrinsics, "sheet", True)},
        parse_crs("EPSG:2100"),
        origin,
        survey,
        grid.rectification.corners,
        ResectionSettings(),
    )
    registered, record, origin = register_on_walls(
        features, grid, resection_record(facade, "EPSG:2100", origin), survey, elements, RegistrationSettings()
    )
    assert [round(f["proud_m"], 2) for f in record["raised_features"]] == [0.07, 0.07] and all(
        f["wall_points"] > 50 for f in record["raised_features"]
    )
    wall = (registered["class"] == ETRIMS.index("building")) & (registered["instance"] == 0)
    distance = true_distance(outdir, np.column_stack([registered[k][wall] for k in "xyz"]), origin.offset)
    assert np.percentile(distance, 95) < 0.01 and np.percentile(distance, 99) < 0.03


def test_a_wall_the_segmentation_took_for_a_window_stays_on_the_survey_wall(demo_front):
    """A brick wall labelled 99 % window by a weak network: one element over the whole facade, no surveyed outlines."""
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    blob = features.copy()
    blob["instance"] = 1
    blob["class"] = ETRIMS.index("window")
    blob["feature"] = 1  # the features stage keeps an element's points as one feature region
    whole = pd.DataFrame(
        [
            {
                "instance": 1,
                "element": "window_1",
                "area_px": grid.shape[0] * grid.shape[1],
                "hollow": False,
                "protrusion_source": "depth",
                "protrusion_m": 0.4,
                "depth_protrusion_m": 0.4,
            }
        ]
    )
    bent = blob.copy()
    bent["z"] = bent["z"] * (1 + 0.05 * np.sin(bent["u"] / 20.0))  # a network's wavy depth
    registered, record, origin = register_on_walls(
        bent, grid, resect_demo(demo_front), survey.assign(code=survey["code"].replace("opening", "x")), whole, RegistrationSettings()
    )
    assert "not an opening, on the wall" in record["protrusions"][0]["treatment"]
    truly_wall = {
        (u, v)
        for u, v, c, i in zip(features["u"], features["v"], features["class"], features["instance"])
        if c == ETRIMS.index("building") and i == 0
    }
    on_wall = np.array([(u, v) in truly_wall for u, v in zip(registered["u"], registered["v"])])
    distance = true_distance(outdir, np.column_stack([registered[k][on_wall] for k in "xyz"]), origin.offset)
    assert on_wall.sum() > 1000 and np.percentile(distance, 95) < 0.01


def test_opening_labels_that_no_element_claims_stay_on_the_survey_wall(demo_front):
    """Wall pixels labelled door in a column the elements stage dropped: wall, not the network's wavy relief."""
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    wall = (features["class"] == ETRIMS.index("building")) & (features["instance"] == 0)
    column = wall & (features["u"] >= np.percentile(features["u"][wall], 40)) & (features["u"] < np.percentile(features["u"][wall], 45))
    mislabelled = features.copy()
    mislabelled["class"][column] = ETRIMS.index("door")
    mislabelled["z"] = mislabelled["z"] * (1 + 0.05 * np.sin(mislabelled["u"] / 20.0))  # a network's wavy depth
    registered, _, origin = register_on_walls(
        mislabelled,
        grid,
        resect_demo(demo_front),
        survey.assign(code=survey["code"].replace("opening", "x")),
        elements,
        RegistrationSettings(),
    )
    columns = set(zip(features["u"][column], features["v"][column]))
    in_column = np.array([(u, v) in columns for u, v in zip(registered["u"], registered["v"])])
    distance = true_distance(outdir, np.column_stack([registered[k][in_column] for k in "xyz"]), origin.offset)
    assert in_column.sum() > 500 and np.percentile(distance, 95) < 0.01


def test_the_resections_blunders_are_named_for_the_other_stages():
    from facade3d.resection import rejected_control_points

    record = {"control_points": [{"name": "P2", "used": False}, {"name": "P1", "used": True}, {"name": "P0", "used": False}]}
    assert rejected_control_points(record) == ["P0", "P2"]
    assert rejected_control_points({}) == []


def test_a_model_short_of_the_surveyed_wall_is_not_converged(demo_front):
    """The registered wall covers only the lower half of the surveyed wall (a wrong frame or scale would do the same)."""
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    lower = features[features["v"] > grid.shape[0] / 2]
    _, record, _ = register_on_walls(lower, grid, resect_demo(demo_front), survey, None, RegistrationSettings())
    assert not record["converged"]
    (entry,) = record["extent"]
    assert entry["edges_m"]["top"] > 1.0 and entry["disagreement_m"] == max(entry["edges_m"].values())
    assert "extent on wall plane 0" in record["refinement"]["reason"] and "top edge" in record["refinement"]["reason"]
    _, whole, _ = register_on_walls(features, grid, resect_demo(demo_front), survey, None, RegistrationSettings())
    assert whole["converged"] and whole["extent"][0]["disagreement_m"] < RegistrationSettings().extent_tolerance_m


def test_a_surveyed_opening_without_back_points_takes_the_recess_the_reveal_measured(demo_front):
    """The elements stage measured the window's recess from its reveal: the registration builds it there."""
    (outdir, row, grid, depth, features, elements), survey, _, _, _ = demo_front
    resection = resect_demo(demo_front)
    _, plain, _ = register_on_walls(features, grid, resection, survey, elements, RegistrationSettings())
    assert plain["protrusions"] and not any(p["source"].startswith("reveal") for p in plain["protrusions"])
    revealed = elements.assign(protrusion_source="reveal", protrusion_m=0.123)
    _, record, _ = register_on_walls(features, grid, resection, survey, revealed, RegistrationSettings())
    taken = [p for p in record["protrusions"] if p["source"].startswith("reveal")]
    assert len(taken) == len(plain["protrusions"]) and all(p["protrusion_m"] == 0.123 for p in taken)
