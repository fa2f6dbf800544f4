"""Relief: training views with exact relief, the wall plane from a rectification, tiled prediction, checkpoints."""

import numpy as np
import pytest
import torch

from facade3d.camera import PinholeCamera
from facade3d.checkpoint import save_checkpoint, ship_checkpoint
from facade3d.classes import CMP
from facade3d.depth.fcrn import FCRN, aligned_size
from facade3d.depth.network import KIND, TrainingSettings, load_fcrn, predict_depth, relief_loss, train_fcrn, training_datasets
from facade3d.depth.relief import camera_on_wall, depth_from_relief, predict_relief, scale_from_control_points, wall_plane
from facade3d.depth.relief_data import ReliefCrops, crop, load_relief_set
from facade3d.errors import InputError
from facade3d.grid import FacadeGrid
from facade3d.rectify import rectify_from_corners
from facade3d.synth import relief as synth_relief
from facade3d.synth.scene import build_scene
from facade3d.synth.training import random_spec

WIDTH_M, HEIGHT_M = 12.0, 8.0


def oblique_view():
    """A camera 15 m in front of a 12 x 8 m façade (world plane y = 0, outward -y), yawed and raised."""
    camera = PinholeCamera.look_at([2.0, -15.0, 3.0], [6.0, 0.0, 4.0], 800, 600, 700.0)
    world = np.array([[0, 0, HEIGHT_M], [WIDTH_M, 0, HEIGHT_M], [WIDTH_M, 0, 0], [0, 0, 0]], dtype=float)
    corners, _ = camera.project(world)
    rectification = rectify_from_corners(corners, (WIDTH_M, HEIGHT_M), sources={"p.jpg": np.eye(3)})
    return camera, FacadeGrid.of(rectification, 60, 40, camera.intrinsics, "p.jpg")


def test_wall_plane_is_the_facade_in_the_camera_frame():
    camera, grid = oblique_view()
    normal, corner = wall_plane(grid, (WIDTH_M, HEIGHT_M))
    np.testing.assert_allclose(corner, camera.to_camera([[0, 0, HEIGHT_M]])[0], atol=1e-6)
    np.testing.assert_allclose(normal, camera.rotation @ np.array([0.0, 1.0, 0.0]), atol=1e-6)  # into the wall


@pytest.mark.parametrize("relief", [0.0, 0.3, -0.5])
def test_depth_from_relief_puts_each_pixel_that_far_behind_the_wall(relief):
    camera, grid = oblique_view()
    depth = depth_from_relief(grid, np.full(grid.shape, relief), (WIDTH_M, HEIGHT_M))
    points = grid.back_project(depth).reshape(-1, 3) @ camera.rotation + camera.center  # camera -> world
    np.testing.assert_allclose(points[:, 1], relief, atol=1e-4)  # float32 depth
    if relief == 0:
        assert 0 < points[:, 0].min() and points[:, 0].max() < WIDTH_M and 0 < points[:, 2].min() and points[:, 2].max() < HEIGHT_M


def test_scale_from_control_points_tells_the_axes_apart():
    pixels = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 50.0], [80.0, 40.0]])
    ground = np.column_stack([pixels[:, 0] * 0.04, np.zeros(4), pixels[:, 1] * 0.05])
    np.testing.assert_allclose(scale_from_control_points(pixels, ground), (0.04, 0.05), rtol=1e-9)
    two = scale_from_control_points(pixels[:2], ground[:2])
    np.testing.assert_allclose(two, (0.04, 0.04))
    with pytest.raises(ValueError, match="needs 2"):
        scale_from_control_points(pixels[:1], ground[:1])


def test_predict_relief_covers_the_image_and_refuses_a_depth_model():
    torch.manual_seed(0)
    model = FCRN(18, signed=True).eval()
    model.predict.bias.data.fill_(-5.0)
    image = np.random.default_rng(0).integers(0, 255, (300, 500, 3), dtype=np.uint8)
    relief = predict_relief(model, image)
    assert relief.shape == (300, 500) and np.isfinite(relief).all() and relief.max() < 0  # signed: no ReLU
    assert predict_relief(model, image[:100, :90]).shape == (100, 90)
    with pytest.raises(ValueError, match="predicts depth"):
        predict_relief(FCRN(18).eval(), image)
    with pytest.raises(ValueError, match="predicts relief"):
        predict_depth(model, image)


class HalfBrightness(torch.nn.Module):
    """A stand-in relief network with FCRN's geometry: output pixel (i, j) is the mean red of input
    pixels 2i..2i+1, 2j..2j+1, the output 16 * ceil(n / 32) per side (past the input: zeros)."""

    signed = True
    view_slopes = False

    def __init__(self):
        super().__init__()
        self.unused = torch.nn.Parameter(torch.zeros(1))

    def forward(self, x):
        height, width = aligned_size(x.shape[2:])
        return torch.nn.functional.avg_pool2d(torch.nn.functional.pad(x[:, :1], (0, width - x.shape[3], 0, height - x.shape[2])), 2)


def test_predicted_relief_lines_up_with_the_facade_pixels():
    image = np.zeros((228, 500, 3), np.uint8)
    image[:, 280:] = 255  # an edge at column 280, inside the first tile and the second
    relief = predict_relief(HalfBrightness(), image)
    edge = np.flatnonzero(relief[100] > (relief[100].min() + relief[100].max()) / 2)[0]
    assert abs(edge - 280) <= 1, edge  # stretching a 160-pixel output over a 304-pixel tile puts it at 266


def test_a_relief_checkpoint_where_depth_is_needed_is_refused(tmp_path):
    model = FCRN(18, signed=True)
    save_checkpoint(tmp_path / "r.pt", KIND, model.config(), model.state_dict(), {}, target="relief")
    assert load_fcrn(tmp_path / "r.pt", relief=True)[0].signed
    with pytest.raises(InputError, match="a relief model, where a depth model"):
        load_fcrn(tmp_path / "r.pt", relief=False)
    depth = FCRN(18)
    save_checkpoint(tmp_path / "d.pt", KIND, depth.config(), depth.state_dict(), {}, target="relative")
    with pytest.raises(InputError, match="a relative model, where a relief model"):
        load_fcrn(tmp_path / "d.pt", relief=True)


def test_photo_facade_recesses_openings_and_puts_balconies_out():
    labels = np.full((120, 200), CMP.index("facade"), dtype=np.uint8)
    labels[:10] = CMP.index("background")
    labels[40:70, 20:50] = CMP.index("window")
    labels[40:70, 120:150] = CMP.index("window")
    labels[80:90, 100:180] = CMP.index("balcony")
    photo = np.full(labels.shape + (3,), 150, dtype=np.uint8)
    facade = synth_relief.photo_facade(photo, labels, CMP, np.random.default_rng(1))
    assert 0.08 <= facade.relief[50, 30] <= 0.62 and 0.08 <= facade.relief[50, 130] <= 0.62
    assert -1.42 <= facade.relief[85, 140] <= -0.78 and facade.relief[100, 10] == 0
    assert np.isnan(facade.relief[5, 5]) and facade.width_m == pytest.approx(200 * facade.width_m / 200)
    assert 0.9 <= 30 * facade.width_m / 200 <= 1.5  # windows 0.9-1.5 m wide
    frontal = np.array([facade.width_m / 2, facade.height_m / 2, 30.0])
    view = synth_relief.photo_view(facade, frontal, 0.04, synth_relief.draw_lighting(np.random.default_rng(2)), np.random.default_rng(3))
    rows, columns = view.relief.shape
    assert abs(rows / columns - facade.height_m / facade.width_m) < 0.02
    window_centre = view.relief[int(55 / 120 * rows), int(35 / 200 * columns)]
    assert window_centre == pytest.approx(facade.relief[55, 35], abs=0.03)
    assert np.isnan(view.relief[0, 0]) and np.nanmedian(view.relief) == pytest.approx(0.0, abs=1e-3)


def test_scene_view_relief_is_zero_on_the_wall_and_positive_in_openings():
    spec, _ = random_spec(np.random.default_rng([5, 5]))
    scene = build_scene("x", spec)
    wall = scene.walls["front"]
    rng = np.random.default_rng(0)
    view = synth_relief.scene_view(scene, synth_relief.draw_eye(rng, wall.width, wall.height), 0.1, rng)
    assert view.image.shape[:2] == view.relief.shape == (round(wall.height / 0.1), round(wall.width / 0.1))
    finite = view.relief[np.isfinite(view.relief)]
    assert np.mean(np.abs(finite) < 1e-3) > 0.5 and (finite > 0.1).any()


@pytest.fixture(scope="module")
def relief_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("relief")
    synth_relief.generate_relief_set(root, None, seed=3, synthetic=8, variety=0, generator=None, photo_views={}, processes=1)
    return root


def test_relief_set_parts_and_crops(relief_set):
    train, val = load_relief_set(relief_set, "train"), load_relief_set(relief_set, "val")
    assert len(train) + len(val) + len(load_relief_set(relief_set, "test")) == 8 and len(train) >= 5
    crops = ReliefCrops(train, augment=True, seed=1, size=(64, 80))
    image, relief = crops[0]  # the crop padded to the encoder's stride: each output pixel covers 2x2 input pixels
    assert image.shape == (3, 64, 96) and relief.shape == (1, 32, 48) and 0 <= image.min() and image.max() <= 1
    assert torch.isnan(relief[0, :, 40:]).all() and not torch.isnan(relief[0, :, :40]).all()
    again = ReliefCrops(train, augment=True, seed=1, size=(64, 80))[0]
    assert torch.equal(image, again[0])
    ramp = np.broadcast_to(np.arange(12, dtype=np.uint8)[None, :, None], (10, 12, 3)).copy()
    small_image, small_relief = crop(ramp, np.zeros((10, 12), np.float32), (25, 40), None)
    assert small_image.shape == (25, 40, 3) and np.isnan(small_relief[15, 25]) and small_relief[5, 5] == 0
    assert small_image[0, 12, 0] == 10 and small_image[0, 22, 0] == 0  # reflected, not black
    assert crop(np.full((1, 1, 3), 7, np.uint8), np.zeros((1, 1), np.float32), (4, 5), None)[0].min() == 7  # a single pixel too
    with pytest.raises(InputError, match="no relief training set"):
        load_relief_set(relief_set / "nothing", "train")


def test_cached_relief_crops_decode_each_view_once_and_cut_the_same_crops(relief_set, monkeypatch):
    views = load_relief_set(relief_set, "train")
    plain, cached = (ReliefCrops(views, augment=True, seed=1, size=(64, 80), cache=cache) for cache in (False, True))
    reads = []
    read = type(views).read
    monkeypatch.setattr(type(views), "read", lambda self, index: reads.append(index) or read(self, index))
    for epoch in range(3):
        plain.set_epoch(epoch), cached.set_epoch(epoch)
        for index in range(len(views)):
            a, b = plain[index], cached[index]
            assert torch.equal(a[0], b[0]) and torch.equal(a[1].isnan(), b[1].isnan()) and torch.equal(a[1].nan_to_num(), b[1].nan_to_num())
    assert sorted(reads) == sorted(list(range(len(views))) * 4)  # plain: every epoch; cached: the first only


def test_training_datasets_of_a_relief_set_crop_its_train_views_only(relief_set):
    settings = TrainingSettings(target="relief", seed=1, relief_crop=(64, 80))
    train, validation, record = training_datasets(relief_set, settings)
    views = load_relief_set(relief_set, "train")
    assert record == {"datasets": {"relief": {"train": views.sizes(), "val": load_relief_set(relief_set, "val").sizes()}}, "split_seed": 1}
    assert len(train) == len(views) and torch.equal(train[0][0], ReliefCrops(views, augment=True, seed=1, size=(64, 80))[0][0])
    assert len(validation) == len(load_relief_set(relief_set, "val"))


def test_training_on_relief_records_its_target_and_errors(relief_set, tmp_path):
    def part(name, augment):
        return ReliefCrops(load_relief_set(relief_set, name), augment, seed=1, size=(64, 80))

    settings = TrainingSettings(resnet_depth=18, target="relief", epochs=1, batch_size=2, seed=5, threads=2)
    history = train_fcrn(part("train", True), part("val", False), tmp_path / "r.pt", settings, {}, torch.device("cpu"))["history"]
    record = history[0]
    assert record["validation_relief_rmse_all"] >= 0 and record["validation_relief_rmse_off_wall_zero"] > 0.05
    model, payload = load_fcrn(tmp_path / "r.pt", relief=True)
    assert payload["target"] == "relief" and model.signed
    assert payload["training"]["selected_epoch"] == 1 and payload["training"]["selected_by"] == "validation off-wall relief RMSE"
    shipped = tmp_path / "depth-relief-v9.pt"
    ship_checkpoint(tmp_path / "r.pt", KIND, shipped, {"version": "depth-relief-v9"})
    model, payload = load_fcrn(shipped, relief=True)  # the shipped file keeps the target its loader checks
    assert payload["target"] == "relief" and payload["storage"] == "float16" and model.signed


def test_facade_size_from_the_sheet_else_the_control_points_else_refused():
    from pyproj import CRS

    from facade3d.depth.facade import facade_size_m
    from facade3d.gcp import GcpList, GroundControlPoint

    camera, grid = oblique_view()
    sized = grid.rectification
    assert facade_size_m(sized, grid, GcpList(CRS.from_epsg(2100), ()), ["p.jpg"])[0] == pytest.approx((WIDTH_M, HEIGHT_M))
    unsized = rectify_from_corners(sized.corners, None, sources={"p.jpg": np.eye(3)})
    bare = FacadeGrid.of(unsized, 60, 40, camera.intrinsics, "p.jpg")
    with pytest.raises(InputError, match="no metric scale.*width_m and height_m.*2 control points"):
        facade_size_m(unsized, bare, GcpList(CRS.from_epsg(2100), ()), ["p.jpg"])
    local = np.array([[1.0, 0, 7.0], [11.0, 0, 7.0], [2.0, 0, 1.0], [9.0, 0, 2.0]])
    pixels, _ = camera.project(local)
    origin = np.array([400000.0, 4200000.0, 0.0])  # campaign coordinates: local x east, z up (y = north)
    points = tuple(
        GroundControlPoint(f"c{i}", tuple(origin + [p[0], p[1], p[2]]), tuple(px), "p.jpg") for i, (p, px) in enumerate(zip(local, pixels))
    )
    size, source = facade_size_m(unsized, bare, GcpList(CRS.from_epsg(2100), points), ["p.jpg"])
    assert size == pytest.approx((WIDTH_M, HEIGHT_M), rel=2e-3) and source.startswith("control points")


def test_relief_loss_weighs_openings_as_much_as_the_wall():
    relief = torch.zeros(1, 1, 10, 10)
    relief[..., :1, :] = 0.4  # a tenth of the pixels recessed
    relief[..., -1, -1] = float("nan")
    flat = torch.zeros_like(relief)
    assert relief_loss(flat, relief).item() == pytest.approx(1.04 / 2)  # half the recess part (berHu 1.04), none of the wall
    assert relief_loss(torch.nan_to_num(relief), relief).item() == pytest.approx(0.0)
    assert relief_loss(flat, torch.full_like(relief, float("nan"))).item() == 0.0


def test_network_depth_of_a_relief_model_is_metric_on_the_wall_plane(tmp_path):
    from pyproj import CRS

    from facade3d.depth.facade import network_depth
    from facade3d.gcp import GcpList

    model = FCRN(18, signed=True)
    torch.nn.init.zeros_(model.predict.weight)
    torch.nn.init.constant_(model.predict.bias, 0.25)  # every pixel 25 cm behind the wall
    save_checkpoint(tmp_path / "r.pt", KIND, model.config(), model.state_dict(), {}, target="relief")
    camera, grid = oblique_view()
    image = np.full((200, 300, 3), 128, dtype=np.uint8)
    depth, info = network_depth(tmp_path / "r.pt", image, grid.rectification, grid, GcpList(CRS.from_epsg(2100), ()), ["p.jpg"])
    points = grid.back_project(depth).reshape(-1, 3) @ camera.rotation + camera.center
    np.testing.assert_allclose(points[:, 1], 0.25, atol=1e-3)
    assert info["target"] == "relief" and info["facade_size_m"] == [WIDTH_M, HEIGHT_M]


def test_camera_on_wall_places_the_photo_camera_in_front_of_the_facade():
    _, grid = oblique_view()  # camera at world (2, -15, 3): 2 m from the left edge, 3 m up, 15 m out
    np.testing.assert_allclose(camera_on_wall(grid, (WIDTH_M, HEIGHT_M)), [2.0, 3.0, 15.0], atol=1e-4)


def test_view_slopes_are_the_reveal_shift_per_metre_of_recess():
    eye = np.array([2.0, 3.0, 15.0])
    slopes = synth_relief.view_slopes((40, 60), (WIDTH_M, HEIGHT_M), eye)
    row, column = 10, 45
    s, t = (column + 0.5) * WIDTH_M / 60, HEIGHT_M - (row + 0.5) * HEIGHT_M / 40
    depth = 0.5  # the ray through wall point (s, t) meets the plane 0.5 m behind it this far right and down
    k = (eye[2] + depth) / eye[2]
    behind = eye + k * (np.array([s, t, 0.0]) - eye)
    np.testing.assert_allclose(depth * slopes[row, column], [behind[0] - s, t - behind[1]], atol=1e-6)
    with pytest.raises(ValueError, match="in front of the wall"):
        synth_relief.view_slopes((4, 6), (WIDTH_M, HEIGHT_M), [2.0, 3.0, -1.0])


def test_relief_crops_with_view_slopes_flip_them_as_a_mirrored_camera_would(relief_set):
    views = load_relief_set(relief_set, "train")
    plain = ReliefCrops(views, augment=False, size=(64, 80), view_slopes=True)
    image, _ = plain[0]
    assert image.shape == (5, 64, 96)
    np.testing.assert_allclose(image[3:, :, :80].permute(1, 2, 0).numpy(), views.slopes(0)[:64, :80], atol=1e-6)
    augmented = ReliefCrops(views, augment=True, seed=1, size=(64, 80), view_slopes=True)
    for index in range(len(views)):  # half of them flipped
        image, _ = augmented[index]
        right, down = image[3, 10, :60].numpy(), image[4, :50, 10].numpy()
        assert (np.diff(right) > 0).all() and (np.diff(down) > 0).all()  # rays fan out from the (mirrored) camera
    with pytest.raises(InputError, match="no width_m, height_m, eye_std"):
        type(views)(views.root, views.rows.drop(columns=["eye_std", "width_m", "height_m"])).slopes(0)


def test_a_view_slope_model_round_trips_and_refuses_to_run_without_its_camera(tmp_path):
    model = FCRN(18, signed=True, view_slopes=True)
    save_checkpoint(tmp_path / "r.pt", KIND, model.config(), model.state_dict(), {}, target="relief")
    loaded, _ = load_fcrn(tmp_path / "r.pt", relief=True)
    assert loaded.view_slopes and loaded.encoder.conv1.in_channels == 5
    image = np.full((100, 120, 3), 128, dtype=np.uint8)
    with pytest.raises(ValueError, match="view slopes"):
        predict_relief(loaded, image)
    slopes = synth_relief.view_slopes((100, 120), (4.8, 4.0), [2.0, 1.5, 10.0])
    assert predict_relief(loaded, image, slopes).shape == (100, 120)
    with pytest.raises(ValueError, match="view_slopes needs target relief"):
        train_fcrn([None], None, tmp_path / "x.pt", TrainingSettings(target="relative", view_slopes=True), {})


def test_training_with_view_slopes_records_them(relief_set, tmp_path):
    settings = TrainingSettings(
        resnet_depth=18, target="relief", epochs=1, batch_size=2, seed=5, threads=2, relief_crop=(64, 80), view_slopes=True
    )
    train, validation, record = training_datasets(relief_set, settings)
    train_fcrn(train, validation, tmp_path / "r.pt", settings, record, torch.device("cpu"))
    model, payload = load_fcrn(tmp_path / "r.pt", relief=True)
    assert model.view_slopes and payload["architecture"]["view_slopes"] and payload["training"]["settings"]["view_slopes"]


def test_network_depth_gives_a_view_slope_model_its_camera(tmp_path):
    from pyproj import CRS

    from facade3d.depth.facade import network_depth
    from facade3d.gcp import GcpList

    model = FCRN(18, signed=True, view_slopes=True)
    save_checkpoint(tmp_path / "r.pt", KIND, model.config(), model.state_dict(), {}, target="relief")
    _, grid = oblique_view()
    image = np.full((200, 300, 3), 128, dtype=np.uint8)
    _, info = network_depth(tmp_path / "r.pt", image, grid.rectification, grid, GcpList(CRS.from_epsg(2100), ()), ["p.jpg"])
    assert info["camera_on_facade_m"] == pytest.approx([2.0, 3.0, 15.0], abs=1e-3)


def test_some_photo_facades_draw_a_depth_per_opening():
    labels = np.full((120, 200), CMP.index("facade"), dtype=np.uint8)
    for left in (10, 60, 110, 160):
        labels[40:70, left : left + 30] = CMP.index("window")
    photo = np.full(labels.shape + (3,), 150, dtype=np.uint8)

    def spreads(**relief):
        """The spread of the four windows' depths on 40 façades."""
        out = []
        for seed in range(40):
            facade = synth_relief.photo_facade(photo, labels, CMP, np.random.default_rng(seed), max_size_m=(1e3, 1e3), **relief)
            out.append(np.ptp([facade.relief[55, left + 15] for left in (10, 60, 110, 160)]))
        return np.array(out)

    mixed = spreads(per_opening_share=0.5)
    assert 0.25 <= np.mean(mixed <= 0.2) <= 0.75 and mixed.max() > 0.25  # shared: one depth per façade, centimetres apart
    assert spreads().max() <= 0.2 + 1e-6
    deep = synth_relief.photo_facade(photo, labels, CMP, np.random.default_rng(0), max_size_m=(1e3, 1e3), recess_m={"window": (1.0, 1.1)})
    assert 0.98 <= deep.relief[55, 25] <= 1.12


def test_a_warm_start_from_an_image_only_model_starts_as_that_model(tmp_path):
    from facade3d.depth.network import warm_start

    torch.manual_seed(0)
    image_only = FCRN(18, signed=True).eval()
    save_checkpoint(tmp_path / "v1.pt", KIND, image_only.config(), image_only.state_dict(), {}, target="relief")
    model = FCRN(18, signed=True, view_slopes=True)
    warm_start(model, tmp_path / "v1.pt")
    inputs = torch.rand(1, 5, 64, 96)
    with torch.no_grad():
        np.testing.assert_allclose(model.eval()(inputs).numpy(), image_only(inputs[:, :3]).numpy(), atol=1e-5)  # slopes start unheard
    with pytest.raises(InputError, match="architecture mismatch: resnet_depth"):
        warm_start(FCRN(34, signed=True, view_slopes=True), tmp_path / "v1.pt")
    with_slopes = FCRN(18, signed=True, view_slopes=True)
    save_checkpoint(tmp_path / "v2.pt", KIND, with_slopes.config(), with_slopes.state_dict(), {}, target="relief")
    with pytest.raises(InputError, match="first convolution"):
        warm_start(FCRN(18, signed=True), tmp_path / "v2.pt")  # an image-only model cannot take a slope model's weights
