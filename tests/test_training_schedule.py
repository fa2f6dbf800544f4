"""The networks' shared training helpers: learning-rate schedule, best-epoch selection, weight averaging, compiling, bf16."""

import shutil

import pytest
import torch

from facade3d import training
from facade3d.training import BestEpoch, forward_precision, linear_decay, training_module, weight_average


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


def test_the_weight_average_follows_the_network_by_its_decay_weights_and_batchnorm_statistics_alike():
    assert weight_average(torch.nn.Linear(1, 1), 0.0) is None
    with pytest.raises(ValueError, match=r"ema_decay must be in \[0, 1\), got 1"):
        weight_average(torch.nn.Linear(1, 1), 1.0)
    model = torch.nn.Sequential(torch.nn.Linear(1, 1, bias=False), torch.nn.BatchNorm1d(1))
    average = weight_average(model, 0.75)
    model[0].weight.data.fill_(4.0)
    model[1].running_mean.fill_(2.0)
    average.update_parameters(model)  # the first update copies
    model[0].weight.data.fill_(8.0)
    model[1].running_mean.fill_(6.0)
    average.update_parameters(model)
    assert average.module[0].weight.item() == pytest.approx(0.75 * 4 + 0.25 * 8)
    assert average.module[1].running_mean.item() == pytest.approx(0.75 * 2 + 0.25 * 6)
    assert model[0].weight.item() == 8.0  # the network itself is left alone


def test_a_compiled_training_module_computes_what_the_model_does_and_trains_its_parameters():
    if shutil.which(training.cxx_compiler()) is None:
        pytest.skip(f"torch.compile needs the C++ compiler {training.cxx_compiler()!r}, which is not on PATH")
    torch.manual_seed(0)
    model = torch.nn.Sequential(torch.nn.Conv2d(3, 4, 3, padding=1), torch.nn.BatchNorm2d(4), torch.nn.ReLU())
    assert training_module(model, compile=False) is model
    forward, images = training_module(model, compile=True), torch.rand(2, 3, 8, 8)
    with torch.no_grad():
        expected = model(images)
    output = forward(images)
    assert torch.allclose(output, expected, atol=1e-5)
    output.sum().backward()
    assert model[0].weight.grad is not None and model[0].weight.grad.abs().sum() > 0
    assert set(model.state_dict()) == {
        "0.weight",
        "0.bias",
        "1.weight",
        "1.bias",
        "1.running_mean",
        "1.running_var",
        "1.num_batches_tracked",
    }


def test_compiling_without_a_cpp_compiler_is_refused_with_what_to_do(monkeypatch):
    monkeypatch.setattr(training.shutil, "which", lambda name: None)
    monkeypatch.delenv("CXX", raising=False)
    with pytest.raises(RuntimeError, match="needs the C\\+\\+ compiler 'g\\+\\+' on PATH .* set compile: false"):
        training_module(torch.nn.Linear(1, 1), compile=True)


def test_bf16_forward_passes_only_where_the_device_computes_bf16(monkeypatch):
    cpu = torch.device("cpu")
    with forward_precision("fp32", cpu):
        assert not torch.is_autocast_enabled("cpu")
    with pytest.raises(ValueError, match="precision must be one of fp32, bf16, got 'fp16'"):
        forward_precision("fp16", cpu)
    monkeypatch.setattr(training, "native_bf16", lambda device: False)
    with pytest.raises(ValueError, match="would emulate it 10-25x slower than fp32: use precision fp32"):
        forward_precision("bf16", cpu)
    monkeypatch.setattr(training, "native_bf16", lambda device: True)
    layer = torch.nn.Conv2d(3, 4, 3)
    with forward_precision("bf16", cpu):
        out = layer(torch.randn(1, 3, 8, 8))
    assert out.dtype == torch.bfloat16 and layer.weight.dtype == torch.float32  # the weights stay fp32
    assert layer(torch.randn(1, 3, 8, 8)).dtype == torch.float32  # and only the step's forward pass is bf16
