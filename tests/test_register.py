"""Registration: Umeyama, robust rejection of a wrong control point, the terminating refinement,
and the oracle cloud landing on the true mesh."""

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.cloud import labelled_cloud
from facade3d.crs import parse_crs
from facade3d.elements import elements_table, find_elements, with_protrusions
from facade3d.features import FeatureSettings, identify_features
from facade3d.gcp import GcpList, GroundControlPoint, read_gcp_list
from facade3d.grid import FacadeGrid
from facade3d.plane import extent_disagreement, fit_plane
from facade3d.rectify import rectify_from_corners
from facade3d.register import RegistrationSettings, SurveySurface, accuracy, refine, register_facade, robust_similarity, umeyama
from facade3d.samples import oracle_depth_path, oracle_labels_path, parse_corners
from facade3d.survey import read_survey


def rotation(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def test_umeyama_recovers_a_similarity():
    rng = np.random.default_rng(0)
    source = rng.uniform(-5, 5, (8, 3))
    target = 1.7 * source @ rotation(30).T + [100.0, -20.0, 3.0]
    fit = umeyama(source, target)
    assert fit.scale == pytest.approx(1.7) and np.allclose(fit.rotation, rotation(30)) and np.allclose(fit.apply(source), target)
    with pytest.raises(ValueError, match="collinear"):
        umeyama(np.outer(np.arange(4.0), [1, 2, 3]), np.outer(np.arange(4.0), [1, 2, 3]))
    with pytest.raises(ValueError, match="2 control point"):
        umeyama(source[:2], target[:2])


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q * np.sign(np.linalg.det(q))


def test_umeyama_never_returns_a_reflection_for_coplanar_points():
    """Facade control points are coplanar, on a plane of any orientation, and a photo may be seen mirrored:
    the fit is always a rotation (det R = +1) that maps the points exactly (a mirror image of a planar set is
    a half-turn of it); without the reflection guard the SVD returns det R = -1 for about half of them."""
    rng = np.random.default_rng(24)
    for trial in range(300):
        n = rng.integers(3, 9)
        plane = random_rotation(rng)
        flat = np.column_stack([rng.uniform(0, 12, n), rng.uniform(0, 8, n), np.zeros(n)])
        source = flat @ plane.T + rng.uniform(-50, 50, 3)
        seen = flat * [-1.0, 1.0, 1.0] if trial % 2 else flat  # every other trial mirrored in the plane
        scale, rotation, shift = rng.uniform(0.5, 2.0), random_rotation(rng), rng.uniform(-1e3, 1e3, 3)
        target = scale * (seen @ plane.T) @ rotation.T + shift
        fit = umeyama(source, target)
        assert np.linalg.det(fit.rotation) == pytest.approx(1.0, abs=1e-9), trial
        assert np.allclose(fit.rotation.T @ fit.rotation, np.eye(3), atol=1e-9), trial
        assert fit.scale == pytest.approx(scale, rel=1e-9) and np.abs(fit.apply(source) - target).max() < 1e-8, trial


def test_robust_fit_rejects_the_wrong_point():
    rng = np.random.default_rng(1)
    source = rng.uniform(-5, 5, (7, 3))
    target = source @ rotation(-12).T + [5.0, 5.0, 0.0]
    target[4] += [10.0, 0.0, 0.0]
    fit, inliers = robust_similarity(source, target, 0.1)
    assert list(np.flatnonzero(~inliers)) == [4] and np.allclose(fit.rotation, rotation(-12))


def test_accuracy_statistics():
    errors = np.array([[0.01, 0.0, 0.02], [-0.01, 0.0, -0.02]])
    stats = accuracy(errors)
    assert stats["rmse_m"] == pytest.approx([0.01, 0.0, 0.02]) and stats["le90_m"] == pytest.approx(1.6449 * 0.02)
    assert stats["ce90_m"] == pytest.approx(2.1460 * np.sqrt(0.01**2 / 2))


def test_refinement_terminates_and_says_why():
    v, u = np.mgrid[0:20, 0:20]
    survey = np.column_stack([u.ravel() * 0.5, v.ravel() * 0.5, np.zeros(400)])
    surface = SurveySurface(survey)
    noisy = survey[::3] + [0.1, 0.1, 0.0] + np.column_stack([np.zeros((134, 2)), np.random.default_rng(0).normal(0, 0.05, 134)])
    moved, outcome = refine(noisy, np.ones(len(noisy), bool), surface, np.array([5.0, 5.0, 20.0]))
    covered = surface.covers(noisy)
    assert covered.mean() > 0.8 and np.array_equal(moved[~covered], noisy[~covered])
    assert outcome.converged and len(outcome.iterations) <= 3 and np.abs(moved[covered, 2]).max() < 1e-5
    _, capped = refine(noisy, np.ones(len(noisy), bool), surface, np.array([5.0, 5.0, 20.0]), max_iterations=1)
    assert not capped.converged and capped.reason == "max_iterations"


def oracle_view(outdir, facade, view, size):
    """Oracle grid, depth, feature cloud and elements of one demo facade."""
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade")
    row = sheet.loc[facade]
    camera = PinholeCamera.from_dict(json.loads((outdir / "historic" / f"{view}_camera.json").read_text())["camera"])
    rect = rectify_from_corners(parse_corners(row["corners"]), size, 1024, sources={f"{view}.jpg": np.eye(3)})
    grid = FacadeGrid.of(rect, 256, 256, camera.intrinsics, f"{view}.jpg")
    depth = grid.resample_depth(np.load(oracle_depth_path(row["image"])))
    labels = grid.resample(np.array(Image.open(oracle_labels_path(row["image"]))), fill=0).astype(np.uint8)
    points = grid.back_project(depth)
    elements, instances = find_elements(labels, ETRIMS)
    elements = with_protrusions(elements, instances, points, labels == ETRIMS.index("building"), 6, "median")
    table = elements_table(facade, elements, grid.rectification.metres_per_pixel, grid.shape, "median")
    cloud = labelled_cloud(points, labels, instances, ETRIMS)
    features, _ = identify_features(cloud, ETRIMS, grid.rectification.metres_per_pixel, FeatureSettings())
    return outdir, row, grid, depth, features, table


@pytest.fixture(scope="module")
def oracle_front(small_campaign):
    return oracle_view(small_campaign[0], "historic_front", "front", (14.0, 9.0))


def true_distance(outdir, points_local, origin):
    import open3d as o3d
    from plyfile import PlyData

    ply = PlyData.read(str(outdir / "historic" / "mesh_true.ply"))
    vertices = np.column_stack([ply["vertex"][k] for k in "xyz"]) - np.array(origin)
    triangles = np.vstack(ply["face"]["vertex_indices"])
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(points_local.astype(np.float32))).numpy()


def test_oracle_cloud_lands_on_the_true_mesh(oracle_front):
    outdir, row, grid, depth, features, _ = oracle_front
    registered, record, origin = register_facade(
        features,
        grid,
        depth,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
    )
    wall = (registered["class"] == ETRIMS.index("building")) & (registered["feature"] == 0)
    distance = true_distance(outdir, np.column_stack([registered[k][wall] for k in "xyz"]), origin.offset)
    assert np.sqrt(np.mean(distance**2)) <= 0.01
    assert record["converged"] and record["control_rms_m"] < 0.02 and record["check_accuracy"]["points"] >= 1
    assert record["check_accuracy"]["rms_3d_m"] < 0.03 and not record["rejected_control_points"]
    listed = [p["name"] for p in record["control_points"] + record["check_points"] + record["unused_control_points"]]
    assert sorted(listed) == sorted(p.name for p in read_gcp_list(row["gcp"]).for_image("front.jpg"))  # none vanishes


def test_oracle_openings_are_protruded_inside_the_survey_outline(oracle_front):
    outdir, row, grid, depth, features, elements = oracle_front
    registered, record, origin = register_facade(
        features,
        grid,
        depth,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
        elements,
    )
    windows = [p for p in record["protrusions"] if p["element"]]
    assert len(windows) == 3 and all(
        p["status"] == "protruded inside the survey outline" and p["survey_outline_points"] >= 8 for p in windows
    )
    protruded = (registered["feature"] > 0) & (registered["class"] == ETRIMS.index("window"))
    distance = true_distance(outdir, np.column_stack([registered[k][protruded] for k in "xyz"]), origin.offset)
    assert np.percentile(distance, 95) < 0.01  # on the true back faces
    assert not registered["hollow"].any() and len(registered) <= len(features)


def test_hollow_openings_are_flagged_and_pushed_in(oracle_front):
    outdir, row, grid, depth, features, elements = oracle_front
    hollow = elements.assign(hollow=elements["element"] == elements["element"].iloc[0])
    registered, record, _ = register_facade(
        features,
        grid,
        depth,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(hollow_offset_m=0.3),
        hollow,
    )
    flagged = registered["hollow"] == 1
    assert flagged.any() and set(registered["instance"][flagged]) == {int(hollow["instance"].iloc[0])}
    assert [p["hollow"] for p in record["protrusions"] if p["element"]].count(True) == 1


def test_ledges_get_their_own_surface_and_the_wall_stays_flat(small_campaign):
    outdir, row, grid, depth, features, elements = oracle_view(small_campaign[0], "historic_side", "side", (10.0, 9.0))
    registered, record, origin = register_facade(
        features,
        grid,
        depth,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
        elements,
    )
    wall = (registered["class"] == ETRIMS.index("building")) & (registered["feature"] == 0)
    distance = true_distance(outdir, np.column_stack([registered[k][wall] for k in "xyz"]), origin.offset)
    assert record["raised_points"] > 100 and record["converged"]
    assert np.percentile(distance, 95) < 0.01 and distance.max() < 0.03  # bent towards the ledges, the wall was 7 cm off


def test_a_control_point_10_m_off_is_named(oracle_front):
    outdir, row, grid, depth, features, _ = oracle_front
    gcps = read_gcp_list(row["gcp"])
    wrong = gcps.controls("front.jpg")[1]
    points = tuple(
        GroundControlPoint(p.name, (p.geo[0] + 10.0, p.geo[1], p.geo[2]), p.pixel, p.image, p.role) if p == wrong else p
        for p in gcps.points
    )
    _, record, _ = register_facade(
        features,
        grid,
        depth,
        GcpList(gcps.crs, points),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
    )
    assert record["rejected_control_points"] == [wrong.name]


def test_the_papers_distorted_oblique_case_ends_not_converged(small_campaign):
    """Both sides of the modern building as one facade, with depth flattened onto one plane
    (what a network does with the oblique photo): the run ends and says it did not converge."""
    outdir, _ = small_campaign
    row = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade").loc["modern_front"]
    camera = PinholeCamera.from_dict(json.loads((outdir / "modern" / "oblique_camera.json").read_text())["camera"])
    front, side = (
        parse_corners(row["corners"]),
        parse_corners(pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str).set_index("facade").loc["modern_side", "corners"]),
    )
    rect = rectify_from_corners(np.array([front[0], side[1], side[2], front[3]]), None, 1024, sources={"oblique.jpg": np.eye(3)})
    grid = FacadeGrid.of(rect, 256, 256, camera.intrinsics, "oblique.jpg")
    depth = grid.resample_depth(np.load(oracle_depth_path(row["image"])))
    labels = grid.resample(np.array(Image.open(oracle_labels_path(row["image"]))), fill=0).astype(np.uint8)
    points = grid.back_project(depth)
    centre, axes = fit_plane(points[np.isfinite(depth)])
    rays = grid.rays()
    flat = np.where(np.isfinite(depth), (centre @ axes[2]) / (rays @ axes[2]), np.nan)
    cloud = labelled_cloud(grid.back_project(flat), labels, np.zeros(labels.shape, np.int32), ETRIMS)
    features, _ = identify_features(cloud, ETRIMS, (0.05, 0.05), FeatureSettings())
    _, record, _ = register_facade(
        features,
        grid,
        flat,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
    )
    assert record["converged"] is False and "covers only" in record["refinement"]["reason"] and record["survey_coverage"] < 0.5
    with pytest.raises(RuntimeError, match="did not converge"):
        register_facade(
            features,
            grid,
            flat,
            read_gcp_list(row["gcp"]),
            read_survey(row["survey"]),
            [row["image"]],
            parse_crs("EPSG:2100"),
            RegistrationSettings(on_no_convergence="fail"),
        )


def test_registration_figure(oracle_front, tmp_path):
    from facade3d.report import plot_registration

    outdir, row, grid, depth, features, _ = oracle_front
    _, record, _ = register_facade(
        features,
        grid,
        depth,
        read_gcp_list(row["gcp"]),
        read_survey(row["survey"]),
        [row["image"]],
        parse_crs("EPSG:2100"),
        RegistrationSettings(),
    )
    plot_registration(record, tmp_path / "r.png", "historic_front")
    assert Image.open(tmp_path / "r.png").size == (1000, 400)


def test_extent_disagreement_allows_the_survey_inset_and_names_the_edge():
    s, t = np.meshgrid(np.arange(0.5, 10.0, 1.0), np.arange(0.5, 7.0, 1.0))  # a 1 m survey grid, 0.5 m inside a 10 x 7 m wall
    survey = np.column_stack([s.ravel(), t.ravel()])
    model = np.random.default_rng(0).uniform([0, 0], [10, 7], (2000, 2))
    good = extent_disagreement(model, survey)
    assert good["spacing_m"] == pytest.approx(1.0) and good["disagreement_m"] < 0.05
    # the frame 1.6 m too low: the top stops 1.1 m short of the top survey row, the bottom reaches 2.1 m below the lowest (1 m spacing)
    low = extent_disagreement(model - [0.0, 1.6], survey)
    assert low["edges_m"]["top"] == pytest.approx(1.1, abs=0.05) and low["edges_m"]["bottom"] == pytest.approx(1.1, abs=0.05)
    assert low["edges_m"]["left"] == 0.0 and low["disagreement_m"] == pytest.approx(1.1, abs=0.05)
    assert np.isnan(extent_disagreement(model[:2], survey)["disagreement_m"])
