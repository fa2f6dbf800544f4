"""The networks' shared training helpers: learning-rate schedule and best-epoch selection."""

import pytest
import torch

from facade3d.training import BestEpoch, linear_decay


def test_linear_decay_falls_over_the_last_share():
    rates = [linear_decay(1.0, 10, 0.5, epoch) for epoch in range(10)]
    assert rates[:5] == [1.0] * 5 and rates[5] == pytest.approx(5 / 6) and rates[-1] == pytest.approx(1 / 6)
    assert linear_decay(1.0, 10, 0.0, 9) == 1.0
    with pytest.raises(ValueError, match="decay_share"):
        linear_decay(1.0, 10, 1.5, 0)


@pytest.mark.parametrize(("lower", "scores", "kept"), [(True, [0.8, 0.5, 0.6], 2), (False, [0.3, 0.5, 0.4], 2), (True, [None, None], 2)])
def test_best_epoch_keeps_the_weights_of_the_best_score(lower, scores, kept):
    model = torch.nn.Linear(1, 1, bias=False)
    best = BestEpoch(lower)
    for epoch, score in enumerate(scores, start=1):
        model.weight.data.fill_(epoch)
        best.offer(epoch, score, model)
    assert best.epoch == kept and best.weights["weight"].item() == kept
    assert best.selected_by("validation score") == ("last epoch" if scores[0] is None else "validation score")
    resumed = BestEpoch(lower, saved=best.saved)  # as a partial training stores it
    model.weight.data.fill_(9)
    resumed.offer(9, None if scores[0] is None else (10.0 if lower else -10.0), model)
    assert resumed.epoch == (9 if scores[0] is None else kept)
