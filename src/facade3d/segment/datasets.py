"""Labelled facade datasets: CMP (photo + index PNG), LabelMeFacade and RueMonge (colour PNGs),
and the synthetic training set (index PNGs, eTRIMS).

Each loader returns :class:`SegmentationRecord` s and the dataset's own split
where it has one (LabelMeFacade's train.txt / test list, RueMonge's
listtrain / listeval); :func:`read_sample` gives (image (h, w, 3) uint8, labels
(h, w) uint8 in the dataset's scheme). Files are read where they lie
(``data_root``), never copied.

:func:`load_split` fixes the train / validation / test split used for training and
measuring the networks (see there); the test part is never trained on nor used to
pick an epoch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from os import PathLike
from pathlib import Path

import numpy as np
from PIL import Image

from ..classes import CMP, ETRIMS, RUEMONGE, ClassScheme, labels_from_colours
from ..errors import InputError
from ..exchange import read_training_index
from ..splits import split


@dataclass(frozen=True)
class SegmentationRecord:
    name: str
    image: Path
    labels: Path
    scheme: ClassScheme
    colour_coded: bool
    corners: str = ""  # wall corners in the photo (synthetic set): read_sample rectifies onto them
    #: training only: (source class, target classes it may stand for), for labels known to be partial
    partial_labels: tuple[tuple[str, tuple[str, ...]], ...] = ()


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
    records = [
        SegmentationRecord(p.stem, p, labels / f"{p.stem}.png", ETRIMS, True)
        for p in sorted(images.glob("*.jpg"))
        if (labels / f"{p.stem}.png").is_file()
    ]
    present = {r.name for r in records}
    test_list = Path(root, "test_subset.txt") if Path(root, "test_subset.txt").is_file() else Path(root, "test.txt")
    split = {"train": [n for n in _names(Path(root, "train.txt")) if n in present], "test": [n for n in _names(test_list) if n in present]}
    return records, split


def load_ruemonge(root: str | PathLike[str]) -> tuple[list[SegmentationRecord], dict[str, list[str]]]:
    """RueMonge toy set: ``images/*.jpg`` + ``labels/*.png`` (Haussmann colours); listtrain / listeval."""
    images, labels = _folder(root, "images"), _folder(root, "labels")
    records = [
        SegmentationRecord(p.stem, p, labels / f"{p.stem}.png", RUEMONGE, True)
        for p in sorted(images.glob("*.jpg"))
        if (labels / f"{p.stem}.png").is_file()
    ]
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
    if record.corners:
        from ..rectify import rectify_from_corners

        rect = rectify_from_corners(record.corners, max_size=max(image.shape[:2]))
        image, labels = rect.warp(image), rect.warp(labels, nearest=True, fill=0)
    return image, labels.astype(np.uint8)


def load_synthetic(root: str | PathLike[str], rectified: bool = True) -> list[SegmentationRecord]:
    """The training set of :func:`facade3d.synth.training.generate_training_set` (``index.csv`` with id, image, labels;
    eTRIMS index PNGs). ``rectified``: each sample is warped onto its wall rectangle (the index's corners), as the
    workflow's rectified views are; samples whose wall is not wholly in the picture are left out."""
    root = Path(root)
    index_path, rows = read_training_index(root, ("image", "labels"))
    records = []
    for row in rows:
        if rectified and not row.get("corners"):
            continue
        records.append(
            SegmentationRecord(
                row["id"], root / row["image"], root / row["labels"], ETRIMS, False, row.get("corners", "") if rectified else ""
            )
        )
    if not records:
        raise InputError(index_path, "no usable rows")
    return records


LAYOUTS = ("cmp", "labelmefacade", "ruemonge", "synthetic", "synthetic_variety")
#: Folder of each real dataset under the configured ``data_root`` (see each folder's SOURCE.md).
DATA_FOLDERS = {"cmp": "cmp_facade_base", "labelmefacade": "labelmefacade", "ruemonge": "ruemonge2014_toy"}
VALIDATION_FRACTION = 0.1


def load_split(layout: str, root: str | PathLike[str], seed: int = 2100) -> dict[str, list[SegmentationRecord]]:
    """Records of a dataset cut into ``{"train", "val", "test"}`` (each sorted by name).

    - labelmefacade: test = its test list (``test_subset.txt`` here, else ``test.txt``);
      train.txt is cut into train and val (10 %).
    - ruemonge: test = listeval; listtrain is cut into train and val (10 %, so none for the toy set).
    - cmp, synthetic, synthetic_variety (no split of their own): 80 / 10 / 10 %.

    Cuts are :func:`facade3d.splits.split` (SHA-256 of seed and name): they depend
    on the names and ``seed`` only.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    if layout in ("labelmefacade", "ruemonge"):
        records, own = (load_labelmefacade if layout == "labelmefacade" else load_ruemonge)(root)
        parts = split(own["train"], seed, (1.0 - VALIDATION_FRACTION, VALIDATION_FRACTION, 0.0))
        names = {"train": parts["train"], "val": parts["val"], "test": sorted(own["test"])}
    else:
        records = load_cmp(root) if layout == "cmp" else load_synthetic(root)  # both synthetic layouts: a training index
        names = split([r.name for r in records], seed, (0.8, 0.1, 0.1))
    by_name = {r.name: r for r in records}
    unknown = sorted(n for part in names.values() for n in part if n not in by_name)
    if unknown:
        raise InputError(Path(root), f"split lists name(s) without files: {unknown[:5]}")
    return {part: [by_name[n] for n in part_names] for part, part_names in names.items()}


def training_records(
    parts: dict[str, dict[str, list[SegmentationRecord]]],
    repeat: dict[str, int],
    partial_labels: Mapping[str, Mapping[str, Sequence[str]]] | None = None,
) -> list[SegmentationRecord]:
    """The training parts of ``parts`` (``{layout: load_split(...)}``) in one list, each dataset's
    records ``repeat[layout]`` times (once when not named).

    ``partial_labels`` ``{layout: {class: [classes]}}`` marks a dataset's labels of ``class`` as
    standing for any of ``classes`` in its training records only (their validation and test parts
    keep the labels as drawn), e.g. LabelMeFacade's *building*, drawn over windows nobody outlined.
    ValueError for a dataset not given, or a class not in the dataset's scheme.
    """
    partial_labels = partial_labels or {}
    for option, named in (("repeat", repeat), ("partial_labels", partial_labels)):
        unknown = sorted(set(named) - set(parts))
        if unknown:
            raise ValueError(f"{option} names dataset(s) not trained on: {', '.join(unknown)} (trained on: {', '.join(parts)})")
    records = []
    for layout, split_parts in parts.items():
        marks = tuple((name, tuple(members)) for name, members in partial_labels.get(layout, {}).items())
        train = split_parts["train"]
        if marks:
            for record in train:
                unknown = [name for name, _ in marks if name not in record.scheme.names]
                if unknown:
                    raise ValueError(f"partial_labels: {layout} has no class {unknown[0]!r} (scheme {record.scheme.name})")
            train = [replace(record, partial_labels=marks) for record in train]
        records += train * repeat.get(layout, 1)
    return records
