"""Segmentation samples as network tensors: resizing, augmentation, a torch Dataset, class weights.

Two ways to present a façade to the 256x256 U-Net:

- *square* (the paper's): the façade stretched to 256x256, as the workflow's façade grid
  stretches the rectified façade; augmented by :class:`SquareAugment`;
- *native aspect*: the façade scaled so its shorter side is ``short_side`` pixels, keeping
  its aspect ratio; training draws random 256x256 crops (:class:`CropAugment`), inference
  slides 256x256 tiles over it (:func:`facade3d.segment.network.predict`).

Photos are resampled with area / bilinear sampling, labels with nearest neighbour. Labels
are mapped once into target codes (:func:`facade3d.classes.target_codes` for eTRIMS:
a class, or a set of classes for an ambiguous source class).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from ..classes import ClassScheme, target_codes, to_codes
from .datasets import SegmentationRecord, read_sample
from .pix2pix import INPUT_SIZE


def resize_pair(image: np.ndarray, labels: np.ndarray, size: int = INPUT_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """image (h, w, 3) uint8 and labels (h, w) uint8 -> (size, size, 3) and (size, size): area / nearest."""
    shrink = image.shape[0] * image.shape[1] > size * size
    image = cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    return image, resize_labels(labels, (size, size))


def resize_labels(labels: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Labels (H, W) -> (h, w) = ``size`` by nearest neighbour on pixel centres (no new classes)."""
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels must be (h, w), got {labels.shape}")
    height, width = labels.shape
    rows = np.minimum(((np.arange(size[0]) + 0.5) * height / size[0]).astype(int), height - 1)
    columns = np.minimum(((np.arange(size[1]) + 0.5) * width / size[1]).astype(int), width - 1)
    return labels[np.ix_(rows, columns)]


@dataclass(frozen=True)
class SquareAugment:
    """Joint random augmentation of a square image (s, s, 3) and its labels (s, s), drawn from the generator given.

    In this order: zoom in ``zoom_range`` (> 1 enlarges), rotation in +-``max_rotation_deg``
    about the centre, shift up to ``max_shift`` of the side in x and y (one affine map;
    image bilinear, labels nearest, borders reflected so no void appears), then a
    horizontal flip with ``hflip_probability`` and a vertical one with
    ``vflip_probability`` (0 by default: facades are not seen upside down). Then, on the
    image only, factors drawn in 1 +- ``brightness``, 1 +- ``contrast`` (about the mean
    grey) and 1 +- ``saturation`` (about each pixel's grey), as torchvision's ColorJitter:
    the same stone in shade or sun, which geometry alone does not teach.
    """

    zoom_range: tuple[float, float] = (1.0, 1.25)
    max_rotation_deg: float = 10.0
    max_shift: float = 0.1
    hflip_probability: float = 0.5
    vflip_probability: float = 0.0
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.3

    def __post_init__(self) -> None:
        if not 0 < self.zoom_range[0] <= self.zoom_range[1]:
            raise ValueError(f"SquareAugment: zoom_range must be 0 < low <= high, got {self.zoom_range}")
        if self.max_rotation_deg < 0 or not 0 <= self.max_shift < 1:
            raise ValueError(f"SquareAugment: bad max_rotation_deg {self.max_rotation_deg} or max_shift {self.max_shift}")
        if not (0 <= self.hflip_probability <= 1 and 0 <= self.vflip_probability <= 1):
            raise ValueError("SquareAugment: flip probabilities must be in [0, 1]")
        if not all(0 <= v < 1 for v in (self.brightness, self.contrast, self.saturation)):
            raise ValueError("SquareAugment: brightness, contrast and saturation must be in [0, 1)")

    def __call__(self, image: np.ndarray, labels: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        size = image.shape[0]
        zoom = float(rng.uniform(*self.zoom_range))
        angle = float(rng.uniform(-self.max_rotation_deg, self.max_rotation_deg))
        shift = rng.uniform(-self.max_shift, self.max_shift, size=2) * size
        matrix = cv2.getRotationMatrix2D(((size - 1) / 2.0, (size - 1) / 2.0), angle, zoom)
        matrix[:, 2] += shift
        image = cv2.warpAffine(image, matrix, (size, size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        labels = cv2.warpAffine(labels, matrix, (size, size), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT_101)
        if rng.random() < self.hflip_probability:
            image, labels = image[:, ::-1], labels[:, ::-1]
        if rng.random() < self.vflip_probability:
            image, labels = image[::-1], labels[::-1]
        return self._photometric(image, rng), labels

    def _photometric(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return colour_jitter(image, rng, self.brightness, self.contrast, self.saturation)


def colour_jitter(image: np.ndarray, rng: np.random.Generator, brightness: float, contrast: float, saturation: float) -> np.ndarray:
    """Brightness, contrast (about the mean grey) and saturation (about each pixel's grey) factors
    drawn in 1 +- each amount, as torchvision's ColorJitter; (h, w, 3) uint8 in and out."""
    brightness, contrast, saturation = (float(rng.uniform(1 - v, 1 + v)) for v in (brightness, contrast, saturation))
    pixels = image.astype(np.float32) * brightness
    grey = pixels @ np.float32([0.299, 0.587, 0.114])
    pixels = (pixels - grey.mean()) * contrast + grey.mean()
    grey = (grey - grey.mean()) * contrast + grey.mean()
    pixels = (pixels - grey[..., None]) * saturation + grey[..., None]
    return np.clip(np.rint(pixels), 0, 255).astype(np.uint8)


def resize_short_side(image: np.ndarray, labels: np.ndarray, short_side: int) -> tuple[np.ndarray, np.ndarray]:
    """image (h, w, 3) and labels (h, w) scaled so that min(h, w) = ``short_side``, aspect kept (area / nearest)."""
    height, width = labels.shape
    factor = short_side / min(height, width)
    size = (max(1, round(height * factor)), max(1, round(width * factor)))
    image = cv2.resize(image, size[::-1], interpolation=cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR)
    return image, resize_labels(labels, size)


@dataclass(frozen=True)
class CropAugment:
    """A random ``size`` x ``size`` crop of a native-aspect façade with its labels (one affine warp).

    Scale drawn log-uniformly in ``scale_range``, the aspect ratio stretched by a factor in
    ``aspect_range`` (cameras and rectifications differ), rotation in +-``max_rotation_deg``,
    the crop's place uniform over the scaled façade (borders reflected where the façade is
    smaller than the crop), a horizontal flip with ``hflip_probability``, then colour jitter
    (:func:`colour_jitter`) on the image.
    """

    size: int = INPUT_SIZE
    scale_range: tuple[float, float] = (0.75, 1.33)
    aspect_range: tuple[float, float] = (0.85, 1.18)
    max_rotation_deg: float = 5.0
    hflip_probability: float = 0.5
    brightness: float = 0.35
    contrast: float = 0.35
    saturation: float = 0.35

    def __post_init__(self) -> None:
        for name in ("scale_range", "aspect_range"):
            low, high = getattr(self, name)
            if not 0 < low <= high:
                raise ValueError(f"CropAugment: {name} must be 0 < low <= high, got {(low, high)}")
        if self.size < 1 or self.max_rotation_deg < 0 or not 0 <= self.hflip_probability <= 1:
            raise ValueError(f"CropAugment: bad size, max_rotation_deg or hflip_probability: {self}")
        if not all(0 <= v < 1 for v in (self.brightness, self.contrast, self.saturation)):
            raise ValueError("CropAugment: brightness, contrast and saturation must be in [0, 1)")

    def __call__(self, image: np.ndarray, labels: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        height, width = labels.shape
        scale = float(np.exp(rng.uniform(*np.log(self.scale_range))))
        aspect = float(np.exp(rng.uniform(*np.log(self.aspect_range))))
        sx, sy = scale * np.sqrt(aspect), scale / np.sqrt(aspect)
        angle = np.radians(rng.uniform(-self.max_rotation_deg, self.max_rotation_deg))
        rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        linear = rotation @ np.diag([sx, sy])
        centre = np.array([(width - 1) / 2, (height - 1) / 2])
        span = np.array([width * sx, height * sy])  # scaled façade's extent
        room = np.maximum(span - self.size, 0) / 2
        offset = rng.uniform(-room, room + 1e-9)  # crop centre relative to the façade's centre
        matrix = np.hstack([linear, ((self.size - 1) / 2 - offset - linear @ centre)[:, None]])
        image = cv2.warpAffine(image, matrix, (self.size, self.size), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
        labels = cv2.warpAffine(labels, matrix, (self.size, self.size), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT_101)
        if rng.random() < self.hflip_probability:
            image, labels = image[:, ::-1], labels[:, ::-1]
        return colour_jitter(image, rng, self.brightness, self.contrast, self.saturation), labels


def _with_partial_sets(
    sets: np.ndarray, records: Sequence[SegmentationRecord], scheme: ClassScheme
) -> tuple[np.ndarray, dict[tuple[str, ...], int]]:
    """``sets`` (codes, classes) with a row for each distinct set of the records' ``partial_labels``
    that is not a row already, and the code of each such set; ValueError for a class not in ``scheme``."""
    rows, codes = [tuple(row) for row in sets], {}
    for members in dict.fromkeys(members for record in records for _, members in record.partial_labels):
        unknown = [m for m in members if m not in scheme.names]
        if unknown:
            raise ValueError(f"partial_labels: no class {unknown[0]!r} in scheme {scheme.name} ({', '.join(scheme.names)})")
        row = tuple(name in members for name in scheme.names)
        if row not in rows:
            rows.append(row)
        codes[members] = rows.index(row)
    return np.array(rows, dtype=bool), codes


class SegmentationTensors(torch.utils.data.Dataset):
    """Records as ``(image (3, h, w) uint8, targets (h, w) int64)``.

    Square (``short_side`` None): every sample stretched to ``size`` x ``size``. Native aspect:
    samples scaled to ``short_side`` (aspect kept), and ``augment`` (a :class:`CropAugment`)
    cuts the square crops; without augment such items keep their own size (batch size 1).
    Targets are codes: in eTRIMS those of :func:`~facade3d.classes.target_codes` (``sets``
    says which classes a code allows), else the scheme's class indices; a record's
    ``partial_labels`` add one set code per distinct set of classes after those.

    Samples are read once and kept resized in memory (a few hundred facades at 256 px
    are tens of MB). augment : None gives the resized sample; else item ``i`` of epoch
    ``e`` is augmented with ``np.random.default_rng([seed, e, i])``, so a resumed run
    sees the same augmentations (call :meth:`set_epoch` before each epoch).
    """

    def __init__(
        self,
        records: Sequence[SegmentationRecord],
        scheme: ClassScheme,
        augment: SquareAugment | CropAugment | None = None,
        *,
        seed: int = 0,
        size: int = INPUT_SIZE,
        short_side: int | None = None,
    ) -> None:
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        if short_side is not None and augment is not None and not isinstance(augment, CropAugment):
            raise ValueError("native-aspect samples (short_side) are augmented by a CropAugment")
        self.records = tuple(records)
        self.scheme = scheme
        self.augment = augment
        self.seed = int(seed)
        self.size = int(size)
        self.short_side = None if short_side is None else int(short_side)
        self.sets, self._partial_codes = _with_partial_sets(target_codes(scheme, scheme)[1], self.records, scheme)
        self.epoch = 0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def set_epoch(self, epoch: int) -> None:
        if epoch < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.records)

    def sample(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """The resized, un-augmented (image (h, w, 3) uint8, target codes (h, w) uint8) of record ``index``."""
        if index not in self._cache:
            record = self.records[index]
            image, labels = read_sample(record)
            codes = to_codes(labels, record.scheme, self.scheme)
            for name, members in record.partial_labels:
                codes[labels == record.scheme.index(name)] = self._partial_codes[members]
            if self.short_side is None:
                self._cache[index] = resize_pair(image, codes, self.size)
            else:
                self._cache[index] = resize_short_side(image, codes, self.short_side)
        return self._cache[index]

    def class_weights(self) -> np.ndarray:
        """Median-frequency balancing weights per target code (Eigen & Fergus 2015), capped at 10.

        freq(c) = pixels of class c / pixels of the images where c occurs; weight = median freq /
        freq(c). Set codes (ambiguous pixels) and absent classes weigh 1.
        """
        classes = len(self.scheme.names)
        counts, exposure = np.zeros(len(self.sets)), np.zeros(len(self.sets))
        for index in range(len(self)):
            codes = self.sample(index)[1]
            present = np.bincount(codes.ravel(), minlength=len(self.sets))
            counts += present
            exposure += (present > 0) * codes.size
        weights = np.ones(len(self.sets))
        seen = (counts[:classes] > 0).nonzero()[0]
        if len(seen):
            frequency = counts[seen] / exposure[seen]
            weights[seen] = np.minimum(np.median(frequency) / frequency, 10.0)
        return weights.astype(np.float32)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        index = range(len(self))[index]
        image, labels = self.sample(index)
        if self.augment is not None:
            image, labels = self.augment(image, labels, np.random.default_rng([self.seed, self.epoch, index]))
        return (
            torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))),
            torch.from_numpy(np.ascontiguousarray(labels).astype(np.int64)),
        )

    def describe(self) -> dict:
        """What the training data was (for the checkpoint): count, schemes and folders of the records."""
        return {
            "samples": len(self),
            "scheme": self.scheme.name,
            "sources": sorted({f"{r.scheme.name}:{r.image.parent}" for r in self.records}),
        }
