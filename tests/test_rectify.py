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


# In-memory checks of every part of homography.py (the mutation run's survivors were in these).
SOURCE = np.array([[1.02, 0.01, 30.0], [-0.02, 0.98, -12.0], [1e-5, -2e-5, 1.0]])  # a photo -> mosaic homography


def test_photo_pixels_pass_through_their_source_homography():
    rect = rectify_from_corners(CORNERS, (14.0, 9.0), 1000, sources={"a.jpg": np.eye(3), "b.jpg": SOURCE})
    points = np.array([[10.0, 20.0], [300.0, 200.0], [550.0, 410.0]])
    in_mosaic = (np.column_stack([points, np.ones(3)]) @ SOURCE.T)[:, :2] / (np.column_stack([points, np.ones(3)]) @ SOURCE.T)[:, 2:]
    assert np.allclose(rect.photo_to_rectified("b.jpg", points), rect.to_rectified(in_mosaic), atol=1e-9)
    assert np.allclose(rect.rectified_to_photo("b.jpg", rect.to_rectified(in_mosaic)), points, atol=1e-9)
    assert np.allclose(rect.to_original(rect.to_rectified(in_mosaic)), in_mosaic, atol=1e-9)
    assert np.allclose(rect.inverse @ rect.homography, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match=r"^photo 'c.jpg' is not part of this view; photos: a.jpg, b.jpg$"):
        rect.rectified_to_photo("c.jpg", points)
    with pytest.raises(ValueError, match=r"^photo 'a.jpg' is not part of this view; photos: none$"):
        rectify_from_corners(CORNERS).photo_to_rectified("a.jpg", points)
    with pytest.raises(ValueError, match=r"^points must be \(n, 2\), got \(3,\)$"):
        rect.to_rectified(np.zeros(3))
    with pytest.raises(ValueError, match=r"^points must be \(n, 2\), got \(2, 3\)$"):
        rect.to_rectified(np.zeros((2, 3)))


def test_warp_bilinear_nearest_and_fill():
    image = np.array([[0.0, 10.0, 20.0, 30.0], [40.0, 50.0, 60.0, 70.0]], np.float32)
    half = Rectification(np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 3, 2, CORNERS, None)  # half a pixel right
    assert half.warp(image).shape == (2, 3)
    assert np.allclose(half.warp(image)[:, 1:], [[5.0, 15.0], [45.0, 55.0]])  # bilinear: the mean of the two
    assert set(np.unique(half.warp(image, nearest=True))) <= set(image.ravel())  # nearest: a value of the image
    away = Rectification(np.array([[1.0, 0.0, 50.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 3, 2, CORNERS, None)
    assert np.array_equal(away.warp(image, fill=7), np.full((2, 3), 7.0)) and np.array_equal(away.warp(image), np.zeros((2, 3)))
    labels = np.array([[1, 9], [9, 1]], np.uint8)
    assert np.array_equal(Rectification(np.eye(3), 2, 2, CORNERS, None).warp(labels, nearest=True), labels)


def test_resized_maps_every_point_keeps_the_fields_and_refuses_an_empty_grid():
    rect = rectify_from_corners(CORNERS, (14.0, 9.0), 1000, "auto", 0.8, {"k": 1}, {"a.jpg": SOURCE})
    grid = rect.resized(200, 50)
    points = np.random.default_rng(1).uniform(0, 500, (20, 2))
    a, b = 200 / rect.width, 50 / rect.height
    expected = (rect.to_rectified(points) + 0.5) * [a, b] - 0.5  # pixel edges scale, centres sit on integers
    assert np.allclose(grid.to_rectified(points), expected, atol=1e-9)
    assert (grid.width, grid.height, grid.method, grid.confidence, grid.details) == (200, 50, "auto", 0.8, {"k": 1})
    assert grid.sources is rect.sources and grid.corners is rect.corners
    assert grid.metres_per_pixel == pytest.approx((rect.metres_per_pixel[0] / a, rect.metres_per_pixel[1] / b), rel=1e-12)
    assert rectify_from_corners(CORNERS).resized(64, 32).metres_per_pixel is None
    assert rect.resized(1, 1).width == 1
    for width, height in ((0, 5), (5, 0)):
        with pytest.raises(ValueError, match=rf"^grid size must be positive, got {width}x{height}$"):
            rect.resized(width, height)


def test_as_dict_and_load_keep_every_field(tmp_path):
    rect = rectify_from_corners(CORNERS, (14.0, 9.0), 1000, "auto", 0.8, {"k": 1}, {"a.jpg": np.eye(3), "b.jpg": SOURCE})
    data = rect.as_dict()
    assert list(data) == [
        "method",
        "confidence",
        "corners",
        "homography",
        "homography_inverse",
        "width",
        "height",
        "metres_per_pixel",
        "pixel_convention",
        "details",
        "sources",
    ]
    assert data["method"] == "auto" and data["confidence"] == 0.8 and data["corners"] == CORNERS.tolist()
    assert data["homography"] == rect.homography.tolist() and np.allclose(data["homography_inverse"], np.linalg.inv(rect.homography))
    assert (data["width"], data["height"]) == (rect.width, rect.height) and data["metres_per_pixel"] == list(rect.metres_per_pixel)
    assert data["pixel_convention"] == "pixel centres on integers; facade corners map to (-0.5, -0.5) and (W - 0.5, H - 0.5)"
    assert data["details"] == {"k": 1} and data["sources"] == {"a.jpg": np.eye(3).tolist(), "b.jpg": SOURCE.tolist()}
    plain = rectify_from_corners(CORNERS).as_dict()
    assert plain["metres_per_pixel"] is None and plain["details"] == {} and plain["sources"] == {}
    rect.save(tmp_path / "r.json")
    loaded = Rectification.load(tmp_path / "r.json")
    assert np.array_equal(loaded.homography, rect.homography) and np.array_equal(loaded.corners, CORNERS)
    assert (loaded.width, loaded.height, loaded.method, loaded.confidence, loaded.details) == (
        rect.width,
        rect.height,
        "auto",
        0.8,
        {"k": 1},
    )
    assert type(loaded.width) is int and type(loaded.confidence) is float and type(loaded.metres_per_pixel) is tuple
    assert loaded.metres_per_pixel == rect.metres_per_pixel and set(loaded.sources) == {"a.jpg", "b.jpg"}
    assert np.array_equal(loaded.sources["b.jpg"], SOURCE) and isinstance(loaded.sources["b.jpg"], np.ndarray)
    old = {k: v for k, v in plain.items() if k not in ("details", "sources")}  # written before they existed
    old.update(width="320", confidence="1")
    (tmp_path / "old.json").write_text(json.dumps(old))
    loaded = Rectification.load(tmp_path / "old.json")
    assert loaded.details == {} and loaded.sources == {} and loaded.metres_per_pixel is None and loaded.width == 320
    assert type(loaded.confidence) is float and type(loaded.height) is int


def test_output_size_limits_and_rounding():
    corners = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 400.0], [0.0, 400.0]])
    assert output_size(corners, None, 500) == (500, 200, None)  # the longer side to max_size
    assert output_size(corners, None, 2000) == (1000, 400, None)  # never enlarged
    assert output_size(corners * [1, 0.001], None, 2000) == (1000, 1, None)  # at least one pixel
    assert output_size(corners * [0.0001, 1], None, 2000) == (1, 400, None)
    assert output_size(corners, (20.0, 5.0), 4000) == (1600, 400, (0.0125, 0.0125))  # 80 px/m, the finer of 50 and 80
    assert output_size(corners, (20.0, 5.0), 800) == (800, 200, (0.025, 0.025))
    assert output_size(corners, (0.5, 2000.0), 4000)[:2] == (1, 4000) and output_size(corners, (2000.0, 0.5), 4000)[:2] == (4000, 1)
    trapezoid = np.array([[0.0, 0.0], [600.0, 0.0], [500.0, 300.0], [100.0, 300.0]])  # top 600, bottom 400: width 500
    assert output_size(trapezoid, None, 4000)[:2] == (500, round(np.hypot(100, 300)))


def test_rectify_from_corners_checks_its_input_and_keeps_its_fields():
    text = ";".join(f"{x:g},{y:g}" for x, y in CORNERS)
    assert np.array_equal(rectify_from_corners(text).corners, CORNERS)
    with pytest.raises(ValueError, match=r"^no corners given$"):
        rectify_from_corners("")
    with pytest.raises(ValueError, match=r"^corners must be \(4, 2\), got \(3, 2\)$"):
        rectify_from_corners(CORNERS[:3])
    with pytest.raises(ValueError, match=r"^max_size must be >= 2, got 1$"):
        rectify_from_corners(CORNERS, max_size=1)
    assert max(rectify_from_corners(CORNERS, max_size=2).width, rectify_from_corners(CORNERS, max_size=2).height) == 2
    with pytest.raises(ValueError, match=r"^corners \[\[0\.0, 0\.0\], \[100\.0, 0\.0\].* do not define a homography$"):
        rectify_from_corners(np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0], [300.0, 0.0]]))  # on one line
    sources = {"a.jpg": np.eye(3)}
    rect = rectify_from_corners(CORNERS.astype(int), None, 300, "auto", 0.5, {"k": 2}, sources)
    assert rect.corners.dtype == np.float64 and (rect.method, rect.confidence, rect.details) == ("auto", 0.5, {"k": 2})
    assert rect.sources == sources and rect.sources is not sources and max(rect.width, rect.height) == 300
    assert rectify_from_corners(CORNERS).sources == {} and rectify_from_corners(CORNERS).method == "corners"
    assert rectify_from_corners(CORNERS).confidence == 1.0 and rectify_from_corners(CORNERS).details is None
    assert max(rectify_from_corners(CORNERS * 5).width, rectify_from_corners(CORNERS * 5).height) == 2048


def test_a_rectification_written_in_utf8_loads_whatever_the_locale(tmp_path, ascii_locale):
    data = rectify_from_corners(CORNERS, sources={"πρόσοψη.jpg": np.eye(3)}).as_dict()
    (tmp_path / "r.json").write_bytes(json.dumps(data, ensure_ascii=False).encode("utf-8"))  # by hand, not by save()
    assert set(Rectification.load(tmp_path / "r.json").sources) == {"πρόσοψη.jpg"}
