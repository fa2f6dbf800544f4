"""Learning-rate schedule shared by the networks' trainings."""

from __future__ import annotations


def linear_decay(learning_rate: float, epochs: int, decay_share: float, epoch: int) -> float:
    """The reference pix2pix schedule: ``learning_rate``, then a linear fall towards 0 over the last
    ``decay_share`` of ``epochs`` (``epoch`` counted from 0)."""
    if not 0 <= decay_share <= 1:
        raise ValueError(f"decay_share must be in [0, 1], got {decay_share}")
    decay = round(epochs * decay_share)
    if decay == 0:
        return learning_rate
    return learning_rate * min(1.0, (epochs - epoch) / (decay + 1))
