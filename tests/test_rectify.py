"""Rectification from corners, point mapping both ways, mosaics."""

import json

import numpy as np
import pandas as pd
import pytest

from facade3d.camera import PinholeCamera
from facade3d.exchange import read_rgb
from facade3d.rectify import Rectification, rectify_from_corners
from facade3d.rectify.homography import output_size
from facade3d.rectify.mosaic import stitch
from facade3d.rectify.view import rectify_view
from facade3d.samples import parse_corners
from facade3d.synth.campaign import view_camera
from facade3d.synth.render import Renderer
from facade3d.synth.scene import build_scene

CORNERS = np.array([[100.0, 50.0], [520.0, 80.0], [540.0, 400.0], [90.0, 430.0]])


def test_round_trip_through_the_homography():
    rect = rectify_from_corners(CORNERS, max_size=800, sources={"a.jpg": np.eye(3)})
    points = np.random.default_rng(0).uniform(0, 600, (50, 2))
    assert np.allclose(rect.to_original(rect.to_rectified(points)), points)
    assert np.allclose(rect.rectified_to_photo("a.jpg", rect.photo_to_rectified("a.jpg", points)), points)
    edges = rect.to_rectified(CORNERS)
    assert np.allclose(edges, [[-0.5, -0.5], [rect.width - 0.5, -0.5], [rect.width - 0.5, rect.height - 0.5], [-0.5, rect.height - 0.5]])
    with pytest.raises(ValueError, match="photo 'b.jpg' is not part of this view"):
        rect.photo_to_rectified("b.jpg", points)


def test_known_homography_is_recovered():
    """Corners made by a known homography give back that homography (up to the output's scaling)."""
    truth = np.array([[0.9, 0.05, -40.0], [-0.03, 1.1, -20.0], [1e-4, 2e-4, 1.0]])
    width, height = 400, 300
    quad = np.array([[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]])
    photo_corners = Rectification(truth, width, height, CORNERS, None).to_original(quad)
    recovered = rectify_from_corners(photo_corners, max_size=10**5)
    a, b = recovered.width / width, recovered.height / height
    scaling = np.array([[a, 0, 0.5 * a - 0.5], [0, b, 0.5 * b - 0.5], [0, 0, 1]])
    expected = scaling @ truth
    assert np.allclose(recovered.homography / recovered.homography[2, 2], expected / expected[2, 2], rtol=1e-6, atol=1e-8)


def test_resized_covers_the_same_rectangle():
    rect = rectify_from_corners(CORNERS, (14.0, 9.0), 1000)
    grid = rect.resized(256, 256)
    assert np.allclose(grid.to_rectified(CORNERS), [[-0.5, -0.5], [255.5, -0.5], [255.5, 255.5], [-0.5, 255.5]])
    assert grid.metres_per_pixel == pytest.approx((14.0 / 256, 9.0 / 256))


def test_output_size_with_and_without_real_size():
    width, height, mpp = output_size(CORNERS, None, 4096)
    assert (width, height) == (
        round((np.linalg.norm(CORNERS[1] - CORNERS[0]) + np.linalg.norm(CORNERS[2] - CORNERS[3])) / 2),
        round((np.linalg.norm(CORNERS[2] - CORNERS[1]) + np.linalg.norm(CORNERS[3] - CORNERS[0])) / 2),
    )
    assert mpp is None
    width, height, mpp = output_size(CORNERS, (14.0, 9.0), 700)
    assert max(width, height) <= 700
    assert mpp[0] == pytest.approx(mpp[1], rel=0.01) and mpp[0] == pytest.approx(14.0 / width)


def test_output_size_keeps_the_finer_resolution_of_the_two_directions():
    """With a real size the rectified image takes the pixels per metre of the better-resolved direction
    (the larger of the two), not the coarser: exact sizes, not only an upper bound."""
    corners = np.array([[0.0, 0.0], [700.0, 0.0], [700.0, 280.0], [0.0, 280.0]])  # 50 px/m along, 31.1 px/m up
    assert output_size(corners, (14.0, 9.0), 4096) == (700, 450, (0.02, 0.02))
    assert output_size(corners, (14.0, 9.0), 350) == (350, 225, (0.04, 0.04))


def test_true_corners_map_the_facade_to_the_output_rectangle(small_campaign, recipe):
    """Every point of the true facade rectangle lands where its metres say, within 1 px."""
    outdir, _ = small_campaign
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade")
    for facade_id, scene_name, view, wall_name in (
        ("historic_front", "historic", "front", "front"),
        ("modern_front", "modern", "oblique", "front"),
        ("modern_side", "modern", "oblique", "side"),
    ):
        camera = PinholeCamera.from_dict(json.loads((outdir / scene_name / f"{view}_camera.json").read_text())["camera"])
        wall = build_scene(scene_name, recipe["scenes"][scene_name]).walls[wall_name]
        rect = rectify_from_corners(parse_corners(sheet.loc[facade_id, "corners"]), (wall.width, wall.height), 4096)
        s, t = np.meshgrid(np.linspace(0, wall.width, 9), np.linspace(0, wall.height, 7))
        pixels, _ = camera.project(wall.point(s.ravel(), t.ravel()))
        expected = np.column_stack([s.ravel() / wall.width * rect.width - 0.5, (1 - t.ravel() / wall.height) * rect.height - 0.5])
        assert np.abs(rect.to_rectified(pixels) - expected).max() < 1.0, facade_id


def test_labels_warp_with_nearest_keeps_classes(small_campaign):
    outdir, _ = small_campaign
    from PIL import Image

    labels = np.array(Image.open(outdir / "historic" / "front_labels.png"))
    rect = rectify_from_corners(CORNERS * 0.7)
    warped = rect.warp(labels, nearest=True)
    assert set(np.unique(warped)) <= set(np.unique(labels)) | {0}


def test_rectify_view_rejects_corners_outside():
    image = np.zeros((100, 200, 3), np.uint8)
    with pytest.raises(ValueError, match=r"corner\(s\) 2 lie outside the 200x100 image"):
        rectify_view(image, np.array([[1, 1], [250, 1], [199, 99], [1, 99]]), size_m=None, max_size=100, sources={})


def test_mosaic_of_two_views_maps_the_facade_plane(recipe):
    """Two overlapping photos of the stone facade: points of the wall map between them within 1 px."""
    spec = recipe["scenes"]["historic"]
    scene = build_scene("historic", spec)
    renderer = Renderer(scene.mesh, scene.lighting, seed=3)
    wall = scene.walls["front"]
    left = view_camera(scene, {"wall": "front", "eye": [3.5, 1.6, 9.0], "target": [4.5, 4.0, 0.0], "hfov_deg": 60.0}, 640, 480)
    right = view_camera(scene, {"wall": "front", "eye": [9.5, 1.6, 9.0], "target": [9.5, 4.0, 0.0], "hfov_deg": 60.0}, 640, 480)
    photos = [renderer.render(c, noise_seed=i).photo for i, c in enumerate((left, right))]
    mosaic = stitch(photos, ["left.jpg", "right.jpg"])
    assert mosaic.image.shape[1] > 700 and min(mosaic.inliers) > 100
    s, t = np.meshgrid(np.linspace(6.0, 8.0, 5), np.linspace(1.0, 8.0, 5))
    points = wall.point(s.ravel(), t.ravel())
    in_left, in_right = left.project(points)[0], right.project(points)[0]
    via_left = Rectification(mosaic.homographies["left.jpg"], 1, 1, CORNERS, None).to_rectified(in_left)
    via_right = Rectification(mosaic.homographies["right.jpg"], 1, 1, CORNERS, None).to_rectified(in_right)
    assert np.abs(via_left - via_right).max() < 1.0
    assert np.allclose(mosaic.homographies["left.jpg"][:2, 2], mosaic.offset)


def test_mosaic_of_unrelated_photos_fails():
    rng = np.random.default_rng(0)
    flat = np.full((200, 300, 3), 128, np.uint8)
    noise = rng.integers(0, 255, (200, 300, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="cannot be stitched|too little to stitch|no consistent homography"):
        stitch([flat, noise], ["a.jpg", "b.jpg"])


def test_saved_rectification_loads_back(tmp_path):
    rect = rectify_from_corners(CORNERS, (14.0, 9.0), 1000, sources={"a.jpg": np.eye(3)})
    rect.save(tmp_path / "rectify.json")
    loaded = Rectification.load(tmp_path / "rectify.json")
    assert np.allclose(loaded.homography, rect.homography) and loaded.metres_per_pixel == rect.metres_per_pixel
    assert np.allclose(loaded.photo_to_rectified("a.jpg", CORNERS), rect.photo_to_rectified("a.jpg", CORNERS))


def test_read_rgb_names_the_file(tmp_path):
    (tmp_path / "x.jpg").write_text("not an image")
    with pytest.raises(ValueError, match="x.jpg: not a readable image"):
        read_rgb(tmp_path / "x.jpg")
