"""Segmentation samples as network tensors: resizing to the 256x256 grid, augmentation, a torch Dataset.

Facades are stretched to the square network input (as the workflow's 256x256 façade
grid stretches the rectified façade), photos with area / bilinear sampling and
labels with nearest neighbour. Labels are mapped once into the training scheme
(:func:`facade3d.classes.to_scheme`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from ..classes import ClassScheme, to_scheme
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
class Augment:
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
            raise ValueError(f"Augment: zoom_range must be 0 < low <= high, got {self.zoom_range}")
        if self.max_rotation_deg < 0 or not 0 <= self.max_shift < 1:
            raise ValueError(f"Augment: bad max_rotation_deg {self.max_rotation_deg} or max_shift {self.max_shift}")
        if not (0 <= self.hflip_probability <= 1 and 0 <= self.vflip_probability <= 1):
            raise ValueError("Augment: flip probabilities must be in [0, 1]")
        if not all(0 <= v < 1 for v in (self.brightness, self.contrast, self.saturation)):
            raise ValueError("Augment: brightness, contrast and saturation must be in [0, 1)")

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
        brightness, contrast, saturation = (float(rng.uniform(1 - v, 1 + v)) for v in (self.brightness, self.contrast, self.saturation))
        pixels = image.astype(np.float32) * brightness
        grey = pixels @ np.float32([0.299, 0.587, 0.114])
        pixels = (pixels - grey.mean()) * contrast + grey.mean()
        grey = (grey - grey.mean()) * contrast + grey.mean()
        pixels = (pixels - grey[..., None]) * saturation + grey[..., None]
        return np.clip(np.rint(pixels), 0, 255).astype(np.uint8)


class SegmentationTensors(torch.utils.data.Dataset):
    """Records as ``(image (3, s, s) uint8, labels (s, s) int64 in ``scheme``)``, s = ``size``.

    Samples are read once and kept resized in memory (a few hundred facades at 256 px
    are tens of MB). augment : None gives the resized sample; else item ``i`` of epoch
    ``e`` is augmented with ``np.random.default_rng([seed, e, i])``, so a resumed run
    sees the same augmentations (call :meth:`set_epoch` before each epoch).
    """

    def __init__(self, records: Sequence[SegmentationRecord], scheme: ClassScheme, augment: Augment | None = None,
                 *, seed: int = 0, size: int = INPUT_SIZE) -> None:
        if seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        self.records = tuple(records)
        self.scheme = scheme
        self.augment = augment
        self.seed = int(seed)
        self.size = int(size)
        self.epoch = 0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def set_epoch(self, epoch: int) -> None:
        if epoch < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.records)

    def sample(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """The resized, un-augmented (image (s, s, 3) uint8, labels (s, s) uint8) of record ``index``."""
        if index not in self._cache:
            record = self.records[index]
            image, labels = read_sample(record)
            self._cache[index] = resize_pair(image, to_scheme(labels, record.scheme, self.scheme), self.size)
        return self._cache[index]

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        index = range(len(self))[index]
        image, labels = self.sample(index)
        if self.augment is not None:
            image, labels = self.augment(image, labels, np.random.default_rng([self.seed, self.epoch, index]))
        return (torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))),
                torch.from_numpy(np.ascontiguousarray(labels).astype(np.int64)))

    def describe(self) -> dict:
        """What the training data was (for the checkpoint): count, schemes and folders of the records."""
        return {"samples": len(self), "scheme": self.scheme.name,
                "sources": sorted({f"{r.scheme.name}:{r.image.parent}" for r in self.records})}
