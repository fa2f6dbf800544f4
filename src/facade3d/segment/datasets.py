"""Labelled facade datasets: CMP (photo + index PNG), LabelMeFacade and RueMonge (colour PNGs).

Each loader returns :class:`SegmentationRecord` s and the dataset's own split
where it has one (LabelMeFacade's train.txt / test list, RueMonge's
listtrain / listeval); :func:`read_sample` gives (image (h, w, 3) uint8, labels
(h, w) uint8 in the dataset's scheme). Files are read where they lie
(``data_root``), never copied.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
from PIL import Image

from ..classes import CMP, ETRIMS, RUEMONGE, ClassScheme, labels_from_colours
from ..errors import InputError


@dataclass(frozen=True)
class SegmentationRecord:
    name: str
    image: Path
    labels: Path
    scheme: ClassScheme
    colour_coded: bool


def _folder(root: str | PathLike[str], *parts: str) -> Path:
    path = Path(root, *parts)
    if not path.is_dir():
        raise InputError(path, "dataset folder not found (data_root in config/config.yaml)")
    return path


def _names(path: Path) -> list[str]:
    if not path.is_file():
        raise InputError(path, "split list not found")
    return [Path(line.split()[0]).stem for line in path.read_text().splitlines() if line.strip()]


def load_cmp(root: str | PathLike[str]) -> list[SegmentationRecord]:
    """CMP base set: ``base/cmp_bNNNN.jpg`` + ``.png`` (palette PNG whose values are class indices)."""
    base = _folder(root, "base")
    records = [SegmentationRecord(p.stem, p, p.with_suffix(".png"), CMP, False) for p in sorted(base.glob("*.jpg"))]
    missing = [r.labels for r in records if not r.labels.is_file()]
    if missing:
        raise InputError(missing[0], "label PNG missing for its photo")
    return records


def load_labelmefacade(root: str | PathLike[str]) -> tuple[list[SegmentationRecord], dict[str, list[str]]]:
    """LabelMeFacade: ``images/*.jpg`` + ``labels/*.png`` (eTRIMS colours); split from train.txt and the test list present."""
    images, labels = _folder(root, "images"), _folder(root, "labels")
    records = [SegmentationRecord(p.stem, p, labels / f"{p.stem}.png", ETRIMS, True) for p in sorted(images.glob("*.jpg")) if (labels / f"{p.stem}.png").is_file()]
    present = {r.name for r in records}
    test_list = Path(root, "test_subset.txt") if Path(root, "test_subset.txt").is_file() else Path(root, "test.txt")
    split = {"train": [n for n in _names(Path(root, "train.txt")) if n in present], "test": [n for n in _names(test_list) if n in present]}
    return records, split


def load_ruemonge(root: str | PathLike[str]) -> tuple[list[SegmentationRecord], dict[str, list[str]]]:
    """RueMonge toy set: ``images/*.jpg`` + ``labels/*.png`` (Haussmann colours); listtrain / listeval."""
    images, labels = _folder(root, "images"), _folder(root, "labels")
    records = [SegmentationRecord(p.stem, p, labels / f"{p.stem}.png", RUEMONGE, True) for p in sorted(images.glob("*.jpg")) if (labels / f"{p.stem}.png").is_file()]
    split = {"train": _names(Path(root, "listtrain.txt")), "test": _names(Path(root, "listeval.txt"))}
    return records, split


def read_sample(record: SegmentationRecord) -> tuple[np.ndarray, np.ndarray]:
    """(image (h, w, 3) uint8, labels (h, w) uint8 in the record's scheme); InputError naming a bad file."""
    try:
        image = np.array(Image.open(record.image).convert("RGB"))
        with Image.open(record.labels) as raw:
            labels = labels_from_colours(np.array(raw.convert("RGB")), record.scheme) if record.colour_coded else np.array(raw)
    except (OSError, ValueError) as exc:
        raise InputError(record.labels, str(exc)) from None
    if labels.shape != image.shape[:2]:
        raise InputError(record.labels, f"labels are {labels.shape[::-1]}, the photo {image.shape[1::-1]}")
    return image, labels.astype(np.uint8)
