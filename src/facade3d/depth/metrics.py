"""Standard single-image depth metrics (Eigen et al. 2014), over valid pixels."""

from __future__ import annotations

import numpy as np


def depth_metrics(prediction: np.ndarray, truth: np.ndarray, valid: np.ndarray | None = None) -> dict[str, float]:
    """AbsRel, RMSE (m), log10, and the delta < 1.25, 1.25^2, 1.25^3 accuracies.

    prediction, truth : same-shape depth maps, metres; pixels where either is
    NaN or <= 0, or where ``valid`` is False, are left out.
    """
    prediction = np.asarray(prediction, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if prediction.shape != truth.shape:
        raise ValueError(f"prediction {prediction.shape} and truth {truth.shape} differ in shape")
    with np.errstate(invalid="ignore"):
        mask = np.isfinite(prediction) & np.isfinite(truth) & (prediction > 0) & (truth > 0)
    if valid is not None:
        mask &= np.asarray(valid, dtype=bool)
    if not mask.any():
        raise ValueError("no pixel has both a predicted and a true depth")
    p, t = prediction[mask], truth[mask]
    ratio = np.maximum(p / t, t / p)
    return {
        "abs_rel": float(np.mean(np.abs(p - t) / t)),
        "rmse_m": float(np.sqrt(np.mean((p - t) ** 2))),
        "log10": float(np.mean(np.abs(np.log10(p) - np.log10(t)))),
        "delta1": float(np.mean(ratio < 1.25)),
        "delta2": float(np.mean(ratio < 1.25**2)),
        "delta3": float(np.mean(ratio < 1.25**3)),
        "pixels": int(mask.sum()),
    }
