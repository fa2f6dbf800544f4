"""Tiles over a façade and their blending weights."""

import numpy as np

from facade3d.tiles import tent_weights, tile_starts


def test_tiles_are_half_a_tile_apart_and_the_last_is_flush_with_the_end():
    assert tile_starts(256, 256) == [0] and tile_starts(100, 256) == [0]
    assert tile_starts(400, 256) == [0, 128, 144] and tile_starts(512, 256) == [0, 128, 256]
    assert tile_starts(700, 304) == [0, 152, 304, 396]


def test_tent_weights_peak_in_the_middle_and_stay_positive_at_the_edges():
    weights = tent_weights(228, 304)
    assert weights.shape == (228, 304) and weights.min() > 0
    assert np.array_equal(weights, weights[::-1, ::-1])
    assert weights[114, 152] == weights.max() and weights[0, 0] == weights.min()
