"""Depth datasets: the three layouts, their errors, the split, augmentation and the torch wrapper."""

import pickle

import cv2
import numpy as np
import pytest
import scipy.io
import torch
from PIL import Image

from facade3d.depth.datasets import (
    DepthAugment,
    DepthSample,
    TorchDepthDataset,
    load_make3d,
    load_nyu,
    load_synthetic,
    resize_depth_nearest,
    to_network,
)
from facade3d.depth.network import TrainingSettings, training_datasets
from facade3d.errors import InputError
from facade3d.splits import split
from facade3d.synth.training import generate_training_set


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    generate_training_set(root, count=3, width=96, height=72, seed=5)
    return root


def ramp_sample(height=120, width=160, name="ramp"):
    """Depth 5 + 0.01 x + 0.02 y metres; the red channel encodes the depth, (depth - 5) * 60."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    depth = 5 + 0.01 * x + 0.02 * y
    red = np.rint((depth - 5) * 60).astype(np.uint8)
    return DepthSample(np.stack([red, np.full_like(red, 128), np.full_like(red, 64)], axis=-1), depth, name)


def write_make3d(root, key, grid, photo_size=(40, 30)):
    (root / "Img").mkdir(parents=True, exist_ok=True)
    (root / "Depth").mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.full((photo_size[1], photo_size[0], 3), 100, np.uint8)).save(root / "Img" / f"img-{key}.jpg")
    scipy.io.savemat(root / "Depth" / f"depth_sph_corr-{key}.mat", {"Position3DGrid": grid})


def test_synthetic_layout(synthetic):
    dataset = load_synthetic(synthetic)
    assert len(dataset) == 3 and dataset.names == ["00000", "00001", "00002"]
    sample = dataset[1]
    assert sample.name == "00001" and sample.image.shape == (72, 96, 3) and sample.image.dtype == np.uint8
    assert sample.depth.dtype == np.float32 and np.array_equal(sample.depth, np.load(synthetic / "depth" / "00001.npy"), equal_nan=True)
    assert np.isnan(sample.depth).any() and np.nanmin(sample.depth) > 0
    assert [s.name for s in dataset.subset(["00002", "00000"])] == ["00002", "00000"]
    with pytest.raises(ValueError, match="no sample"):
        dataset.subset(["nope"])


def test_synthetic_layout_errors(synthetic, tmp_path):
    with pytest.raises(InputError, match="index.csv: index not found"):
        load_synthetic(tmp_path)
    (tmp_path / "index.csv").write_text("id,image\n0,a.png\n")
    with pytest.raises(InputError, match="missing column"):
        load_synthetic(tmp_path)
    (tmp_path / "index.csv").write_text("id,image,depth\n00000,images/00000.png,depth/00000.npy\n")
    with pytest.raises(InputError, match=r"index.csv, row 1: image file 'images/00000.png' does not exist"):
        load_synthetic(tmp_path)
    (tmp_path / "images").mkdir()
    (tmp_path / "depth").mkdir()
    (tmp_path / "images" / "00000.png").write_bytes((synthetic / "images" / "00000.png").read_bytes())
    np.save(tmp_path / "depth" / "00000.npy", np.ones((10, 10), np.float32))
    (tmp_path / "index.csv").write_text("id,image,depth\n7,images/00000.png,depth/00000.npy\n7,x.png,x.npy\n")
    with pytest.raises(InputError, match=r"index.csv, row 2: id '7' is empty or duplicates row 1"):
        load_synthetic(tmp_path)
    (tmp_path / "index.csv").write_text("id,image,depth\n00000,images/00000.png,depth/00000.npy\n")
    with pytest.raises(InputError, match=r"00000.npy: depth is 10x10 but the image 00000.png is 96x72"):
        load_synthetic(tmp_path)[0]
    (tmp_path / "images" / "00000.png").write_text("not a picture")
    with pytest.raises(InputError, match="00000.png: not a readable image"):
        load_synthetic(tmp_path)[0]


def test_make3d_layout(tmp_path):
    grid = np.zeros((11, 15, 4))
    grid[..., 3] = np.arange(11 * 15).reshape(11, 15) * 0.5  # 0 .. 82 m
    write_make3d(tmp_path, "a-1", grid)
    write_make3d(tmp_path, "b-2", grid + 0.25)
    dataset = load_make3d(tmp_path)
    assert dataset.names == ["a-1", "b-2"]
    sample = dataset[0]
    assert sample.image.shape == (30, 40, 3) and sample.depth.shape == (30, 40)
    expected = resize_depth_nearest(grid[..., 3].astype(np.float32), (30, 40))
    expected[(expected > 70) | (expected <= 0)] = np.nan
    assert np.array_equal(sample.depth, expected, equal_nan=True)
    assert np.nanmax(sample.depth) <= 70 and np.isnan(sample.depth[0, 0]) and np.isnan(sample.depth[-1, -1])
    assert sample.depth[15, 20] == grid[5, 7, 3]  # pixel centres map to the grid cell they fall in


def test_make3d_layout_errors(tmp_path):
    grid = np.ones((11, 15, 4))
    write_make3d(tmp_path, "a", grid)
    (tmp_path / "Depth" / "depth_sph_corr-a.mat").unlink()
    with pytest.raises(InputError, match=r"img-a.jpg: no depth file depth_sph_corr-a.mat"):
        load_make3d(tmp_path)
    scipy.io.savemat(tmp_path / "Depth" / "depth_sph_corr-a.mat", {"Depths": grid})
    scipy.io.savemat(tmp_path / "Depth" / "depth_sph_corr-z.mat", {"Position3DGrid": grid})
    with pytest.raises(InputError, match=r"depth_sph_corr-z.mat: no image img-z.jpg"):
        load_make3d(tmp_path)
    (tmp_path / "Depth" / "depth_sph_corr-z.mat").unlink()
    with pytest.raises(InputError, match=r"depth_sph_corr-a.mat: no Position3DGrid variable \(found: Depths\)"):
        load_make3d(tmp_path)[0]
    scipy.io.savemat(tmp_path / "Depth" / "depth_sph_corr-a.mat", {"Position3DGrid": grid[..., :3]})
    with pytest.raises(InputError, match=r"must be a numeric \(rows, columns, 4\) array"):
        load_make3d(tmp_path)[0]
    (tmp_path / "Depth" / "depth_sph_corr-a.mat").write_text("garbage")
    with pytest.raises(InputError, match="not a readable MATLAB file"):
        load_make3d(tmp_path)[0]
    with pytest.raises(InputError, match="folder not found"):
        load_make3d(tmp_path / "missing")


def test_nyu_layout(tmp_path):
    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    Image.fromarray(np.full((12, 16, 3), 50, np.uint8)).save(tmp_path / "rgb" / "0001.png")
    Image.fromarray(np.full((12, 16, 3), 90, np.uint8)).save(tmp_path / "rgb" / "0002.jpg")
    millimetres = np.arange(12 * 16, dtype=np.uint16).reshape(12, 16) * 300
    Image.fromarray(millimetres).save(tmp_path / "depth" / "0001.png")
    assert cv2.imwrite(str(tmp_path / "depth" / "0002.png"), millimetres)
    dataset = load_nyu(tmp_path)
    assert dataset.names == ["0001", "0002"]
    for sample in dataset:
        assert np.isnan(sample.depth[0, 0]) and sample.depth[0, 1] == pytest.approx(0.3)
        assert np.allclose(sample.depth.ravel()[1:], millimetres.ravel()[1:] / 1000.0)
    Image.fromarray(np.zeros((12, 16), np.uint8)).save(tmp_path / "depth" / "0002.png")
    with pytest.raises(InputError, match="0002.png: depth must be a single-channel 16-bit PNG, got mode L"):
        dataset[1]
    Image.fromarray(millimetres[:, :8]).save(tmp_path / "depth" / "0002.png")
    with pytest.raises(InputError, match="depth is 8x12 but the image 0002.jpg is 16x12"):
        dataset[1]
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "rgb" / "0003.jpg")
    with pytest.raises(InputError, match=r"0003.jpg: no depth file depth/0003.png"):
        load_nyu(tmp_path)
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "rgb" / "0003.png")
    with pytest.raises(InputError, match="same key '0003'"):
        load_nyu(tmp_path)


def test_split_is_fixed_disjoint_and_covering():
    names = [f"img{i:03d}" for i in range(100)]
    parts = split(names, seed=7)
    assert [len(parts[k]) for k in ("train", "val", "test")] == [80, 10, 10]
    assert sorted(sum(parts.values(), [])) == names
    assert split(names[::-1], seed=7) == parts
    assert split(names, seed=8) != parts
    grown = split(names + ["img100"], seed=7)
    moved = sum(name not in grown[k] for k in parts for name in parts[k])
    assert moved <= 3
    assert [len(v) for v in split(names[:10], 0).values()] == [8, 1, 1]
    assert [len(v) for v in split(names[:7], 0, (0.5, 0.5, 0.0)).values()] == [4, 3, 0]
    with pytest.raises(ValueError, match="unique"):
        split(["a", "a"], 0)
    with pytest.raises(ValueError, match="summing to 1"):
        split(names, 0, (0.8, 0.1))


def test_to_network_resizes_and_centre_crops():
    sample = ramp_sample(120, 160)
    image, depth = to_network(sample)
    assert image.shape == (3, 228, 304) and depth.shape == (1, 228, 304)
    assert image.dtype == np.float32 and depth.dtype == np.float32
    assert 0 <= image.min() and image.max() <= 1 and np.isfinite(depth).all()
    assert set(np.unique(depth)) <= set(np.unique(sample.depth))
    wide = DepthSample(sample.image[:, :150].copy(), sample.depth[:, :150].copy(), "wide")  # 150x120 -> 60x48 -> crop x 5..55
    image, depth = to_network(wide, (48, 50))
    expected = cv2.resize(wide.image, (60, 48), interpolation=cv2.INTER_AREA)[:, 5:55]
    assert np.allclose(image.transpose(1, 2, 0) * 255, expected, atol=1e-3)
    assert np.array_equal(depth[0], resize_depth_nearest(wide.depth, (48, 60))[:, 5:55])


def test_augment_moves_image_and_depth_together():
    """Scale, rotation, crop and flip act alike on both: the red channel still encodes depth * s."""
    sample = ramp_sample()
    augment = DepthAugment(size=(60, 80), scale_range=(1.25, 1.25), gain_range=(1.0, 1.0))
    flips = 0
    for seed in range(40):
        image, depth = augment(sample, np.random.default_rng(seed))
        assert image.shape == (3, 60, 80) and depth.shape == (1, 60, 80)
        valid = np.isfinite(depth[0])
        # away from the edges, where the image blends in black while nearest depth has no blending
        inner = cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        assert inner.mean() > 0.8
        # nearest depth is up to half a pixel off the bilinear image in x and y: 0.5 * (0.016 + 0.032) m * 1.25 * 60 = 1.8,
        # plus the 8-bit rounding of the image (0.5); measured at most 2.4
        assert np.abs(image[0][inner] * 255 - (depth[0][inner] * 1.25 - 5) * 60).max() < 3.0
        assert image[1][inner] == pytest.approx(128 / 255) and np.all(image[:, ~valid] <= 128 / 255 + 1e-6)
        flips += bool(np.nanmean(np.diff(depth[0], axis=1)) < 0)
    assert 10 <= flips <= 30


def test_augment_draws_within_its_ranges_and_repeats_with_the_seed():
    sample = DepthSample(np.full((48, 64, 3), 128, np.uint8), np.full((48, 64), 6.0, np.float32), "flat")
    augment = DepthAugment(size=(24, 32))
    scales, gains = [], []
    for seed in range(30):
        image, depth = augment(sample, np.random.default_rng(seed))
        values = depth[np.isfinite(depth)]
        assert np.ptp(values) == 0
        scales.append(6.0 / values[0])
        gains.append(image[:, 12, 16] / (128 / 255))
        again = augment(sample, np.random.default_rng(seed))
        assert np.array_equal(again[0], image) and np.array_equal(again[1], depth, equal_nan=True)
    assert 1.0 <= min(scales) and max(scales) <= 1.5 and np.ptp(scales) > 0.3
    assert 0.8 - 1e-3 <= np.min(gains) and np.max(gains) <= 1.2 + 1e-3 and np.ptp(gains) > 0.2
    with pytest.raises(ValueError, match="scale_range"):
        DepthAugment(scale_range=(1.5, 1.0))


def test_torch_dataset(synthetic):
    base = load_synthetic(synthetic)
    plain = TorchDepthDataset(base, target_size=(128, 160))
    image, depth = plain[0]
    assert image.dtype == torch.float32 and tuple(image.shape) == (3, 228, 304) and tuple(depth.shape) == (1, 128, 160)
    assert torch.isnan(depth).any() and torch.equal(image, plain[0][0])
    augmented = TorchDepthDataset(base, DepthAugment(), seed=3)
    first = [augmented[i] for i in range(len(base))]
    augmented.set_epoch(1)
    second = augmented[0]
    resumed = pickle.loads(pickle.dumps(TorchDepthDataset(base, DepthAugment(), seed=3)))
    assert all(torch.equal(resumed[i][0], first[i][0]) for i in range(len(base)))
    resumed.set_epoch(1)
    assert torch.equal(resumed[0][0], second[0]) and not torch.equal(second[0], first[0][0])
    assert torch.equal(augmented[-1][0], augmented[len(base) - 1][0])
    batch = next(iter(torch.utils.data.DataLoader(plain, batch_size=3)))
    assert tuple(batch[0].shape) == (3, 3, 228, 304) and tuple(batch[1].shape) == (3, 1, 128, 160)
    with pytest.raises(ValueError, match="differs from size"):
        TorchDepthDataset(base, DepthAugment(size=(100, 100)))


def test_training_datasets_split_the_synthetic_set_with_make3d_beside_it(synthetic, tmp_path):
    grid = np.zeros((11, 15, 4))
    grid[..., 3] = 5.0
    for key in ("a-1", "b-2", "c-3"):
        write_make3d(tmp_path / "make3d", key, grid)
    train, validation, record = training_datasets(synthetic, TrainingSettings(seed=9), rectified=False, make3d=str(tmp_path / "make3d"))
    assert record["split_seed"] == 9 and set(record["datasets"]) == {"synthetic", "make3d"}
    for layout, names in (("synthetic", ["00000", "00001", "00002"]), ("make3d", ["a-1", "b-2", "c-3"])):
        assert record["datasets"][layout] == {part: len(n) for part, n in split(names, 9).items()}
    assert len(train) == sum(r["train"] for r in record["datasets"].values()) and train.augment is not None
    assert len(validation) == sum(r["val"] for r in record["datasets"].values()) and validation.augment is None
