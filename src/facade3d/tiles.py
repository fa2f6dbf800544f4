"""Half-overlapping tiles over an image larger than a network's input, and the weights that blend them.

Both networks run on fixed-size tiles (segmentation 256x256, depth the paper's 304x228): a
façade is covered by tiles half a tile apart, the last one flush with the far edge, and each
pixel's output is the average of the tiles over it weighted by :func:`tent_weights` (a tile's
border, where the network saw the least context, counts least).
"""

from __future__ import annotations

import numpy as np


def tile_starts(length: int, tile: int) -> list[int]:
    """Starts of ``tile``-long windows half a tile apart that cover 0..length (the last one flush with the end)."""
    if length <= tile:
        return [0]
    starts = list(range(0, length - tile, tile // 2))
    return [*starts, length - tile]


def tent_weights(height: int, width: int) -> np.ndarray:
    """Blending weights (height, width) float32 of one tile: highest in the middle, small but positive at the edges."""

    def tent(length: int) -> np.ndarray:
        return np.minimum(np.arange(length) + 1, length - np.arange(length)).astype(np.float32)

    return np.outer(tent(height), tent(width))
