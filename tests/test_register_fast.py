"""Registration on an in-memory facade (milliseconds, no rendered campaign): a 40 x 30 grid looking at a flat
wall 10 m ahead, a known similarity (scale 1.3, a rotation, a translation) to a survey on that wall, and the
stages of ``register_facade`` one by one: the fit, robust rejection, unused control points, the survey
selection, coverage, extent, check points, ledges and protrusions; ``refine`` against a scripted surface."""

import logging

import numpy as np
import pandas as pd
import pytest

from facade3d.classes import ETRIMS
from facade3d.cloud import VERTEX, labelled_cloud
from facade3d.crs import parse_crs
from facade3d.gcp import GcpList, GroundControlPoint
from facade3d.grid import FacadeGrid
from facade3d.rectify import rectify_from_corners
from facade3d.register import (
    ON_SURFACE_M,
    RegistrationSettings,
    Similarity,
    SurveySurface,
    refine,
    register_facade,
    robust_similarity,
    umeyama,
)

BUILDING, WINDOW, SKY = ETRIMS.index("building"), ETRIMS.index("window"), ETRIMS.index("sky")
CRS = parse_crs("EPSG:2100")
OFFSET = np.array([502000.0, 3931000.0, 0.0])  # LocalOrigin.around the survey: its minimum rounded down to 100 m
PHOTO = "front.jpg"


def turn(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


#: camera frame (x right, y down, z ahead) -> local metres (E, N, H): the camera looks north, turned 20 degrees.
TRUE = Similarity(1.3, turn(20) @ np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]), np.array([50.0, 40.0, 20.0]))
NORMAL = TRUE.rotation @ [0.0, 0.0, -1.0]  # the wall's normal in local metres, towards the camera
CONTROLS = {"C1": (54.5, 44.5), "C2": (344.5, 44.5), "C3": (344.5, 254.5), "C4": (54.5, 254.5), "C5": (199.5, 264.5)}
CHECKS = {"K1": (104.5, 149.5), "K2": (294.5, 149.5)}


def make_grid():
    """A 400 x 300 photo (f = 400 px) rectified as it is and resized to a 40 x 30 grid (10 photo pixels each)."""
    rect = rectify_from_corners([[-0.5, -0.5], [399.5, -0.5], [399.5, 299.5], [-0.5, 299.5]], None, 400, sources={PHOTO: np.eye(3)})
    return FacadeGrid.of(rect, 40, 30, np.array([[400.0, 0, 199.5], [0, 400.0, 149.5], [0, 0, 1]]), PHOTO)


GRID = make_grid()


def camera_point(pixel, depth=10.0):
    """The camera-frame point of a photo pixel on the wall (depth along the optical axis)."""
    return depth * GRID.rays(GRID.from_photo(PHOTO, np.array([pixel], dtype=np.float64)))[0]


def world(camera_points):
    """Campaign coordinates of camera-frame points under the true similarity."""
    return TRUE.apply(np.atleast_2d(camera_points)) + OFFSET


def wall_offset(local):
    """Signed distance (n,) of local points from the true wall, positive towards the camera."""
    return (np.asarray(local, dtype=np.float64) - TRUE.apply([[0.0, 0.0, 10.0]])[0]) @ NORMAL


def make_cloud(depth=None, labels=None, feature=None, instance=None):
    """The grid's points at ``depth`` (default: the wall, with a 5 cm bulge behind it in the middle) as a labelled cloud."""
    if depth is None:
        depth = np.full((30, 40), 10.0)
        depth[10:20, 15:25] += 0.05
    labels = np.full((30, 40), BUILDING, np.uint8) if labels is None else labels
    instance = np.zeros((30, 40), np.int32) if instance is None else instance
    flat = labelled_cloud(GRID.back_project(depth), labels, instance, ETRIMS)
    cloud = np.zeros(len(flat), VERTEX + [("feature", "i4")])
    for name in flat.dtype.names:
        cloud[name] = flat[name]
    if feature is not None:
        cloud["feature"] = feature[cloud["v"], cloud["u"]]
    return cloud, depth


WALL_S, WALL_T = np.linspace(-4.8, 4.8, 9), np.linspace(-3.6, 3.6, 7)  # a 1.2 m grid 0.1 m inside the wall's edges (camera frame)


def make_survey(s=WALL_S, t=WALL_T, z=10.0, code="wall", prefix="S"):
    """Survey points on a grid of camera-frame (x, y) at depth z, in campaign coordinates."""
    x, y = np.meshgrid(s, t)
    points = world(np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)]))
    return pd.DataFrame(
        {"id": [f"{prefix}{i}" for i in range(len(points))], "E": points[:, 0], "N": points[:, 1], "H": points[:, 2], "code": code}
    )


def make_gcps(moved=None, controls=CONTROLS, checks=CHECKS, extra=()):
    """The control and check points at their true coordinates; ``moved``: name -> (dE, dN, dH) added."""
    moved = moved or {}
    points = [
        GroundControlPoint(name, tuple(world(camera_point(pixel))[0] + moved.get(name, 0.0)), pixel, PHOTO, role)
        for role, chosen in (("control", controls), ("check", checks))
        for name, pixel in chosen.items()
    ]
    return GcpList(CRS, tuple(points) + tuple(extra))


def run(cloud=None, depth=None, gcps=None, survey=None, elements=None, **settings):
    if cloud is None:
        cloud, depth = make_cloud()
    return register_facade(
        cloud,
        GRID,
        depth,
        make_gcps() if gcps is None else gcps,
        make_survey() if survey is None else survey,
        [f"photos/{PHOTO}"],
        CRS,
        RegistrationSettings(**settings),
        elements,
    )


def xyz(registered):
    return np.column_stack([registered[k] for k in "xyz"]).astype(np.float64)


RECORD_KEYS = {
    "crs",
    "method",
    "local_origin",
    "coordinates",
    "camera_centre_local",
    "similarity",
    "control_points",
    "control_rms_m",
    "rejected_control_points",
    "unused_control_points",
    "robust_fit",
    "check_points",
    "check_accuracy",
    "survey_points_on_facade",
    "survey_coverage",
    "extent",
    "raised_points",
    "refinement",
    "converged",
    "protrusions",
}


def test_the_known_similarity_is_recovered_and_the_bulge_refined_onto_the_survey(caplog):
    cloud, depth = make_cloud()
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        registered, record, origin = run(cloud, depth)
    assert not caplog.records
    assert set(record) == RECORD_KEYS and origin.offset == tuple(OFFSET)
    fit = record["similarity"]
    assert set(fit) == {"scale", "rotation", "translation"} and fit["scale"] == pytest.approx(1.3, abs=1e-9)
    assert np.abs(np.array(fit["rotation"]) - TRUE.rotation).max() < 1e-9
    assert np.abs(np.array(fit["translation"]) - TRUE.translation).max() < 1e-8
    assert np.abs(np.array(record["camera_centre_local"]) - TRUE.translation).max() < 1e-8  # the camera at the frame's origin
    assert [p["name"] for p in record["control_points"]] == list(CONTROLS) and all(p["used"] for p in record["control_points"])
    assert max(np.abs(p["residual_m"]).max() for p in record["control_points"]) < 1e-9 and record["control_rms_m"] < 1e-9
    assert [p["name"] for p in record["check_points"]] == list(CHECKS)
    assert max(np.abs(p["error_m"]).max() for p in record["check_points"]) < 1e-8
    assert record["check_accuracy"]["points"] == 2 and record["check_accuracy"]["rms_3d_m"] < 1e-8
    assert record["crs"] == "EPSG:2100" and record["method"] == "similarity"
    assert record["local_origin"] == {"E": 502000.0, "N": 3931000.0, "H": 0.0}
    assert record["coordinates"] == "x, y, z of cloud_registered.ply are campaign CRS minus local_origin (float32 metres)"
    assert record["rejected_control_points"] == [] and record["unused_control_points"] == [] and record["robust_fit"] == "used"
    assert record["survey_points_on_facade"] == 63 and record["raised_points"] == 0 and record["protrusions"] == []
    assert record["survey_coverage"] == round(record["survey_coverage"], 4) and 0.85 < record["survey_coverage"] < 0.9
    assert record["extent"]["disagreement_m"] == 0.0 and record["extent"]["spacing_m"] == pytest.approx(1.56)
    refinement = record["refinement"]
    assert record["converged"] is True and refinement["converged"] is True
    assert refinement["reason"] == "every point within 0.1 mm of the surface"
    assert refinement["tolerance"] == 0.005 and refinement["max_iterations"] == 20 and len(refinement["iterations"]) == 2
    first = refinement["iterations"][0]
    assert first["points"] == 1064 and first["max_abs_m"] == pytest.approx(0.065, abs=1e-5)  # the bulge, 5 cm x 1.3
    # every field of the cloud kept, point for point; the points registered and on the wall
    assert registered.dtype.names == cloud.dtype.names + ("hollow",) and len(registered) == len(cloud)
    assert registered.dtype["x"] == np.float32 and not registered["hollow"].any()
    for name in ("u", "v", "class", "red", "instance", "feature"):
        assert np.array_equal(registered[name], cloud[name]), name
    moved = xyz(registered)
    assert np.abs(wall_offset(moved)).max() < 2e-5
    expected = TRUE.apply(np.column_stack([cloud[k] for k in "xyz"]).astype(np.float64))
    expected -= wall_offset(expected)[:, None] * NORMAL
    assert np.abs(moved - expected).max() < 2e-5  # moved along the normal only


def test_a_control_point_10_m_off_is_rejected_and_named(caplog):
    gcps = make_gcps({"C2": (10.0, 0.0, 0.0)})
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, record, _ = run(gcps=gcps)
    assert "control point(s) rejected as inconsistent: C2" in caplog.messages
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        assert run(gcps=make_gcps({"C2": (10.0, 0.0, 0.0), "C4": (0.0, 0.0, -6.0)}))[1]["rejected_control_points"] == ["C2", "C4"]
    assert "control point(s) rejected as inconsistent: C2, C4" in caplog.messages
    assert record["rejected_control_points"] == ["C2"] and record["robust_fit"] == "used" and record["converged"]
    assert [p["used"] for p in record["control_points"]] == [True, False, True, True, True]
    assert np.array(record["control_points"][1]["residual_m"]) == pytest.approx([-10.0, 0.0, 0.0], abs=1e-8)
    assert record["control_rms_m"] < 1e-9 and record["similarity"]["scale"] == pytest.approx(1.3, abs=1e-9)
    _, plain, _ = run(gcps=gcps, robust=False)
    assert plain["robust_fit"] == "off" and plain["rejected_control_points"] == [] and plain["control_rms_m"] > 1.0
    assert all(p["used"] for p in plain["control_points"]) and plain["similarity"]["scale"] != pytest.approx(1.3, abs=1e-3)


def test_the_robust_fit_needs_more_than_three_points_and_falls_back_when_none_agree(caplog):
    three = {name: CONTROLS[name] for name in ("C1", "C2", "C3")}
    _, record, _ = run(gcps=make_gcps({"C2": (10.0, 0.0, 0.0)}, controls=three), on_no_convergence="warn")
    assert record["robust_fit"] == "used" and record["rejected_control_points"] == []  # 3 points: not tried
    four = {name: CONTROLS[name] for name in ("C1", "C2", "C3", "C4")}
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, record, _ = run(gcps=make_gcps({"C2": (10.0, 0.0, 0.0), "C3": (0.0, -7.0, 3.0)}, controls=four))
    note = "no 3 control points agree within 0.25 m: all control points used"
    assert record["robust_fit"] == note and f"robust fit: {note}" in caplog.messages
    assert record["rejected_control_points"] == [] and all(p["used"] for p in record["control_points"])


def test_control_points_without_depth_or_off_the_grid_are_listed_with_their_reason():
    cloud, depth = make_cloud()
    depth[26, 19:21] = np.nan  # under C5 (grid pixel 19.5, 26)
    depth[14:16, 10] = np.nan  # under K1 (grid pixel 10, 14.5)
    controls = dict(CONTROLS, C6=(420.0, 100.0))  # beyond the grid's right edge
    checks = dict(CHECKS, K3=(100.0, -20.0))  # above its top edge
    other = GroundControlPoint("X1", (502050.0, 3931050.0, 20.0), (100.0, 100.0), "side.jpg")  # another photo's
    gcps = make_gcps(controls=controls, checks=checks, extra=(other,))
    _, record, _ = run(cloud, depth, gcps)
    depth_reason = "no depth at its pixel (sky, or a hole in depth.npy)"
    grid_reason = "outside the facade's grid (beyond its corners)"
    assert record["unused_control_points"] == [
        {"name": "C5", "role": "control", "reason": depth_reason},
        {"name": "C6", "role": "control", "reason": grid_reason},
        {"name": "K1", "role": "check", "reason": depth_reason},
        {"name": "K3", "role": "check", "reason": grid_reason},
    ]
    assert [p["name"] for p in record["control_points"]] == ["C1", "C2", "C3", "C4"]
    assert [p["name"] for p in record["check_points"]] == ["K2"] and record["control_rms_m"] < 1e-9


def test_check_points_off_the_fit_make_the_registration_not_converged(caplog):
    gcps = make_gcps({"K1": (0.0, 0.2, 0.0)})
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, record, _ = run(gcps=gcps)
    problem = "check points RMS 0.141 m exceeds 0.05 m (registration.check_tolerance_m): the georeference is wrong there"
    assert record["converged"] is False and record["refinement"]["reason"] == problem
    assert f"registration not converged: {problem}" in caplog.messages
    assert len(record["refinement"]["iterations"]) == 2  # the refinement's own iterations are kept
    assert np.array(record["check_points"][0]["error_m"]) == pytest.approx([0.0, -0.2, 0.0], abs=1e-8)
    assert run(gcps=gcps, check_tolerance_m=0.15)[1]["converged"]
    with pytest.raises(RuntimeError, match="registration refinement did not converge: check points RMS 0.141 m"):
        run(gcps=gcps, on_no_convergence="fail")


def test_only_survey_points_near_the_registered_wall_make_its_surface(caplog):
    near = make_survey(z=10.0 + 0.15 / 1.3)  # 15 cm behind the wall: within survey_distance_m
    off = make_survey(z=10.0 + 0.3 / 1.3, prefix="F")  # 30 cm behind: left out
    z = 10.0 + 0.15 / 1.3
    beside = make_survey([-4.875 - 0.6 / 1.3, 4.875 + 0.6 / 1.3], [0.0], z, prefix="B")  # 0.6 m beyond the wall's ends: left out
    inside = make_survey([-4.875 - 0.4 / 1.3, 4.875 + 0.4 / 1.3], [0.0], z, prefix="I")  # 0.4 m beyond: kept
    registered, record, _ = run(survey=pd.concat([near, off, beside, inside], ignore_index=True), extent_tolerance_m=1.0)
    assert record["survey_points_on_facade"] == 63 + 2 and record["converged"]
    box = np.abs(record["extent"]["survey_box_m"])  # of the survey points kept: the 0.4 m points, not the 0.6 m ones
    assert max(box[0], box[2]) == pytest.approx((4.875 + 0.4 / 1.3) * 1.3, abs=2e-3)
    covered = (registered["u"] >= 1) & (registered["u"] <= 38) & (registered["v"] >= 1) & (registered["v"] <= 28)
    assert np.abs(wall_offset(xyz(registered))[covered] + 0.15).max() < 2e-5  # onto the survey's surface
    _, below, _ = run(survey=pd.concat([make_survey(z=10.0 - 0.3 / 1.3, prefix="F"), off], ignore_index=True))
    assert below["survey_points_on_facade"] == 0
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        registered, record, _ = run(survey=off)
    reason = "only 0 survey point(s) lie within 0.2 m of the registered facade: no surface to refine on"
    assert record["converged"] is False and record["refinement"]["reason"] == reason and record["refinement"]["iterations"] == []
    assert f"refinement skipped: {reason}" in caplog.messages
    assert record["survey_coverage"] == 0.0 and record["survey_points_on_facade"] == 0 and np.isnan(record["extent"]["disagreement_m"])
    assert wall_offset(xyz(registered)).min() == pytest.approx(-0.065, abs=1e-5)  # the bulge left as the fit put it
    with pytest.raises(RuntimeError, match="did not converge: only 0 survey point"):
        run(survey=off, on_no_convergence="fail")


def test_three_survey_points_make_a_surface_and_two_do_not():
    three = make_survey(s=[-4.8, 4.8], t=[-3.6, 3.6]).iloc[:3]
    _, record, _ = run(survey=three)
    assert record["survey_points_on_facade"] == 3 and "covers only" in record["refinement"]["reason"]
    _, record, _ = run(survey=three.iloc[:2])
    assert record["refinement"]["reason"].startswith("only 2 survey point(s) lie within 0.2 m")


def test_a_survey_covering_too_little_of_the_wall_is_not_converged(caplog):
    left = make_survey(s=np.linspace(-4.8, -0.8, 5))  # the left 40 % of the wall
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, record, _ = run(survey=left)
    coverage = record["survey_coverage"]
    reason = (
        f"the survey surface covers only {coverage:.0%} of the wall points (minimum 50%): "
        "the cloud does not match the survey (a distorted or wrongly rectified photo?)"
    )
    assert 0.35 < coverage < 0.45 and record["converged"] is False and record["refinement"]["reason"] == reason
    assert f"refinement not converged: {reason}" in caplog.messages and len(record["refinement"]["iterations"]) >= 1
    exact = float(np.round(coverage * 1200) / 1200)  # the share of the grid's 1200 wall points, unrounded
    at_minimum = run(survey=left, min_coverage=exact, extent_tolerance_m=10.0)[1]
    assert at_minimum["converged"] and at_minimum["survey_coverage"] == coverage
    assert not run(survey=left, min_coverage=exact + 1e-9, extent_tolerance_m=10.0)[1]["converged"]


def test_a_model_reaching_beyond_the_survey_outline_is_not_converged(caplog):
    middle = make_survey(s=np.linspace(-3.8, 3.8, 16), t=np.linspace(-2.8, 2.8, 12))  # a 0.5 m grid, 1 m inside the wall's ends
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, record, _ = run(survey=middle)
    extent = record["extent"]
    assert record["survey_coverage"] >= 0.5 and extent["disagreement_m"] > 0.25
    reason = (
        f"the model's extent on the wall (box {extent['model_box_m']} m) disagrees with the survey's outline "
        f"({extent['survey_box_m']} m) by {extent['disagreement_m']:.2f} m (tolerance 0.25 m)"
    )
    assert record["converged"] is False and record["refinement"]["reason"] == reason
    assert f"refinement not converged: {reason}" in caplog.messages and len(record["refinement"]["iterations"]) == 2
    assert run(survey=middle, extent_tolerance_m=extent["disagreement_m"])[1]["converged"]  # at the tolerance: converged


def test_ledges_get_their_own_surface_and_the_wall_beside_them_stays_flat():
    proud = 0.15 / 1.3  # 15 cm in front of the wall
    depth = np.full((30, 40), 10.0)
    band = slice(21, 24)  # grid rows 21-23: camera y 1.6-2.1 m at 10 m, between the wall survey's rows at 1.2 and 2.4
    depth[band] -= proud
    cloud, depth = make_cloud(depth)
    wall = make_survey(t=np.linspace(-3.6, 3.6, 7))
    ledge = make_survey(np.linspace(-4.8, 4.8, 17), [1.55, 1.85, 2.15], z=10.0 - proud, code="ledge", prefix="L")
    survey = pd.concat([wall, ledge], ignore_index=True)
    registered, record, _ = run(cloud, depth, survey=survey)
    offset = wall_offset(xyz(registered))
    rows, ends = np.isin(registered["v"], [21, 22, 23]), np.isin(registered["u"], [0, 39])  # the survey's ends are 0.1 m inside
    assert record["converged"] and record["raised_points"] == int((rows & ~ends).sum()) == 3 * 38
    assert np.abs(offset[rows & ~ends] - 0.15).max() < 2e-5 and np.abs(offset[~rows]).max() < 2e-5
    assert np.abs(offset[rows & ends] - 0.15).max() < 2e-5  # covered by neither surface: left where the fit put them
    # without the ledge code its points are wall points: the wall surface bends to them and no ledge is counted
    _, plain, _ = run(cloud, depth, survey=survey, raised_codes=())
    assert plain["raised_points"] == 0
    # three ledge points make a surface of their own
    three = make_survey([-0.3, 0.3], [1.6], z=10.0 - proud, code="ledge", prefix="L")  # edges under raised_max_edge_m
    apex = make_survey([0.0], [2.1], z=10.0 - proud, code="ledge", prefix="A")
    _, few, _ = run(cloud, depth, survey=pd.concat([wall, three, apex], ignore_index=True))
    assert few["raised_points"] > 0
    # the ledge surface drops triangles longer than raised_max_edge_m: none here are longer than 1.2 m
    assert run(cloud, depth, survey=survey, raised_max_edge_m=0.25)[1]["raised_points"] == 0


def test_fewer_than_three_wall_points_are_refused():
    labels = np.full((30, 40), SKY, np.uint8)
    labels[0, :2] = BUILDING
    cloud, depth = make_cloud(np.full((30, 40), 10.0), labels)
    message = (
        r"^only 2 wall point\(s\) \(class building, no feature\) in the cloud: the segmentation found no wall "
        r"\(see labels_rgb\.png\); no plane to refine on$"
    )
    with pytest.raises(ValueError, match=message):
        run(cloud, depth)
    labels[0, 2] = BUILDING
    _, record, _ = run(*make_cloud(np.full((30, 40), 10.0), labels))
    assert record["refinement"]["reason"].startswith("only 1 survey point(s)")  # three make a plane to look for the survey near


def window_scene(hollow=False):
    """The wall with a window at grid columns 5-12, rows 5-12 (its points on the wall: the protrusion puts them 0.3 m
    behind it) and the survey's opening outline half a grid pixel beyond its outermost points."""
    depth, labels, feature = np.full((30, 40), 10.0), np.full((30, 40), BUILDING, np.uint8), np.zeros((30, 40), int)
    labels[5:13, 5:13], feature[5:13, 5:13] = WINDOW, 1
    instance = np.where(feature > 0, 1, 0).astype(np.int32)
    cloud, depth = make_cloud(depth, labels, feature, instance)
    corners = [camera_point((54.5 + dx, 54.5 + dy)) for dx in (-5, 75) for dy in (-5, 75)]
    points = world(np.array(corners))
    opening = pd.DataFrame({"id": ["O1", "O2", "O3", "O4"], "E": points[:, 0], "N": points[:, 1], "H": points[:, 2], "code": "opening"})
    elements = pd.DataFrame({"instance": [1], "element": ["window_1"], "protrusion_m": [0.3], "hollow": [hollow]})
    return cloud, depth, pd.concat([make_survey(), opening], ignore_index=True), elements


def test_a_window_is_protruded_into_the_wall_inside_its_survey_outline():
    cloud, depth, survey, elements = window_scene()
    registered, record, _ = run(cloud, depth, survey=survey, elements=elements)
    window = registered["feature"] == 1
    (protrusion,) = record["protrusions"]
    assert protrusion["element"] == "window_1" and protrusion["status"] == "protruded inside the survey outline"
    assert protrusion["survey_outline_points"] == 4 and protrusion["protruded_points"] == 64 == int(window.sum())
    assert np.abs(wall_offset(xyz(registered)[window]) + 0.3).max() < 2e-5 and not registered["hollow"].any()
    assert np.abs(wall_offset(xyz(registered)[~window])).max() < 2e-5
    off, off_record, _ = run(cloud, depth, survey=survey, elements=elements, protrude=False)
    assert off_record["protrusions"] == [] and np.abs(wall_offset(xyz(off)[window])).max() < 2e-5  # where the fit put it
    _, none_record, _ = run(cloud, depth, survey=survey)
    assert none_record["protrusions"] == []
    # the outline codes and reach of the settings are the ones used
    assert run(cloud, depth, survey=survey, elements=elements, outline_codes=("door",))[1]["protrusions"][0]["survey_outline_points"] == 0
    assert run(cloud, depth, survey=survey, elements=elements, outline_reach_m=0.01)[1]["protrusions"][0]["survey_outline_points"] == 0


def test_a_hollow_window_is_flagged_and_pushed_in_by_the_hollow_offset():
    cloud, depth, survey, elements = window_scene(hollow=True)
    registered, record, _ = run(cloud, depth, survey=survey, elements=elements, hollow_offset_m=0.5)
    window = registered["feature"] == 1
    assert record["protrusions"][0]["hollow"] is True
    assert np.array_equal(registered["hollow"] == 1, window) and registered.dtype["hollow"] == np.uint8
    assert np.abs(wall_offset(xyz(registered)[window]) + 0.5).max() < 2e-5


class ScriptedSurface:
    """A stand-in for SurveySurface: covers the points with x >= 0 and gives the scripted largest distances in turn
    (every covered point at that distance, normal +z), recording what it was asked."""

    def __init__(self, largest):
        self.largest, self.asked = list(largest), []

    def covers(self, points):
        return np.asarray(points)[:, 0] >= 0

    def signed_distance(self, points, towards):
        self.asked.append((np.array(points), np.array(towards)))
        value = self.largest.pop(0)
        distance = np.full(len(points), value)
        if len(points) > 1:
            distance[1:] = value / 2
        return distance, np.tile([0.0, 0.0, 1.0], (len(points), 1))


POINTS = np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])


def test_refine_stops_when_the_largest_distance_settles_or_grows(caplog):
    camera = np.array([0.0, 0.0, 20.0])
    surface = ScriptedSurface([1.0, 1.25])  # exactly tolerance 25 % more: settled, not diverged
    moved, outcome = refine(POINTS, np.array([True, True, True]), surface, camera, tolerance=0.25)
    assert outcome.converged and outcome.reason == "largest distance changed by <= 25.0%" and len(outcome.iterations) == 2
    assert np.array_equal(moved, POINTS - [[0, 0, 1.0], [0, 0, 0.5], [0, 0, 0]])  # moved once, by the first distances
    assert [len(asked) for asked, _ in surface.asked] == [2, 2] and np.array_equal(surface.asked[0][1], camera)
    assert outcome.iterations[1] == {
        "iteration": 2,
        "points": 2,
        "max_abs_m": 1.25,
        "mean_abs_m": 0.9375,
        "rms_m": np.sqrt(1.25**2 * 0.625),
    }
    down = refine(POINTS, np.ones(3, bool), ScriptedSurface([1.0, 0.75]), camera, tolerance=0.25)[1]
    assert down.converged and len(down.iterations) == 2  # 25 % less: settled
    with caplog.at_level(logging.WARNING, logger="facade3d.register"):
        _, grown = refine(POINTS, np.ones(3, bool), ScriptedSurface([1.0, 1.5]), camera, tolerance=0.25)
    assert not grown.converged and grown.reason == "diverged: the largest distance grew" and len(grown.iterations) == 2
    assert "refinement did not converge: diverged: the largest distance grew after 2 iterations" in caplog.messages
    _, falling = refine(POINTS, np.ones(3, bool), ScriptedSurface([1.0, 0.5, 0.25, 0.125]), camera, tolerance=0.25, max_iterations=3)
    assert not falling.converged and falling.reason == "max_iterations" and len(falling.iterations) == 3
    _, kept = refine(POINTS, np.array([False, True, True]), ScriptedSurface([1.0, 0.5, 0.25]), camera, tolerance=0.25, max_iterations=3)
    assert [step["points"] for step in kept.iterations] == [1, 1, 1]  # movable and covered


def test_refine_stops_at_once_on_the_surface():
    on = refine(POINTS, np.ones(3, bool), ScriptedSurface([ON_SURFACE_M]), np.zeros(3))[1]
    assert on.converged and on.reason == "every point within 0.1 mm of the surface" and len(on.iterations) == 1
    nothing = refine(POINTS, np.zeros(3, bool), ScriptedSurface([0.0]), np.zeros(3))[1]
    assert nothing.converged and nothing.iterations == [{"iteration": 1, "points": 0, "max_abs_m": 0.0, "mean_abs_m": 0.0, "rms_m": 0.0}]
    assert refine(POINTS, np.ones(3, bool), ScriptedSurface([2 * ON_SURFACE_M, 1.0]), np.zeros(3), tolerance=0.25)[1].reason.startswith(
        "div"
    )


def test_survey_surface_sign_coverage_and_long_edges():
    x, y = np.meshgrid(np.arange(0.0, 10.1, 1.0), np.arange(0.0, 6.1, 1.0))
    flat = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    surface = SurveySurface(flat)
    points = np.array([[2.3, 2.6, 0.5], [7.7, 4.1, -0.25]])
    distance, normals = surface.signed_distance(points, np.array([5.0, 3.0, 20.0]))
    assert distance == pytest.approx([0.5, -0.25], abs=1e-6) and np.allclose(normals, [0, 0, 1])
    distance, normals = surface.signed_distance(points, np.array([5.0, 3.0, -20.0]))
    assert distance == pytest.approx([-0.5, 0.25], abs=1e-6) and np.allclose(normals, [0, 0, -1])
    assert list(surface.covers(np.array([[5.0, 3.0, 0.4], [10.5, 3.0, 0.0], [5.0, -0.5, 0.0]]))) == [True, False, False]
    gap = flat[(flat[:, 0] <= 3) | (flat[:, 0] >= 7)]  # nothing surveyed between x = 3 and 7: no triangle across it
    assert list(SurveySurface(gap).covers(np.array([[5.0, 3.0, 0.0], [1.5, 3.0, 0.0]]))) == [False, True]
    assert list(SurveySurface(gap, max_edge_m=4.2).covers(np.array([[5.0, 3.0, 0.0]]))) == [True]
    triangle = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 2.0, 0.0]])  # longest edge sqrt(13)
    assert SurveySurface(triangle, max_edge_m=np.sqrt(13) + 1e-9).covers(np.array([[0.5, 0.5, 0.0]]))[0]
    assert not SurveySurface(triangle, max_edge_m=np.sqrt(13) - 1e-9).covers(np.array([[0.5, 0.5, 0.0]]))[0]
    with pytest.raises(ValueError, match=r"^2 survey point\(s\) on the facade; a surface needs 3$"):
        SurveySurface(flat[:2])


def test_robust_similarity_skips_collinear_triples_and_refuses_when_none_agree():
    rng = np.random.default_rng(5)
    source = np.vstack([np.outer([0.0, 1.0, 2.0], [1.0, 2.0, 0.5]), rng.uniform(-5, 5, (3, 3))])  # the first triple is collinear
    target = 2.0 * source @ turn(40).T + [3.0, -1.0, 7.0]
    fit, inliers = robust_similarity(source, target, 0.01)
    assert inliers.all() and fit.scale == pytest.approx(2.0, abs=1e-9) and np.allclose(fit.rotation, turn(40), atol=1e-9)
    moved = target.copy()
    moved[1] += [0.0, 5.0, 0.0]
    with pytest.raises(ValueError, match=r"^no 3 control points agree within 0.01 m$"):
        robust_similarity(source[:3].copy() + [[0, 0, 0], [0, 0, 0], [0.0, 1.0, 0]], moved[:3], 0.01)
    fit, inliers = robust_similarity(source, moved, 0.01)
    assert list(np.flatnonzero(~inliers)) == [1] and fit.scale == pytest.approx(2.0, abs=1e-9)


def test_robust_similarity_prefers_the_closer_of_two_equally_large_sets():
    """Two groups of 3 points, the first exact under the identity, the second turned a half about its centre and
    a millimetre off any similarity: either group's fit keeps its 3 points (no mixed triple keeps any within 1 cm),
    and the first, of the smaller summed error, is kept (the second, tried later, does not replace it)."""
    source = np.array([[0.0, 0, 0], [4, 0, 0], [0, 3, 0], [20, 0, 0], [24, 0, 0], [20, 3, 0]])
    target = source.copy()
    centre = source[3:].mean(axis=0)
    target[3:] = (source[3:] - centre) @ turn(180).T + centre
    target[5] += [0.0, 0.0, 0.001]
    fit, inliers = robust_similarity(source, target, 0.01)
    assert list(inliers) == [True, True, True, False, False, False]
    assert np.abs(fit.apply(source[:3]) - target[:3]).max() < 1e-9
    fit, inliers = robust_similarity(source[[3, 4, 5, 0, 1, 2]], target[[3, 4, 5, 0, 1, 2]], 0.01)
    assert list(inliers) == [False, False, False, True, True, True]  # the better group found second replaces the first


def test_umeyama_refuses_mismatched_shapes():
    points = np.random.default_rng(2).uniform(-1, 1, (4, 3))
    for source, target in (
        (points, points[:3]),
        (points[:, :2], points[:, :2]),
        (points[None], points[None]),
        (points.ravel(), points.ravel()),
    ):
        with pytest.raises(ValueError, match=r"^source and target must be the same \(n, 3\)"):
            umeyama(source, target)
    fit = umeyama(points.astype(np.float32), points.astype(np.float32))
    assert fit.scale == pytest.approx(1.0, abs=1e-6) and np.allclose(fit.rotation, np.eye(3), atol=1e-6)
    assert fit.translation.dtype == np.float64
    nearly = np.outer(np.arange(4.0), [1, 2, 3]) + np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 1e-4, 0]])
    assert umeyama(nearly, nearly).scale == pytest.approx(1.0)  # 1e-4 off the line is not collinear
    with pytest.raises(ValueError, match="collinear"):
        umeyama(np.outer(np.arange(4.0), [1, 2, 3]) * 1e-13, np.outer(np.arange(4.0), [1, 2, 3]))


def test_without_check_points_or_control_points():
    _, record, _ = run(gcps=make_gcps(checks={}))
    assert record["converged"] and record["check_points"] == [] and record["check_accuracy"] == {"points": 0}
    with pytest.raises(ValueError, match=r"^0 control point\(s\); a similarity needs at least 3$"):
        run(gcps=make_gcps(controls={}))


def test_the_refinement_uses_the_settings_iterations_and_tolerance():
    _, record, _ = run(max_iterations=1, tolerance=0.01)
    refinement = record["refinement"]
    assert refinement["reason"] == "max_iterations" and not record["converged"] and len(refinement["iterations"]) == 1
    assert (refinement["max_iterations"], refinement["tolerance"]) == (1, 0.01)


def test_refine_defaults_and_float64_points():
    _, outcome = refine(POINTS, np.ones(3, bool), ScriptedSurface([1.0, 0.996]), np.zeros(3))
    assert outcome.converged is True and outcome.reason == "largest distance changed by <= 0.5%"  # the default 0.5 %
    _, outcome = refine(POINTS, np.ones(3, bool), ScriptedSurface([1.0, 0.99, 0.5, 0.25]), np.zeros(3), max_iterations=3)
    assert outcome.converged is False and len(outcome.iterations) == 3  # 1 % is more than the default tolerance
    _, outcome = refine(POINTS, np.ones(3, bool), ScriptedSurface([1e6 / 2**k for k in range(25)]), np.zeros(3))
    assert outcome.converged is False and outcome.reason == "max_iterations" and len(outcome.iterations) == 20  # the default
    moved, _ = refine(POINTS.astype(np.float32), np.ones(3, bool), ScriptedSurface([0.1, 0.0]), np.zeros(3))
    assert moved.dtype == np.float64 and moved[0, 2] == -0.1
    moved, _ = refine(POINTS.astype(int), np.ones(3, bool), ScriptedSurface([0.25, 0.0]), np.zeros(3))
    assert moved[0, 2] == -0.25


def test_the_control_rms_is_over_the_used_points():
    _, record, _ = run(gcps=make_gcps({"C1": (0.01, 0.0, 0.0), "C3": (0.0, -0.02, 0.0)}))
    residuals = np.array([p["residual_m"] for p in record["control_points"]])
    assert all(p["used"] for p in record["control_points"]) and np.abs(residuals).max() > 1e-3
    assert record["control_rms_m"] == pytest.approx(np.sqrt((residuals**2).sum(axis=1).mean()), rel=1e-12)


def test_float32_and_integer_inputs_give_the_float64_results():
    rng = np.random.default_rng(8)
    source = rng.uniform(-50, 50, (6, 3)).astype(np.float32)
    target = (1.7 * source.astype(np.float64) @ turn(33).T + 1000.0).astype(np.float32)
    fit, exact = umeyama(source, target), umeyama(source.astype(np.float64), target.astype(np.float64))
    assert fit.scale == exact.scale and np.array_equal(fit.rotation, exact.rotation) and np.array_equal(fit.translation, exact.translation)
    assert np.array_equal(exact.apply(source), exact.apply(source.astype(np.float64)))
    x, y = np.meshgrid(np.arange(0.0, 6.1, 1.5), np.arange(0.0, 4.1, 1.0))
    flat = np.column_stack([x.ravel(), y.ravel(), 0.1 * x.ravel() + 0.01 * y.ravel()]) + [1000.3, 2000.7, 0.0]
    query = np.array([[1003.1, 2002.2, 0.9]])
    towards = np.array([1003.0, 2002.0, 50.0])
    single = SurveySurface(flat.astype(np.float32)).signed_distance(query, towards)[0]
    assert single == SurveySurface(flat.astype(np.float32).astype(np.float64)).signed_distance(query, towards)[0]
    assert np.array_equal(SurveySurface(flat).vertices, flat)


def test_umeyama_collinearity_is_relative_to_the_spread_and_named():
    line = np.outer(np.linspace(0.0, 1000.0, 5), [0.6, 0.8, 0.0])
    bent = line + np.array([[0, 0, 0], [0, 0, 1e-4], [0, 0, 0], [0, 0, -1e-4], [0, 0, 0]])  # 0.1 mm off a 1 km line
    message = r"^the control points are collinear: no rotation about their line can be found$"
    with pytest.raises(ValueError, match=message):
        umeyama(bent, bent)
    tiny = np.array([[0.0, 0, 0], [0.01, 0, 0], [0, 1e-4, 0], [0.01, 1e-4, 0]])  # 1 cm by 0.1 mm
    assert umeyama(tiny, tiny).scale == pytest.approx(1.0)
    nearly = line + np.array([[0, 0, 0], [0, 0, 1e-5], [0, 0, 0], [0, 0, -1e-5], [0, 0, 0]]) * 1e-3  # 1e-8 m off 1 km
    with pytest.raises(ValueError, match=message):
        umeyama(nearly, nearly)
    modest = np.array([[0.0, 0, 0], [0.5, 0, 0], [0, 7e-7, 0], [0.5, 7e-7, 0]])  # 0.5 m by 0.7 micron: s1/s0 above 1e-6
    assert umeyama(modest, modest).scale == pytest.approx(1.0)


def test_survey_surface_default_edge_and_a_camera_close_to_a_shifted_plane():
    triangle = np.array([[0.0, 0.0, -50.0], [3.5, 0.0, -50.0], [0.0, 1.0, -50.0]])  # longest edge 3.64 m: dropped by default
    assert not SurveySurface(triangle).covers(np.array([[0.5, 0.3, -50.0]]))[0]
    assert SurveySurface(triangle, max_edge_m=3.7).covers(np.array([[0.5, 0.3, -50.0]]))[0]
    x, y = np.meshgrid(np.arange(0.0, 6.1, 1.0), np.arange(0.0, 4.1, 1.0))
    plane = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, -50.0)])  # far from the origin
    surface = SurveySurface(plane)
    point = np.array([[2.5, 1.5, -49.8]])
    for camera, sign in (([3.0, 2.0, -40.0], 1.0), ([3.0, 2.0, -49.5], 1.0), ([3.0, 2.0, -60.0], -1.0)):
        distance, normals = surface.signed_distance(point, np.array(camera))
        assert distance == pytest.approx([0.2 * sign], abs=1e-5) and normals[0] == pytest.approx([0, 0, sign]), camera
