"""A segmentation network's scores on labelled façades, and on every fixed test split at once.

Scores are on the labels' full resolution: predictions (256x256, or the native-aspect
façade's size) are up-sampled with nearest neighbour to each photo's size. Labels are mapped
onto the model's scheme; in eTRIMS, pixels of an ambiguous source class (CMP's
"background", RueMonge's "void": :func:`facade3d.classes.target_codes`) are left out, and
"various" is void for the mean IoU (the 8 eTRIMS classes).

Colour MSE (the paper reports 0.7185 on eTRIMS without saying the scale): mean over
pixels and channels of the squared difference between the colour image the network
paints (pix2pix: its Tanh output; unet_ce: the palette colour of its classes) and the
true palette image, on the prediction's grid, with colours in [0, 1] (``mse_rgb``). Values
on the other usual scales follow: x4 for [-1, 1] (the generator's range), x65025 for [0, 255].
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np

from ..classes import ETRIMS, to_codes
from .datasets import DATA_FOLDERS, load_split, read_sample
from .metrics import confusion_matrix, scores
from .network import Segmenter, predict, upsample_labels
from .train_data import resize_labels

log = logging.getLogger(__name__)


def evaluate(model: Segmenter, records: Sequence, max_images: int | None = None, mirror: bool = True) -> dict:
    """Scores of ``model`` on dataset records (labels mapped to the model's scheme), predicted as
    :func:`~.network.predict` does (``mirror``: with the mirror image, as the workflow runs it).

    Returns :func:`~.metrics.scores` plus ``confusion`` (list of rows), ``mse_rgb`` (colours in
    [0, 1], see the module docstring), ``mse_rgb_pm1`` (the same on [-1, 1]), ``images``,
    ``ignored_pixels`` (ambiguous source classes) and ``scheme``.
    """
    records = list(records)[:max_images]
    if not records:
        raise ValueError("evaluate: no records")
    scheme = model.scheme
    classes = len(scheme.names)
    etrims = scheme.names == ETRIMS.names
    confusion = np.zeros((classes, classes), dtype=np.int64)
    squared, count, ignored = 0.0, 0, 0
    for k, record in enumerate(records):
        image, labels = read_sample(record)
        codes = to_codes(labels, record.scheme, scheme)
        predicted, colours = predict(model, image, mirror)
        known = codes < classes
        confusion += confusion_matrix(codes[known], upsample_labels(predicted, codes.shape)[known], classes)
        ignored += int((~known).sum())
        truth_codes = resize_labels(codes, predicted.shape)
        truth = scheme.palette[np.minimum(truth_codes, classes - 1)].astype(np.float32) / 255.0
        seen = (truth_codes < classes)[..., None]
        squared += float((((colours - truth) ** 2) * seen).sum())
        count += int(seen.sum()) * 3
        if k % 50 == 0:
            log.info("evaluated %d/%d images", k + 1, len(records))
    result = scores(confusion, scheme, void=("various",) if etrims else ())
    mse = squared / max(count, 1)
    return {
        **result,
        "mse_rgb": mse,
        "mse_rgb_pm1": 4.0 * mse,
        "confusion": confusion.tolist(),
        "images": len(records),
        "ignored_pixels": ignored,
        "scheme": scheme.name,
    }


def test_splits(
    data_root: str | PathLike[str] | None, synthetic: dict[str, str | PathLike[str]] | None = None, seed: int = 2100
) -> dict[str, list]:
    """Every fixed test split that can be found: ``{name: records}``.

    The real datasets under ``data_root`` (``DATA_FOLDERS``; a missing folder is skipped) and the
    synthetic sets given as ``{layout: folder}`` (``synthetic``, ``synthetic_variety``).
    """
    found = {}
    for layout, folder in DATA_FOLDERS.items():
        root = Path(data_root, folder) if data_root else None
        if root is not None and root.is_dir():
            found[layout] = load_split(layout, root, seed)["test"]
    for layout, folder in (synthetic or {}).items():
        if Path(folder, "index.csv").is_file():
            found[layout] = load_split(layout, folder, seed)["test"]
    return found
