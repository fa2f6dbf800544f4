"""FCRN training (seeded, resumable), checkpoints (checksum, architecture) and prediction."""

import numpy as np
import pytest
import torch

from facade3d import training
from facade3d.checkpoint import load_checkpoint, save_checkpoint
from facade3d.depth.datasets import DepthAugment, TorchDepthDataset, load_synthetic
from facade3d.depth.fcrn import FCRN
from facade3d.depth.network import TrainingSettings, load_fcrn, predict_depth, train_fcrn
from facade3d.errors import InputError
from facade3d.synth.training import generate_training_set

SIZE, TARGET = (64, 80), (32, 48)


@pytest.fixture(scope="module")
def tiny_set(tmp_path_factory):
    root = tmp_path_factory.mktemp("train")
    generate_training_set(root, count=6, width=96, height=72, seed=3)
    return load_synthetic(root)


def datasets(tiny_set):
    train = TorchDepthDataset(tiny_set, DepthAugment(SIZE), seed=1, size=SIZE, target_size=TARGET)
    return train, TorchDepthDataset(tiny_set, None, size=SIZE, target_size=TARGET)


def test_a_partial_run_with_other_settings_is_not_resumed(tiny_set, tmp_path):
    settings = TrainingSettings(resnet_depth=18, epochs=2, batch_size=2, seed=5)
    other = TrainingSettings(**{**settings.__dict__, "learning_rate": 0.1})
    torch.save({"settings": other.__dict__}, tmp_path / "w.pt.partial")
    with pytest.raises(ValueError, match="made with other settings.*delete it"):
        train_fcrn(*datasets(tiny_set), tmp_path / "w.pt", settings, {}, torch.device("cpu"))


@pytest.mark.parametrize("ema_decay", [0.0, 0.5])
def test_resume_continues_from_the_partial_file(tiny_set, tmp_path, monkeypatch, ema_decay):
    settings = TrainingSettings(resnet_depth=18, epochs=2, batch_size=2, learning_rate=1e-3, seed=5, threads=2, ema_decay=ema_decay)
    train_fcrn(*datasets(tiny_set), tmp_path / "straight.pt", settings, {}, torch.device("cpu"))
    calls = {"n": 0}
    original = torch.optim.Adam.step

    def interrupt(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:  # 3 steps per epoch: stop in the second epoch
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", interrupt)
    with pytest.raises(KeyboardInterrupt):
        train_fcrn(*datasets(tiny_set), tmp_path / "resumed.pt", settings, {}, torch.device("cpu"))
    monkeypatch.setattr(torch.optim.Adam, "step", original)
    assert (tmp_path / "resumed.pt.partial").exists() and not (tmp_path / "resumed.pt").exists()
    train_fcrn(*datasets(tiny_set), tmp_path / "resumed.pt", settings, {}, torch.device("cpu"))
    straight = load_checkpoint(tmp_path / "straight.pt", "fcrn-depth")
    assert straight["training"]["history"][-1]["epoch"] == 2 and straight["target"] == "relative"
    a = straight["state_dict"]
    b = load_checkpoint(tmp_path / "resumed.pt", "fcrn-depth")["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_training_with_a_weight_average_keeps_the_average(tiny_set, tmp_path):
    def trained(name, ema_decay):
        settings = TrainingSettings(resnet_depth=18, epochs=1, batch_size=2, learning_rate=1e-3, seed=5, threads=2, ema_decay=ema_decay)
        train_fcrn(*datasets(tiny_set), tmp_path / name, settings, {}, torch.device("cpu"))
        return load_checkpoint(tmp_path / name, "fcrn-depth")["state_dict"]["encoder.conv1.weight"]

    torch.manual_seed(5)  # the training's own seed: its network's initial weights
    initial = FCRN(18).state_dict()["encoder.conv1.weight"]
    plain, averaged = trained("plain.pt", 0.0), trained("averaged.pt", 1 - 1e-9)
    # Adam's first step moves each weight by at most its learning rate; the average's first
    # update copies the network after it and, at this decay, barely moves after the 2 more steps
    assert (averaged - initial).abs().max() <= 1e-3 * 1.001
    assert (plain - initial).abs().max() > 2e-3


def test_checkpoint_errors_name_the_problem(tmp_path):
    model = torch.nn.Linear(2, 1)
    save_checkpoint(tmp_path / "m.pt", "fcrn-depth", {"resnet_depth": 18}, model.state_dict(), {})
    with pytest.raises(InputError, match="architecture mismatch: resnet_depth is 18 in the file, 50"):
        load_checkpoint(tmp_path / "m.pt", "fcrn-depth", {"resnet_depth": 50})
    with pytest.raises(InputError, match="holds a 'fcrn-depth' model, expected 'pix2pix'"):
        load_checkpoint(tmp_path / "m.pt", "pix2pix")
    payload = torch.load(tmp_path / "m.pt", weights_only=True)
    payload["state_dict"]["weight"] += 1.0
    torch.save(payload, tmp_path / "damaged.pt")
    with pytest.raises(InputError, match="checksum mismatch"):
        load_checkpoint(tmp_path / "damaged.pt", "fcrn-depth")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="junk.pt: not a readable checkpoint"):
        load_checkpoint(tmp_path / "junk.pt", "fcrn-depth")


def test_predict_depth_sizes(tmp_path):
    from facade3d.depth.fcrn import FCRN

    model = FCRN(18)
    save_checkpoint(tmp_path / "w.pt", "fcrn-depth", model.config(), model.state_dict(), {})
    loaded, _ = load_fcrn(tmp_path / "w.pt", resnet_depth=18, device=torch.device("cpu"))
    image = np.random.default_rng(0).integers(0, 255, (300, 400, 3), dtype=np.uint8)
    assert predict_depth(loaded, image).shape == (300, 400)
    assert predict_depth(loaded, image, (256, 256)).dtype == np.float32
    with pytest.raises(InputError, match="architecture mismatch"):
        load_fcrn(tmp_path / "w.pt", resnet_depth=50)


def test_a_bf16_training_steps_like_the_fp32_one(tiny_set, tmp_path, monkeypatch):
    monkeypatch.setattr(training, "native_bf16", lambda device: True)  # autocast runs either way; the check is the device's
    losses = {}
    for precision in ("fp32", "bf16"):
        settings = TrainingSettings(resnet_depth=18, epochs=1, batch_size=2, learning_rate=1e-3, seed=5, threads=2, precision=precision)
        history = train_fcrn(*datasets(tiny_set), tmp_path / f"{precision}.pt", settings, {}, torch.device("cpu"))["history"]
        losses[precision] = history[0]["train_berhu"]
    assert np.isfinite(losses["bf16"]) and losses["bf16"] == pytest.approx(losses["fp32"], rel=0.1) and losses["bf16"] != losses["fp32"]
    monkeypatch.setattr(training, "native_bf16", lambda device: False)
    with pytest.raises(ValueError, match="precision bf16 needs a device that computes bfloat16 in hardware"):
        train_fcrn(*datasets(tiny_set), tmp_path / "refused.pt", TrainingSettings(epochs=1, precision="bf16"), {}, torch.device("cpu"))
    assert not (tmp_path / "refused.pt").exists() and not (tmp_path / "refused.pt.partial").exists()
