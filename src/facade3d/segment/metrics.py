"""Segmentation scores: confusion matrix, pixel accuracy, per-class and mean IoU, colour MSE.

Conventions: the confusion matrix has true classes in rows and predicted classes in
columns. The mean IoU averages the classes that occur in the ground truth (a class
that is only predicted still lowers the IoU of the classes it was taken from); a class
absent from both has IoU None. Scores are on the labels' full resolution: predictions
on the 256x256 grid are up-sampled with nearest neighbour to each photo's size.

Colour MSE (the paper reports 0.7185 on eTRIMS without saying the scale): mean over
pixels and channels of the squared difference between the colour image the network
paints (pix2pix: its Tanh output; unet_ce: the palette colour of its classes) and the
true palette image, on the 256x256 grid, with colours in [0, 1] (``mse_rgb``). Values on
the other usual scales follow: x4 for [-1, 1] (the generator's range), x65025 for [0, 255].
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from ..classes import ClassScheme, to_scheme

log = logging.getLogger(__name__)


def confusion_matrix(truth: np.ndarray, prediction: np.ndarray, classes: int) -> np.ndarray:
    """(classes, classes) int64 counts, row = true class, column = predicted class, of label arrays of equal shape."""
    truth, prediction = np.asarray(truth), np.asarray(prediction)
    if truth.shape != prediction.shape:
        raise ValueError(f"truth {truth.shape} and prediction {prediction.shape} differ in shape")
    truth, prediction = truth.astype(np.int64).ravel(), prediction.astype(np.int64).ravel()
    if truth.size and (min(truth.min(), prediction.min()) < 0 or max(truth.max(), prediction.max()) >= classes):
        raise ValueError(f"labels outside 0..{classes - 1}")
    return np.bincount(truth * classes + prediction, minlength=classes * classes).reshape(classes, classes)


def scores(confusion: np.ndarray, scheme: ClassScheme) -> dict:
    """Pixel accuracy, ``iou`` {class name: IoU or None}, ``mean_iou`` (classes in the truth), ``pixels`` per true class."""
    confusion = np.asarray(confusion, dtype=np.int64)
    if confusion.shape != (len(scheme.names),) * 2:
        raise ValueError(f"confusion must be {len(scheme.names)}x{len(scheme.names)} for scheme {scheme.name}, got {confusion.shape}")
    total = confusion.sum()
    hits = np.diag(confusion)
    truth, predicted = confusion.sum(axis=1), confusion.sum(axis=0)
    union = truth + predicted - hits
    iou = {name: (float(hits[i] / union[i]) if union[i] else None) for i, name in enumerate(scheme.names)}
    present = [float(hits[i] / union[i]) for i in range(len(scheme.names)) if truth[i]]
    return {
        "pixel_accuracy": float(hits.sum() / total) if total else float("nan"),
        "mean_iou": float(np.mean(present)) if present else float("nan"),
        "iou": iou,
        "pixels": {name: int(truth[i]) for i, name in enumerate(scheme.names)},
    }


def evaluate(model, records: Sequence, max_images: int | None = None) -> dict:
    """Scores of ``model`` (:class:`~.network.Segmenter`) on dataset records (labels mapped to the model's scheme).

    Returns :func:`scores` plus ``confusion`` (list of rows), ``mse_rgb`` (colours in [0, 1], see the
    module docstring), ``mse_rgb_pm1`` (the same on [-1, 1]), ``images`` and ``scheme``.
    """
    from .datasets import read_sample
    from .network import predict, upsample_labels
    from .train_data import resize_labels

    records = list(records)[:max_images]
    if not records:
        raise ValueError("evaluate: no records")
    scheme = model.scheme
    classes = len(scheme.names)
    confusion = np.zeros((classes, classes), dtype=np.int64)
    squared, count = 0.0, 0
    for k, record in enumerate(records):
        image, labels = read_sample(record)
        labels = to_scheme(labels, record.scheme, scheme)
        predicted, colours = predict(model, image)
        confusion += confusion_matrix(labels, upsample_labels(predicted, labels.shape), classes)
        truth = scheme.palette[resize_labels(labels, predicted.shape)].astype(np.float32) / 255.0
        squared += float(((colours - truth) ** 2).sum())
        count += truth.size
        if k % 50 == 0:
            log.info("evaluated %d/%d images", k + 1, len(records))
    result = scores(confusion, scheme)
    mse = squared / count
    return {**result, "mse_rgb": mse, "mse_rgb_pm1": 4.0 * mse, "confusion": confusion.tolist(), "images": len(records), "scheme": scheme.name}
