"""Fixed train / validation / test splits of named samples, for every dataset the networks learn from."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

SPLITS = ("train", "val", "test")


def split(names: Sequence[str], seed: int, fractions: Sequence[float] = (0.8, 0.1, 0.1)) -> dict[str, list[str]]:
    """Fixed train/val/test split of sample names: ``{"train": [...], "val": [...], "test": [...]}``, each sorted.

    Names are ranked by SHA-256 of ``"<seed>:<name>"`` and cut into consecutive runs of
    ``fractions`` (train, val, test; summing to 1) of the count, rounded by largest
    remainder. So the split depends on the names and the seed only, not on their
    order; the parts are disjoint and cover all names; and adding or removing a name
    moves only a few others across a boundary.
    """
    names = list(names)
    if len(set(names)) != len(names):
        raise ValueError("split: names must be unique")
    fractions = [float(f) for f in fractions]
    if len(fractions) != len(SPLITS) or min(fractions) < 0 or abs(sum(fractions) - 1.0) > 1e-9:
        raise ValueError(f"split: fractions must be 3 non-negative numbers summing to 1, got {fractions}")
    ranked = sorted(names, key=lambda name: (hashlib.sha256(f"{seed}:{name}".encode()).hexdigest(), name))
    exact = np.array(fractions) * len(names)
    counts = np.floor(exact).astype(int)
    remainder = exact - counts
    for k in sorted(range(len(SPLITS)), key=lambda k: -remainder[k])[: len(names) - counts.sum()]:
        counts[k] += 1
    edges = np.concatenate([[0], np.cumsum(counts)])
    return {part: sorted(ranked[edges[k] : edges[k + 1]]) for k, part in enumerate(SPLITS)}
