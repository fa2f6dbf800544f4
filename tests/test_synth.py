"""The synthetic campaign: exact geometry, labels, determinism, survey and control points."""

import json

import numpy as np
import pandas as pd
import pytest
from conftest import RECIPE, REPO, SMALL
from PIL import Image

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.gcp import read_gcp_list
from facade3d.samples import check_campaign, parse_corners, read_sample_sheet
from facade3d.survey import read_survey
from facade3d.synth.campaign import CampaignSettings, campaign_files, check_sheet_matches, generate_campaign, sample_sheet
from facade3d.synth.geometry import Opening
from facade3d.synth.scene import build_scene


def view_data(outdir, scene, view):
    camera = PinholeCamera.from_dict(json.loads((outdir / scene / f"{view}_camera.json").read_text())["camera"])
    depth = np.load(outdir / scene / f"{view}_depth.npy")
    labels = np.array(Image.open(outdir / scene / f"{view}_labels.png"))
    return camera, depth, labels


def test_writes_every_listed_file(small_campaign, recipe):
    outdir, manifest = small_campaign
    for name in campaign_files(recipe):
        assert (outdir / name).is_file(), name
    assert set(manifest["files"]) == set(campaign_files(recipe)) - {"manifest.json"}


def test_same_seed_same_bytes(small_campaign, tmp_path):
    outdir, manifest = small_campaign
    again = generate_campaign(RECIPE, tmp_path, SMALL)
    sheet = "samples.tsv"  # holds the output folder's path, which differs here
    assert {k: v for k, v in again["files"].items() if k != sheet} == {k: v for k, v in manifest["files"].items() if k != sheet}
    assert (tmp_path / sheet).read_text().replace(str(tmp_path), "OUT") == (outdir / sheet).read_text().replace(str(outdir), "OUT")


def test_other_seed_other_photos(small_campaign, tmp_path):
    _, manifest = small_campaign
    other = generate_campaign(RECIPE, tmp_path, CampaignSettings(width=SMALL.width, height=SMALL.height, seed=SMALL.seed + 1))
    assert other["files"]["historic/front.jpg"]["sha256"] != manifest["files"]["historic/front.jpg"]["sha256"]
    assert other["files"]["historic/mesh_true.ply"] == manifest["files"]["historic/mesh_true.ply"]


@pytest.mark.parametrize("scene, view, wall", [("historic", "front", "front"), ("historic", "side", "side")])
def test_recessed_opening_depth_is_wall_plus_recess(small_campaign, recipe, scene, view, wall):
    """Back-projected depth at pixels inside each recessed opening lies `recess` behind the wall plane, to 1 mm."""
    outdir, _ = small_campaign
    camera, depth, labels = view_data(outdir, scene, view)
    facade = build_scene(scene, recipe["scenes"][scene]).walls[wall]
    for opening in facade.openings:
        s = opening.s0 + opening.width * np.array([0.3, 0.5, 0.7])
        t = np.full(3, opening.t0 + opening.height * 0.4)
        pixels, _ = camera.project(facade.point(s, t, -opening.depth))
        u, v = np.rint(pixels).astype(int).T
        points = camera.back_project(np.column_stack([u, v]), depth[v, u])
        offsets = facade.to_facade(points)[:, 2]
        assert np.abs(offsets + opening.depth).max() < 1e-3, opening.name
        assert (labels[v, u] == ETRIMS.index(opening.kind)).all()
        wall_depth = facade.to_facade(camera.back_project(np.column_stack([u, v]), depth[v, u]))
        assert np.all(wall_depth[:, 2] < -opening.depth + 1e-3)


def test_frontal_wall_pixels_lie_on_wall(small_campaign, recipe):
    outdir, _ = small_campaign
    camera, depth, labels = view_data(outdir, "historic", "front")
    facade = build_scene("historic", recipe["scenes"]["historic"]).walls["front"]
    v, u = np.nonzero(labels == ETRIMS.index("building"))
    st = facade.to_facade(camera.back_project(np.column_stack([u, v]), depth[v, u]))
    on_front = (st[:, 0] > 0.2) & (st[:, 0] < facade.width - 0.2) & (np.abs(st[:, 2]) < 0.5)
    assert on_front.mean() > 0.8
    assert np.abs(st[on_front, 2]).max() < 1e-3


def test_sky_has_no_depth_and_classes_exist(small_campaign):
    outdir, _ = small_campaign
    seen = set()
    for scene, view in (("historic", "front"), ("historic", "side"), ("modern", "oblique")):
        _, depth, labels = view_data(outdir, scene, view)
        sky = labels == ETRIMS.index("sky")
        assert np.isnan(depth[sky]).all() and np.isfinite(depth[~sky]).all()
        assert depth.dtype == np.float32
        seen |= {ETRIMS.names[i] for i in np.unique(labels)}
    assert {"sky", "building", "window", "door", "vegetation", "car", "road", "pavement"} <= seen


def test_hollow_windows_show_the_interior(small_campaign, recipe):
    outdir, _ = small_campaign
    camera, depth, labels = view_data(outdir, "modern", "oblique")
    facade = build_scene("modern", recipe["scenes"]["modern"]).walls["front"]
    large = facade.openings[0]
    pixel, _ = camera.project(facade.point(large.s0 + large.width / 2, large.t0 + large.height / 2))
    u, v = np.rint(pixel[0]).astype(int)
    behind = facade.to_facade(camera.back_project(np.array([[u, v]]), depth[v, u : u + 1]))[0, 2]
    assert labels[v, u] == ETRIMS.index("window")
    assert behind < -2.0


def test_corners_are_the_projected_wall_rectangle(small_campaign, recipe):
    outdir, _ = small_campaign
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False)
    row = sheet.set_index("facade").loc["historic_front"]
    camera, _, _ = view_data(outdir, "historic", "front")
    facade = build_scene("historic", recipe["scenes"]["historic"]).walls["front"]
    expected, _ = camera.project(facade.corners())
    assert np.abs(parse_corners(row["corners"]) - expected).max() < 0.01


def test_generated_campaign_passes_the_input_checks(small_campaign):
    outdir, _ = small_campaign
    path = outdir / "samples.tsv"
    check_campaign(read_sample_sheet(path), path, "EPSG:2100")


def test_survey_noise_and_codes(small_campaign, recipe):
    outdir, _ = small_campaign
    survey = read_survey(outdir / "historic" / "survey.csv")
    scene = build_scene("historic", recipe["scenes"]["historic"])
    assert {"wall", "opening", "ledge", "gcp"} <= set(survey["code"])
    assert survey["E"].between(501900, 502100).all() and survey["N"].between(3930900, 3931100).all()
    wall = survey[survey["code"].isin(["wall", "gcp"])]
    local = scene.origin.to_local(wall[["E", "N", "H"]].to_numpy())
    distance = np.min([np.abs(f.to_facade(local)[:, 2]) for f in (scene.walls["front"], scene.walls["side"])], axis=0)
    assert 0.002 < np.sqrt(np.mean(distance**2)) < 0.008
    ledges = survey[survey["code"] == "ledge"]
    offset = scene.walls["side"].to_facade(scene.origin.to_local(ledges[["E", "N", "H"]].to_numpy()))[:, 2]
    assert np.mean(offset) == pytest.approx(0.07, abs=0.005)


def test_gcps_per_facade_with_check_points(small_campaign):
    outdir, _ = small_campaign
    gcps = read_gcp_list(outdir / "modern" / "gcp_list.txt")
    assert gcps.crs.to_epsg() == 2100
    points = gcps.for_image("oblique.jpg")
    assert 12 <= len(points) <= 16
    assert len(gcps.checks("oblique.jpg")) >= 2
    survey = read_survey(outdir / "modern" / "survey.csv").set_index("id")
    for p in points:
        assert survey.loc[p.name, "code"] == "gcp"
        assert np.allclose(survey.loc[p.name, ["E", "N", "H"]].to_numpy(float), p.geo, atol=1e-4)
        assert 0 <= p.pixel[0] < SMALL.width and 0 <= p.pixel[1] < SMALL.height


def test_ground_truth_protrusions(small_campaign):
    outdir, _ = small_campaign
    truth = pd.read_csv(outdir / "ground_truth.csv").set_index(["facade", "element"])
    assert truth.loc[("historic_side", "door"), "protrusion_m"] == pytest.approx(1.75)
    assert truth.loc[("historic_front", "window_left_bottom"), "protrusion_m"] == pytest.approx(0.52)
    assert truth.loc[("historic_side", "ledge_left"), "protrusion_m"] == pytest.approx(-0.07)
    assert np.isnan(truth.loc[("modern_front", "window_large"), "protrusion_m"])
    recesses = truth[(truth["class"] == "window") & ~truth["hollow"]]["protrusion_m"]
    assert recesses.between(0.45, 0.65).all()


def test_config_sheet_is_the_generated_demo_sheet(recipe):
    """config/samples.tsv holds what the generator makes at the default settings."""
    configured = pd.read_csv(REPO / "config" / "samples.tsv", sep="\t", dtype=str, keep_default_na=False)
    generated = sample_sheet(recipe, "results/campaign", CampaignSettings())
    check_sheet_matches(configured, generated, "config/samples.tsv")
    assert list(configured["facade"]) == list(generated["facade"])


def test_sheet_mismatch_is_reported(recipe):
    generated = sample_sheet(recipe, "results/campaign", CampaignSettings())
    smaller = sample_sheet(recipe, "results/campaign", CampaignSettings(width=1024, height=768))
    with pytest.raises(ValueError, match="copy results/campaign/samples.tsv"):
        check_sheet_matches(smaller, generated, "config/samples.tsv")


def test_opening_validation():
    with pytest.raises(ValueError, match="kind must be window or door"):
        Opening("x", "gate", 0, 0, 1, 1, 0.1)
    with pytest.raises(ValueError, match="height >= width/2"):
        Opening("x", "window", 0, 0, 2, 0.5, 0.1, arch=True)
