"""Relief training sets (:func:`facade3d.synth.relief.generate_relief_set`) as torch datasets.

A relief network sees the façade at a fixed metric resolution, so its crops keep the scale:
a random window of the network's input size (the view padded where it is smaller), a
horizontal flip, a scale jitter of a few per cent (what an imprecise façade size does) and a
gain per colour channel. Relief is metres whatever the crop; NaN = no target. A model that sees
its camera's view slopes gets them as two more channels, cropped, scaled and flipped with the
image (a flip turns the rightward slope's sign), and off by up to 15 % (an inexact focal length).
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import torch

from ..errors import InputError
from ..exchange import read_rgb
from .datasets import resize_depth_nearest
from .fcrn import INPUT_SIZE, aligned_size, output_size

INDEX_COLUMNS = ("id", "image", "relief", "source", "part")
#: The columns that say where each view's camera was (:meth:`ReliefSet.slopes`).
CAMERA_COLUMNS = ("width_m", "height_m", "eye_std", "width_px", "height_px")


@dataclass(frozen=True)
class ReliefSet:
    """The views of a relief training set (``root``/index.csv) in one split part."""

    root: Path
    rows: pd.DataFrame

    def __len__(self) -> int:
        return len(self.rows)

    def read(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(image (h, w, 3) uint8, relief (h, w) float32 metres, NaN = no target) of view ``index``."""
        row = self.rows.iloc[index]
        image = read_rgb(self.root / row["image"])
        relief = np.load(self.root / row["relief"]).astype(np.float32)
        if relief.shape != image.shape[:2]:
            raise InputError(self.root / row["relief"], f"relief is {relief.shape[::-1]}, the image {image.shape[1::-1]}")
        return image, relief

    def slopes(self, index: int) -> np.ndarray:
        """The view slopes (h, w, 2) of view ``index`` (:func:`facade3d.synth.relief.view_slopes`) from its camera."""
        from ..synth.relief import view_slopes

        row = self.rows.iloc[index]
        missing = [c for c in CAMERA_COLUMNS if c not in self.rows.columns or pd.isna(row[c])]
        if missing:
            raise InputError(self.root / "index.csv", f"view {row['id']} has no {', '.join(missing)}: regenerate the relief set")
        eye = np.array([float(v) for v in str(row["eye_std"]).split(",")])
        return view_slopes((int(row["height_px"]), int(row["width_px"])), (float(row["width_m"]), float(row["height_m"])), eye)

    def sizes(self) -> dict[str, int]:
        """Views per source."""
        return {str(k): int(v) for k, v in self.rows.groupby("source").size().items()}


def load_relief_set(root: str | PathLike[str], part: str, sources: tuple[str, ...] | None = None) -> ReliefSet:
    """The ``part`` (train, val, test) of the relief set under ``root``, optionally only ``sources``."""
    root = Path(root)
    path = root / "index.csv"
    if not path.is_file():
        raise InputError(path, "no relief training set here (rule relief_training_set makes it)")
    rows = pd.read_csv(path, dtype={"id": str, "item": str})
    missing = [c for c in INDEX_COLUMNS if c not in rows.columns]
    if missing:
        raise InputError(path, f"missing column(s) {', '.join(missing)}")
    chosen = rows[(rows["part"] == part) & (rows["source"].isin(sources) if sources else True)]
    return ReliefSet(root, chosen.reset_index(drop=True))


class ReliefCrops(torch.utils.data.Dataset):
    """A :class:`ReliefSet` as network-sized tensors: (image (3, H, W) float32 in [0, 1], with
    ``view_slopes`` (5, H, W): the image and :meth:`ReliefSet.slopes`; relief
    (1, H/2, W/2) float32 at the network's output size), where (H, W) is the crop ``size`` padded to
    :func:`.fcrn.aligned_size` (reflected image, NaN relief) so that each output pixel covers 2x2
    input pixels, as in :func:`.relief.predict_relief`.

    augment : random crops, flips, scale jitter and colour gains drawn from
        ``np.random.default_rng([seed, epoch, index])`` (same run, same crops); without it the
        top-left window of each view (evaluation).
    size : (height, width) of the crop.
    cache : keep each view decoded in memory after its first read (about 0.8 MB per view at the
        relief sets' 0.04 m/px), so that later epochs do not decode the images again.
    """

    def __init__(
        self,
        views: ReliefSet,
        augment: bool,
        seed: int = 0,
        scale_jitter: float = 0.08,
        size: tuple[int, int] = INPUT_SIZE,
        cache: bool = False,
        view_slopes: bool = False,
    ) -> None:
        self.views = views
        self.view_slopes = bool(view_slopes)
        self.cache: dict[int, tuple[np.ndarray, np.ndarray]] | None = {} if cache else None
        self.size = tuple(size)
        self.augment = bool(augment)
        self.seed = int(seed)
        self.scale_jitter = float(scale_jitter)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.views)

    def view(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """View ``index`` as :meth:`ReliefSet.read` gives it, from the cache when there is one."""
        if self.cache is None:
            return self.views.read(index)
        if index not in self.cache:
            self.cache[index] = self.views.read(index)
        return self.cache[index]

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor]:
        image, relief = self.view(index)
        if self.view_slopes:
            image = np.concatenate([image.astype(np.float32) / 255.0, self.views.slopes(index)], axis=2)
        rng = np.random.default_rng([self.seed, self.epoch, index])
        if self.augment:
            scale = float(rng.uniform(1 - self.scale_jitter, 1 + self.scale_jitter))
            size = (max(1, round(image.shape[1] * scale)), max(1, round(image.shape[0] * scale)))
            image = cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)
            relief = resize_depth_nearest(relief, size[::-1])
        image, relief = crop(image, relief, self.size, rng if self.augment else None)
        if image.dtype == np.uint8:
            image = image.astype(np.float32) / 255.0
        if self.augment:
            if rng.random() < 0.5:
                image, relief = image[:, ::-1] * FLIP_SIGNS[: image.shape[2]], relief[:, ::-1]
            colours = np.clip(image[..., :3] * rng.uniform(0.8, 1.2, 3).astype(np.float32), 0.0, 1.0)
            slopes = image[..., 3:]
            if slopes.size:
                slopes = slopes * np.float32(rng.uniform(1 - SLOPE_JITTER, 1 + SLOPE_JITTER))
            image = np.concatenate([colours, slopes], axis=2)
        image, relief = crop(image, relief, aligned_size(self.size), None)
        target = resize_depth_nearest(np.ascontiguousarray(relief), output_size(self.size))
        return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))), torch.from_numpy(target[None].copy())


#: Relative error of the view slopes a training crop is given: what a focal length off by as much does at inference.
SLOPE_JITTER = 0.15
#: What a horizontal flip does to each input channel: the colours stay, the rightward view slope turns.
FLIP_SIGNS = np.array([1, 1, 1, -1, 1], dtype=np.float32)


def pad_to(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` grown at the bottom and right to at least ``size`` (height, width) by reflection
    (a black border would be a texture no façade has; measured: it drove the decoder's ReLUs dead)."""
    rows, columns = max(0, size[0] - image.shape[0]), max(0, size[1] - image.shape[1])
    return np.pad(image, ((0, rows), (0, columns), (0, 0)), mode="reflect")


def crop(image: np.ndarray, relief: np.ndarray, size: tuple[int, int], rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
    """A (height, width) = ``size`` window of image and relief at a random place (``rng``) or the
    top-left; a view smaller than ``size`` is padded (:func:`pad_to`; NaN relief there)."""
    height, width = size
    padded_image = pad_to(image, size)
    padded_relief = np.full(padded_image.shape[:2], np.nan, dtype=np.float32)
    padded_relief[: image.shape[0], : image.shape[1]] = relief
    top = int(rng.integers(0, padded_image.shape[0] - height + 1)) if rng is not None else 0
    left = int(rng.integers(0, padded_image.shape[1] - width + 1)) if rng is not None else 0
    return padded_image[top : top + height, left : left + width], padded_relief[top : top + height, left : left + width]
