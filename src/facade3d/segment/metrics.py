"""Segmentation scores: confusion matrix, pixel accuracy, per-class and mean IoU (numbers in, numbers out).

Conventions: the confusion matrix has true classes in rows and predicted classes in
columns. The mean IoU averages the classes that occur in the ground truth (a class
that is only predicted still lowers the IoU of the classes it was taken from); a class
absent from both has IoU None. Classes named ``void`` (eTRIMS' "various") keep their
IoU but stay out of the mean, as LabelMeFacade results are usually given (8 classes).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..classes import ClassScheme


def confusion_matrix(truth: np.ndarray, prediction: np.ndarray, classes: int) -> np.ndarray:
    """(classes, classes) int64 counts, row = true class, column = predicted class, of label arrays of equal shape."""
    truth, prediction = np.asarray(truth), np.asarray(prediction)
    if truth.shape != prediction.shape:
        raise ValueError(f"truth {truth.shape} and prediction {prediction.shape} differ in shape")
    truth, prediction = truth.astype(np.int64).ravel(), prediction.astype(np.int64).ravel()
    if truth.size and (min(truth.min(), prediction.min()) < 0 or max(truth.max(), prediction.max()) >= classes):
        raise ValueError(f"labels outside 0..{classes - 1}")
    return np.bincount(truth * classes + prediction, minlength=classes * classes).reshape(classes, classes)


def scores(confusion: np.ndarray, scheme: ClassScheme, void: Sequence[str] = ()) -> dict:
    """Pixel accuracy, ``iou`` {class name: IoU or None}, ``mean_iou`` (classes in the truth, those in
    ``void`` left out of the mean), ``pixels`` per true class."""
    confusion = np.asarray(confusion, dtype=np.int64)
    if confusion.shape != (len(scheme.names),) * 2:
        raise ValueError(f"confusion must be {len(scheme.names)}x{len(scheme.names)} for scheme {scheme.name}, got {confusion.shape}")
    total = confusion.sum()
    hits = np.diag(confusion)
    truth, predicted = confusion.sum(axis=1), confusion.sum(axis=0)
    union = truth + predicted - hits
    iou = {name: (float(hits[i] / union[i]) if union[i] else None) for i, name in enumerate(scheme.names)}
    present = [float(hits[i] / union[i]) for i, name in enumerate(scheme.names) if truth[i] and name not in void]
    return {
        "pixel_accuracy": float(hits.sum() / total) if total else float("nan"),
        "mean_iou": float(np.mean(present)) if present else float("nan"),
        "iou": iou,
        "pixels": {name: int(truth[i]) for i, name in enumerate(scheme.names)},
    }
