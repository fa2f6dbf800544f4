"""Depth training data: the synthetic set, Make3D and NYU-style folders; split and augmentation.

A :class:`DepthDataset` is a list of (name, image file, depth file) records and
a reader for its layout; samples are read only when indexed. Every reader
returns a :class:`DepthSample` with depth in metres and NaN where it is unknown.

Layouts (``root`` is the folder given to the loader):

- synthetic (:mod:`facade3d.synth.training`): ``index.csv`` with columns id, image, depth
  (paths relative to ``root``); depth ``.npy`` float metres along the optical axis, NaN = sky.
- Make3D: ``root/**/img-<key>.jpg`` with ``root/**/depth_sph_corr-<key>.mat``; depth is
  ``Position3DGrid(:,:,4)``, the laser range in metres (Make3D's column 3 is the
  projective depth; benchmarks, Laina et al. among them, use column 4). The grid is
  far coarser than the photo (55x305 for 2272x1704 photos) and is stretched to the photo
  size with nearest-neighbour sampling, which invents no depths across occlusion edges.
  Ranges over 70 m are unreliable (the scanner saturates at ~81 m) and become NaN.
- NYU-style: ``root/rgb/<stem>.png|.jpg|.jpeg`` with ``root/depth/<stem>.png``, 16-bit millimetres,
  0 = no measurement.

Network input (:func:`to_network`, :class:`DepthAugment`): image ``(3, h, w)`` float32 in
[0, 1], depth ``(1, h, w)`` float32 metres with NaN invalid; default size 228x304
(height x width), the FCRN input of :mod:`.fcrn`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
import scipy.io
import torch
from PIL import Image

from ..errors import InputError
from ..exchange import read_rgb, read_training_index

log = logging.getLogger(__name__)

NETWORK_SIZE = (228, 304)
MAKE3D_MAX_DEPTH_M = 70.0
NYU_DEPTH_SCALE = 1000.0  # stored units per metre (millimetres)


@dataclass(frozen=True)
class DepthSample:
    """image : (h, w, 3) uint8 RGB; depth : (h, w) float32 metres, NaN where unknown; name : unique in its dataset."""

    image: np.ndarray
    depth: np.ndarray
    name: str

    def __post_init__(self) -> None:
        if self.image.dtype != np.uint8 or self.image.ndim != 3 or self.image.shape[2] != 3:
            raise ValueError(f"sample {self.name}: image must be (h, w, 3) uint8, got {self.image.dtype} {self.image.shape}")
        if self.depth.dtype != np.float32 or self.depth.shape != self.image.shape[:2]:
            raise ValueError(f"sample {self.name}: depth must be float32 {self.image.shape[:2]}, got {self.depth.dtype} {self.depth.shape}")


@dataclass(frozen=True)
class DepthRecord:
    """Where one sample's files are."""

    name: str
    image: Path
    depth: Path
    corners: str = ""


class DepthDataset:
    """Records of one layout and the function that reads one record; ``dataset[i]`` is a :class:`DepthSample`.

    The reader must be a module-level function so that DataLoader workers can pickle the dataset.
    """

    def __init__(self, records: Iterable[DepthRecord], reader: Callable[[DepthRecord], DepthSample], layout: str) -> None:
        self.records = tuple(records)
        self.reader = reader
        self.layout = layout
        names = [record.name for record in self.records]
        if len(set(names)) != len(names):
            duplicates = sorted({name for name in names if names.count(name) > 1})
            raise ValueError(f"{layout} dataset: duplicate sample names {duplicates[:5]}")
        self._positions = {name: i for i, name in enumerate(names)}

    @property
    def names(self) -> list[str]:
        return [record.name for record in self.records]

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> DepthSample:
        return self.reader(self.records[index])

    def subset(self, names: Iterable[str]) -> DepthDataset:
        """The records with these names, in the order given (e.g. one list of :func:`split`)."""
        names = list(names)
        unknown = [name for name in names if name not in self._positions]
        if unknown:
            raise ValueError(f"{self.layout} dataset has no sample(s) {unknown[:5]}")
        return DepthDataset([self.records[self._positions[name]] for name in names], self.reader, self.layout)

    def __repr__(self) -> str:
        return f"DepthDataset({self.layout}, {len(self)} samples)"


class ConcatDepth:
    """Several :class:`DepthDataset` s (of different layouts) read as one."""

    def __init__(self, parts: Sequence[DepthDataset]) -> None:
        self.parts = tuple(parts)
        self.layout = "+".join(p.layout for p in self.parts)
        self._ends = np.cumsum([len(p) for p in self.parts])

    def __len__(self) -> int:
        return int(self._ends[-1]) if len(self._ends) else 0

    def __getitem__(self, index: int) -> DepthSample:
        index = range(len(self))[index]
        part = int(np.searchsorted(self._ends, index, side="right"))
        return self.parts[part][index - (int(self._ends[part - 1]) if part else 0)]


def load_synthetic(root: str | PathLike[str], rectified: bool = False) -> DepthDataset:
    """The training set of :func:`facade3d.synth.training.generate_training_set` under ``root``.

    ``rectified``: each sample is warped to its wall rectangle (the index's
    ``corners``), as the workflow's rectified views are; samples whose wall is not
    wholly in the picture are left out.
    """
    root = Path(root)
    _, rows = read_training_index(root, ("image", "depth"))
    records = []
    for row in rows:
        if rectified and not row.get("corners"):
            continue
        records.append(DepthRecord(row["id"], root / row["image"], root / row["depth"], row.get("corners", "")))
    log.info("synthetic depth set %s: %d samples%s", root, len(records), " (rectified)" if rectified else "")
    if rectified:
        return DepthDataset(records, read_synthetic_rectified, "synthetic-rectified")
    return DepthDataset(records, read_synthetic, "synthetic")


def load_make3d(root: str | PathLike[str]) -> DepthDataset:
    """Make3D photos and laser depth under ``root`` (any sub-folders), paired by the key after the prefix."""
    root = _existing_folder(root)
    images = _by_key(root.rglob("img-*.jpg"), "img-")
    depths = _by_key(root.rglob("depth_sph_corr-*.mat"), "depth_sph_corr-")
    _check_pairs(root, images, depths, "depth_sph_corr-{}.mat", "img-{}.jpg")
    records = [DepthRecord(key, images[key], depths[key]) for key in sorted(images)]
    log.info("Make3D %s: %d samples", root, len(records))
    return DepthDataset(records, read_make3d, "make3d")


def load_nyu(root: str | PathLike[str]) -> DepthDataset:
    """NYU-style ``rgb/`` and ``depth/`` folders under ``root``, paired by file stem."""
    root = _existing_folder(root)
    for sub in ("rgb", "depth"):
        if not (root / sub).is_dir():
            raise InputError(root / sub, "folder not found")
    images = _by_key((p for p in (root / "rgb").iterdir() if p.suffix.lower() in (".png", ".jpg", ".jpeg")), "")
    depths = _by_key((p for p in (root / "depth").iterdir() if p.suffix.lower() == ".png"), "")
    _check_pairs(root, images, depths, "depth/{}.png", "rgb/{}.png|.jpg")
    records = [DepthRecord(key, images[key], depths[key]) for key in sorted(images)]
    log.info("NYU-style set %s: %d samples", root, len(records))
    return DepthDataset(records, read_nyu, "nyu")


def read_synthetic(record: DepthRecord) -> DepthSample:
    """Reader of the synthetic layout: ``.npy`` depth in metres, the photo's size."""
    image = _read_image(record.image)
    try:
        depth = np.load(record.depth, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(record.depth, f"not a readable .npy file ({exc})") from None
    if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
        raise InputError(record.depth, f"depth must be a 2-D float array, got {depth.dtype} {depth.shape}")
    _check_size(record.depth, depth.shape, image.shape[:2], record.image)
    return DepthSample(image, _valid_depth(depth), record.name)


def read_synthetic_rectified(record: DepthRecord) -> DepthSample:
    """A synthetic sample warped onto its wall rectangle (depth stays z along the photo's axis)."""
    from ..rectify import rectify_from_corners

    sample = read_synthetic(record)
    rect = rectify_from_corners(record.corners, max_size=max(sample.image.shape[:2]))
    return DepthSample(rect.warp(sample.image), rect.warp(sample.depth, nearest=True, fill=np.nan), record.name)


def read_make3d(record: DepthRecord) -> DepthSample:
    """Reader of Make3D: ``Position3DGrid(:,:,4)`` stretched to the photo (nearest), > 70 m -> NaN."""
    image = _read_image(record.image)
    try:
        mat = scipy.io.loadmat(record.depth)
    except (OSError, ValueError, NotImplementedError, scipy.io.matlab.MatReadError) as exc:
        raise InputError(record.depth, f"not a readable MATLAB file ({exc})") from None
    grid = mat.get("Position3DGrid")
    if grid is None:
        raise InputError(
            record.depth, f"no Position3DGrid variable (found: {', '.join(k for k in mat if not k.startswith('__')) or 'none'})"
        )
    if grid.ndim != 3 or grid.shape[2] != 4 or not np.issubdtype(grid.dtype, np.number):
        raise InputError(record.depth, f"Position3DGrid must be a numeric (rows, columns, 4) array, got {grid.dtype} {grid.shape}")
    depth = _valid_depth(grid[:, :, 3])
    depth[depth > MAKE3D_MAX_DEPTH_M] = np.nan
    return DepthSample(image, resize_depth_nearest(depth, image.shape[:2]), record.name)


def read_nyu(record: DepthRecord) -> DepthSample:
    """Reader of NYU-style folders: 16-bit PNG millimetres, 0 -> NaN."""
    image = _read_image(record.image)
    try:
        with Image.open(record.depth) as png:
            mode = png.mode
            raw = np.array(png)
    except (OSError, ValueError) as exc:
        raise InputError(record.depth, f"not a readable PNG ({exc})") from None
    if mode not in ("I;16", "I;16B", "I;16L", "I") or raw.ndim != 2:
        raise InputError(record.depth, f"depth must be a single-channel 16-bit PNG, got mode {mode}")
    _check_size(record.depth, raw.shape, image.shape[:2], record.image)
    depth = raw.astype(np.float32) / NYU_DEPTH_SCALE
    depth[raw <= 0] = np.nan
    return DepthSample(image, depth, record.name)


def resize_depth_nearest(depth: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Depth (H, W) -> (h, w) = ``size`` by nearest neighbour on pixel centres (NaN-safe, no mixing)."""
    depth = np.asarray(depth)
    height, width = depth.shape
    rows = np.minimum(((np.arange(size[0]) + 0.5) * height / size[0]).astype(int), height - 1)
    columns = np.minimum(((np.arange(size[1]) + 0.5) * width / size[1]).astype(int), width - 1)
    return depth[np.ix_(rows, columns)]


def to_network(sample: DepthSample, size: tuple[int, int] = NETWORK_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """Image (3, h, w) float32 in [0, 1] and depth (1, h, w) float32 metres (NaN invalid), no augmentation.

    The sample is resized, keeping its aspect ratio, to just cover ``size``
    (height, width) and centre-cropped; depth values are unchanged.
    """
    resized_h, resized_w = _cover(sample.depth.shape, size, 1.0)
    offset = ((resized_w - size[1]) // 2, (resized_h - size[0]) // 2)
    image, depth = _warp(sample, size, 1.0, 0.0, offset)
    return _output(image.astype(np.float32) / 255.0, depth)


@dataclass(frozen=True)
class DepthAugment:
    """Joint random augmentation of image and depth (Eigen et al. 2014, Laina et al. 2016).

    In this order, all drawn from the generator given to each call:
    scale ``s`` in ``scale_range`` (image enlarged by ``s`` beyond the size covering
    ``size``, depth resampled and divided by ``s``: the view of a camera ``s`` times
    nearer), rotation in +-``max_rotation_deg`` about the image centre (image bilinear,
    depth nearest, uncovered corners black / NaN), a uniformly placed crop of ``size``
    (height, width), a horizontal flip with ``flip_probability``, and a gain per colour
    channel in ``gain_range`` (clipped to [0, 1]).
    """

    size: tuple[int, int] = NETWORK_SIZE
    scale_range: tuple[float, float] = (1.0, 1.5)
    max_rotation_deg: float = 5.0
    gain_range: tuple[float, float] = (0.8, 1.2)
    flip_probability: float = 0.5

    def __post_init__(self) -> None:
        if len(self.size) != 2 or min(self.size) < 1:
            raise ValueError(f"DepthAugment: size must be (height, width) >= 1, got {self.size}")
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ValueError(f"DepthAugment: scale_range must be 0 < low <= high, got {self.scale_range}")
        if not 0 <= self.gain_range[0] <= self.gain_range[1]:
            raise ValueError(f"DepthAugment: gain_range must be 0 <= low <= high, got {self.gain_range}")
        if self.max_rotation_deg < 0 or not 0 <= self.flip_probability <= 1:
            raise ValueError(f"DepthAugment: bad max_rotation_deg {self.max_rotation_deg} or flip_probability {self.flip_probability}")

    def __call__(self, sample: DepthSample, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Image (3, h, w) float32 in [0, 1] and depth (1, h, w) float32 metres, NaN invalid."""
        scale = float(rng.uniform(*self.scale_range))
        angle = float(rng.uniform(-self.max_rotation_deg, self.max_rotation_deg))
        resized_h, resized_w = _cover(sample.depth.shape, self.size, scale)
        offset = (int(rng.integers(0, resized_w - self.size[1] + 1)), int(rng.integers(0, resized_h - self.size[0] + 1)))
        image, depth = _warp(sample, self.size, scale, angle, offset)
        if rng.random() < self.flip_probability:
            image, depth = image[:, ::-1], depth[:, ::-1]
        gains = rng.uniform(*self.gain_range, size=3)
        return _output(np.clip(image.astype(np.float32) * (gains / 255.0).astype(np.float32), 0.0, 1.0), depth)


class TorchDepthDataset(torch.utils.data.Dataset):
    """A :class:`DepthDataset` as torch tensors: ``(image (3, h, w) float32, depth (1, h', w') float32)``.

    augment : None gives :func:`to_network` (no augmentation) at ``size``; an
        :class:`DepthAugment` must have the same ``size``.
    seed : base seed; item ``i`` of epoch ``e`` is augmented with
        ``np.random.default_rng([seed, e, i])``, so a resumed run sees the same
        augmentations. Call :meth:`set_epoch` before each epoch (DataLoader workers
        copy the dataset when they start: do not use ``persistent_workers`` with augmentation).
    target_size : (h', w') of the network's output (e.g. (128, 160)); the depth target is
        resampled to it by nearest neighbour (NaN-safe). None keeps ``size``.
    """

    def __init__(
        self,
        dataset: DepthDataset,
        augment: DepthAugment | None = None,
        *,
        seed: int = 0,
        size: tuple[int, int] = NETWORK_SIZE,
        target_size: tuple[int, int] | None = None,
    ) -> None:
        if augment is not None and tuple(augment.size) != tuple(size):
            raise ValueError(f"augment.size {augment.size} differs from size {size}")
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self.dataset = dataset
        self.augment = augment
        self.seed = int(seed)
        self.size = tuple(size)
        self.target_size = None if target_size is None else tuple(target_size)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        if epoch < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        index = range(len(self.dataset))[index]
        sample = self.dataset[index]
        if self.augment is None:
            image, depth = to_network(sample, self.size)
        else:
            image, depth = self.augment(sample, np.random.default_rng([self.seed, self.epoch, index]))
        if self.target_size is not None:
            depth = resize_depth_nearest(depth[0], self.target_size)[None]
        return torch.from_numpy(np.ascontiguousarray(image)), torch.from_numpy(np.ascontiguousarray(depth))


def _cover(shape: tuple[int, int], size: tuple[int, int], scale: float) -> tuple[int, int]:
    """(height, width) of an image of ``shape`` resized, aspect kept, to cover ``size``, times ``scale``."""
    factor = max(size[0] / shape[0], size[1] / shape[1]) * scale
    return max(size[0], round(shape[0] * factor)), max(size[1], round(shape[1] * factor))


def _warp(
    sample: DepthSample, size: tuple[int, int], scale: float, angle_deg: float, offset: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Resize to ``_cover(..., scale)``, rotate about the centre, crop ``size`` at ``offset`` (x, y).

    Returns image (h, w, 3) uint8 and depth (h, w) float32 (divided by ``scale``; NaN outside)."""
    resized_h, resized_w = _cover(sample.depth.shape, size, scale)
    shrink = resized_h * resized_w < sample.depth.size
    image = cv2.resize(sample.image, (resized_w, resized_h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    depth = resize_depth_nearest(sample.depth, (resized_h, resized_w)) / np.float32(scale)
    matrix = cv2.getRotationMatrix2D(((resized_w - 1) / 2.0, (resized_h - 1) / 2.0), angle_deg, 1.0)
    matrix[:, 2] -= offset
    out = (size[1], size[0])
    image = cv2.warpAffine(image, matrix, out, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    depth = cv2.warpAffine(depth, matrix, out, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
    return image, depth


def _output(image: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(h, w, 3) float image and (h, w) depth -> (3, h, w) and (1, h, w) float32, contiguous."""
    return np.ascontiguousarray(image.transpose(2, 0, 1), dtype=np.float32), np.ascontiguousarray(depth[None], dtype=np.float32)


def _existing_folder(root: str | PathLike[str]) -> Path:
    root = Path(root)
    if not root.is_dir():
        raise InputError(root, "folder not found")
    return root


def _by_key(paths: Iterable[Path], prefix: str) -> dict[str, Path]:
    """Files keyed by their stem without ``prefix``; InputError when two share a key."""
    found: dict[str, Path] = {}
    for path in sorted(paths):
        key = path.stem[len(prefix) :]
        if key in found:
            raise InputError(path, f"same key {key!r} as {found[key]}")
        found[key] = path
    return found


def _check_pairs(root: Path, images: dict[str, Path], depths: dict[str, Path], depth_pattern: str, image_pattern: str) -> None:
    """InputError naming the first unpaired file (and how many there are)."""
    if not images:
        raise InputError(root, "no images found")
    lonely = sorted(images.keys() - depths.keys())
    if lonely:
        raise InputError(
            images[lonely[0]], f"no depth file {depth_pattern.format(lonely[0])} under {root} ({len(lonely)} image(s) unpaired)"
        )
    lonely = sorted(depths.keys() - images.keys())
    if lonely:
        raise InputError(
            depths[lonely[0]], f"no image {image_pattern.format(lonely[0])} under {root} ({len(lonely)} depth file(s) unpaired)"
        )


def _read_image(path: Path) -> np.ndarray:
    try:
        return read_rgb(path)
    except ValueError as exc:
        raise InputError(path, "not a readable image") from exc


def _check_size(path: Path, shape: tuple[int, ...], expected: tuple[int, ...], image: Path) -> None:
    if tuple(shape) != tuple(expected):
        raise InputError(path, f"depth is {shape[1]}x{shape[0]} but the image {image.name} is {expected[1]}x{expected[0]}")


def _valid_depth(depth: np.ndarray) -> np.ndarray:
    """float32 copy with non-finite and non-positive depths set to NaN."""
    depth = np.array(depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        depth[~(depth > 0)] = np.nan
    return depth
