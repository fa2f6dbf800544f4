"""Statistics of deviations: count, mean, RMS, median, 95th percentile, maximum (metres)."""

from __future__ import annotations

import numpy as np

STATISTICS = ("count", "mean_m", "rms_m", "median_m", "p95_m", "max_m")


def deviation_stats(values: np.ndarray, signed: bool = False) -> dict:
    """count, mean, RMS, median, 95th percentile and max of |values| (metres); with ``signed`` also
    the signed mean. None for every statistic of an empty array; non-finite values are not counted."""
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    magnitude = np.abs(values)
    stats = {"count": int(len(values))}
    empty = not len(values)
    stats["mean_m"] = None if empty else float(magnitude.mean())
    stats["rms_m"] = None if empty else float(np.sqrt(np.mean(values**2)))
    stats["median_m"] = None if empty else float(np.median(magnitude))
    stats["p95_m"] = None if empty else float(np.percentile(magnitude, 95))
    stats["max_m"] = None if empty else float(magnitude.max())
    if signed:
        stats["signed_mean_m"] = None if empty else float(values.mean())
    return stats
