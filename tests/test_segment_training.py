"""Segmentation training (seeded, resumable, validation picks the epoch), checkpoints, prediction, evaluation, CLI."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from facade3d import training
from facade3d.checkpoint import save_checkpoint
from facade3d.classes import CMP, ETRIMS, target_codes
from facade3d.cli import main
from facade3d.errors import InputError
from facade3d.segment.datasets import SegmentationRecord, load_split
from facade3d.segment.evaluation import evaluate
from facade3d.segment.network import (
    KIND,
    SegmentationSettings,
    Segmenter,
    load_segmenter,
    pix2pix_step,
    predict_labels,
    train_segmentation,
    training_tensors,
    upsample_labels,
)
from facade3d.segment.pix2pix import GANLoss, NLayerDiscriminator, init_weights, palette_targets, to_unit_range
from facade3d.segment.train_data import CropAugment, SegmentationTensors, SquareAugment

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")
TINY = dict(ngf=4, ndf=4, batch_size=2, threads=1)


pytestmark = pytest.mark.usefixtures("one_thread")


def facade(rng: np.random.Generator, width: int = 64, height: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A toy facade: sky above a wall with dark windows and a door (image uint8, eTRIMS labels)."""
    labels = np.full((height, width), ETRIMS.index("building"), np.uint8)
    labels[: height // 5] = ETRIMS.index("sky")
    for x in range(4, width - 10, 14):
        top = int(rng.integers(height // 4, height // 3))
        labels[top : top + 10, x : x + 7] = ETRIMS.index("window")
    labels[-14:, width // 2 : width // 2 + 6] = ETRIMS.index("door")
    image = (ETRIMS.palette[labels].astype(np.int16) + rng.integers(-30, 30, (height, width, 3)) + 60).clip(0, 255).astype(np.uint8)
    return image, labels


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    root = tmp_path_factory.mktemp("facades")
    rng = np.random.default_rng(4)
    out = []
    for i in range(6):
        image, labels = facade(rng)
        Image.fromarray(image).save(root / f"f{i}.png")
        Image.fromarray(labels).save(root / f"f{i}_labels.png")
        out.append(SegmentationRecord(f"f{i}", root / f"f{i}.png", root / f"f{i}_labels.png", ETRIMS, False))
    return out


def tensors(records, augment=True):
    return (
        SegmentationTensors(records[:4], ETRIMS, SquareAugment() if augment else None, seed=3),
        SegmentationTensors(records[4:], ETRIMS),
    )


def test_augmentation_keeps_classes_and_is_seeded(records):
    data = SegmentationTensors(records, ETRIMS, SquareAugment(), seed=3)
    data.set_epoch(2)
    image, labels = data[1]
    assert image.shape == (3, 256, 256) and image.dtype == torch.uint8 and labels.shape == (256, 256) and labels.dtype == torch.int64
    assert set(labels.unique().tolist()) <= set(np.unique(data.sample(1)[1]).tolist())  # nearest: no new classes
    assert all(torch.equal(a, b) for a, b in zip(data[1], data[1]))
    data.set_epoch(3)
    assert not torch.equal(data[1][1], labels)
    plain = SegmentationTensors(records, ETRIMS)[1][1]
    assert torch.equal(plain, torch.from_numpy(upsample_labels(np.asarray(Image.open(records[1].labels)), (256, 256)).astype(np.int64)))
    with pytest.raises(ValueError, match="zoom_range"):
        SquareAugment(zoom_range=(0.0, 1.0))


def test_photometric_augmentation_changes_light_and_colour_only():
    rng = np.random.default_rng(0)
    image = rng.integers(40, 200, (64, 64, 3), dtype=np.uint8)
    labels = rng.integers(0, 3, (64, 64), dtype=np.uint8)
    still = dict(zoom_range=(1.0, 1.0), max_rotation_deg=0.0, max_shift=0.0, hflip_probability=0.0)
    unchanged, same_labels = SquareAugment(**still, brightness=0, contrast=0, saturation=0)(image, labels, np.random.default_rng(1))
    assert np.array_equal(unchanged, image) and np.array_equal(same_labels, labels)
    means = [SquareAugment(**still, contrast=0, saturation=0)(image, labels, np.random.default_rng(k))[0].mean() for k in range(20)]
    assert max(means) / min(means) > 1.2  # brightness within 1 +- 0.3
    muted = rng.integers(100, 160, (64, 64, 3), dtype=np.uint8)  # no channel clips at saturation 1.5
    grey_only = SquareAugment(**still, brightness=0, contrast=0, saturation=0.5)
    out = np.stack([grey_only(muted, labels, np.random.default_rng(k))[0] for k in range(10)]).astype(float)
    grey = muted.astype(float) @ [0.299, 0.587, 0.114]
    assert np.abs(out @ [0.299, 0.587, 0.114] - grey).max() <= 1.0  # saturation keeps each pixel's grey
    assert np.abs(out - muted).max() > 10
    with pytest.raises(ValueError, match="brightness"):
        SquareAugment(brightness=1.5)


@pytest.mark.parametrize("model", ["pix2pix", "unet_ce"])
def test_training_steps_decrease_the_loss_on_a_fixed_batch(records, model):
    torch.manual_seed(0)
    images, labels = next(iter(torch.utils.data.DataLoader(tensors(records, augment=False)[0], batch_size=4)))
    images = to_unit_range(images)
    net = Segmenter(model, ETRIMS, 4)
    init_weights(net)
    optimizer = torch.optim.Adam(net.parameters(), lr=2e-3, betas=(0.5, 0.999))
    if model == "pix2pix":
        discriminator = NLayerDiscriminator(6, 4)
        init_weights(discriminator)
        optimizer_d = torch.optim.Adam(discriminator.parameters(), lr=2e-4, betas=(0.5, 0.999))
        targets = palette_targets(labels, ETRIMS)
        l1 = [pix2pix_step(net, discriminator, optimizer, optimizer_d, GANLoss("vanilla"), images, targets, 100.0)["l1"] for _ in range(8)]
        assert l1[-1] < 0.9 * l1[0]
    else:
        losses = []
        for _ in range(8):
            loss = torch.nn.functional.cross_entropy(net(images), labels)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(loss.item())
        assert losses[-1] < 0.9 * losses[0]


@pytest.mark.parametrize("ema_decay", [0.0, 0.5])
def test_resumed_training_gives_the_uninterrupted_weights(records, tmp_path, monkeypatch, ema_decay):
    settings = SegmentationSettings(model="pix2pix", epochs=2, seed=5, ema_decay=ema_decay, **TINY)
    straight = train_segmentation(*tensors(records), tmp_path / "straight.pt", settings, {"toy": 4})
    calls = {"n": 0}
    original = torch.optim.Adam.step

    def interrupt(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 6:  # 2 steps per epoch, D and G each: stop inside the second epoch
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", interrupt)
    with pytest.raises(KeyboardInterrupt):
        train_segmentation(*tensors(records), tmp_path / "resumed.pt", settings, {"toy": 4})
    monkeypatch.setattr(torch.optim.Adam, "step", original)
    assert (tmp_path / "resumed.pt.partial").exists() and not (tmp_path / "resumed.pt").exists()
    resumed = train_segmentation(*tensors(records), tmp_path / "resumed.pt", settings, {"toy": 4})
    assert not (tmp_path / "resumed.pt.partial").exists()
    assert [h["validation_mean_iou"] for h in straight["history"]] == [h["validation_mean_iou"] for h in resumed["history"]]
    a, payload = load_segmenter(tmp_path / "straight.pt", device=torch.device("cpu"))
    b, _ = load_segmenter(tmp_path / "resumed.pt", device=torch.device("cpu"))
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))
    best = max(straight["history"], key=lambda h: h["validation_mean_iou"])["epoch"]
    assert payload["training"]["selected_epoch"] == straight["selected_epoch"] == best
    assert payload["architecture"] == {
        "model": "pix2pix",
        "ngf": 4,
        "generator": "unet_256",
        "num_downs": 8,
        "norm": "batch",
        "input_size": 256,
        "scheme": "etrims",
        "classes": list(ETRIMS.names),
        "inference": {"mode": "square"},
    }
    assert payload["training"]["data"] == {"toy": 4} and payload["training"]["settings"]["lambda_l1"] == 100.0


def test_a_training_with_a_weight_average_keeps_the_average(records, tmp_path):
    def trained(name, ema_decay):
        settings = SegmentationSettings(model="unet_ce", epochs=1, seed=5, learning_rate=1e-3, ema_decay=ema_decay, **TINY)
        history = train_segmentation(*tensors(records), tmp_path / name, settings, {"toy": 4})["history"]
        model, _ = load_segmenter(tmp_path / name, device=torch.device("cpu"))
        return model.state_dict(), history

    (plain, plain_history), (averaged, averaged_history) = trained("plain.pt", 0.0), trained("averaged.pt", 1 - 1e-9)
    torch.manual_seed(5)  # the training's own seed: its network's initial weights
    initial = Segmenter("unet_ce", ETRIMS, 4)
    init_weights(initial)
    initial = initial.state_dict()
    # Adam's first step moves each weight by at most its learning rate; the average's first update
    # copies the network after it and, at this decay, barely moves after the next step
    name = next(k for k in initial if k.endswith("weight") and initial[k].dim() == 4)
    assert (averaged[name] - initial[name]).abs().max() <= 1e-3 * 1.001
    assert (plain[name] - initial[name]).abs().max() > 1.5e-3
    # the last epoch scores the network itself beside the average it keeps
    assert "network_validation_mean_iou" in averaged_history[-1] and "network_validation_mean_iou" not in plain_history[-1]
    assert averaged_history[-1]["network_validation_mean_iou"] == pytest.approx(plain_history[-1]["validation_mean_iou"])


def test_a_bf16_training_steps_like_the_fp32_one(records, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="precision must be fp32, or bf16 with model unet_ce; got 'bf16' with pix2pix"):
        SegmentationSettings(model="pix2pix", precision="bf16", **TINY)
    monkeypatch.setattr(training, "native_bf16", lambda device: True)  # autocast runs either way; the check is the device's
    histories = {
        precision: train_segmentation(
            *tensors(records),
            tmp_path / f"{precision}.pt",
            SegmentationSettings(model="unet_ce", epochs=1, seed=5, learning_rate=1e-3, precision=precision, **TINY),
            {"toy": 4},
        )["history"]
        for precision in ("fp32", "bf16")
    }
    fp32, bf16 = (histories[p][0]["train_cross_entropy"] for p in ("fp32", "bf16"))
    assert np.isfinite(bf16) and bf16 == pytest.approx(fp32, rel=0.05) and bf16 != fp32


def test_a_partial_run_with_other_settings_is_refused(records, tmp_path):
    settings = SegmentationSettings(model="unet_ce", epochs=1, **TINY)
    torch.save({"settings": {**settings.__dict__, "learning_rate": 0.1}}, tmp_path / "w.pt.partial")
    with pytest.raises(ValueError, match="made with other settings.*delete it"):
        train_segmentation(*tensors(records), tmp_path / "w.pt", settings, {})
    with pytest.raises(ValueError, match="model must be one of pix2pix, unet_ce"):
        SegmentationSettings(model="deeplab")
    with pytest.raises(ValueError, match="train set is in scheme cmp"):
        train_segmentation(SegmentationTensors(records, CMP), None, tmp_path / "x.pt", settings, {})


def test_checkpoint_errors_name_the_problem(tmp_path):
    model = Segmenter("unet_ce", ETRIMS, 4)
    save_checkpoint(tmp_path / "m.pt", KIND, model.config(), model.state_dict(), {})
    with pytest.raises(InputError, match="weights file not found"):
        load_segmenter(tmp_path / "missing.pt")
    with pytest.raises(InputError, match="architecture mismatch: model is 'unet_ce' in the file, 'pix2pix'"):
        load_segmenter(tmp_path / "m.pt", {"model": "pix2pix"})
    payload = torch.load(tmp_path / "m.pt", weights_only=True)
    payload["state_dict"]["generator.model.model.0.weight"] += 1.0
    torch.save(payload, tmp_path / "damaged.pt")
    with pytest.raises(InputError, match="checksum mismatch"):
        load_segmenter(tmp_path / "damaged.pt")
    save_checkpoint(tmp_path / "depth.pt", "fcrn-depth", {}, model.state_dict(), {})
    with pytest.raises(InputError, match="holds a 'fcrn-depth' model, expected 'facade-segmentation'"):
        load_segmenter(tmp_path / "depth.pt", reference=True)
    save_checkpoint(tmp_path / "lying.pt", KIND, {**model.config(), "ngf": 8}, model.state_dict(), {})
    with pytest.raises(InputError, match="weights do not fit the recorded architecture"):
        load_segmenter(tmp_path / "lying.pt")
    loaded, _ = load_segmenter(tmp_path / "m.pt", {"model": "unet_ce", "scheme": "etrims"}, torch.device("cpu"))
    assert not loaded.training


def test_prediction_sizes_and_evaluation(records):
    torch.manual_seed(0)
    model = Segmenter("unet_ce", ETRIMS, 4).eval()
    for shape in ((48, 64, 3), (300, 200, 3)):
        labels = predict_labels(model, np.zeros(shape, np.uint8))
        assert labels.shape == (256, 256) and labels.dtype == np.uint8
    assert upsample_labels(np.array([[1, 2], [3, 4]], np.uint8), (4, 6)).tolist() == [[1, 1, 1, 2, 2, 2]] * 2 + [[3, 3, 3, 4, 4, 4]] * 2
    with pytest.raises(ValueError, match=r"image must be \(h, w, 3\) uint8"):
        predict_labels(model, np.zeros((10, 10), np.uint8))
    result = evaluate(model, records[:2])
    assert result["images"] == 2 and np.sum(result["confusion"]) == 2 * 48 * 64 and 0 <= result["pixel_accuracy"] <= 1
    assert result["mse_rgb_pm1"] == pytest.approx(4 * result["mse_rgb"]) and result["pixels"]["car"] == 0


def write_labelmefacade(root: Path, rng: np.random.Generator) -> None:
    """A tiny folder in LabelMeFacade's layout (images/*.jpg, colour labels/*.png, train.txt, test.txt)."""
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    for i in range(5):
        image, labels = facade(rng)
        Image.fromarray(image).save(root / "images" / f"img{i}.jpg")
        Image.fromarray(ETRIMS.colorize(labels)).save(root / "labels" / f"img{i}.png")
    (root / "train.txt").write_text("".join(f"labels/img{i}.png\n" for i in range(3)))
    (root / "test.txt").write_text("labels/img3.png\nlabels/img4.png\n")


def test_cli_train_segment_and_evaluate(tmp_path, capsys):
    write_labelmefacade(tmp_path / "lmf", np.random.default_rng(2))
    weights = tmp_path / "w.pt"
    assert (
        main(
            [
                "train-segmentation",
                "--data",
                "labelmefacade",
                str(tmp_path / "lmf"),
                "--repeat",
                "labelmefacade",
                "2",
                "--partial-label",
                "labelmefacade",
                "building",
                "building,window",
                "--weights",
                str(weights),
                "--model",
                "unet_ce",
                "--ngf",
                "4",
                "--epochs",
                "1",
                "--batch-size",
                "2",
                "--threads",
                "1",
                "--device",
                "cpu",
            ]
        )
        == 0
    )
    assert weights.is_file() and Path(str(weights) + ".json").is_file()
    data = json.loads(Path(str(weights) + ".json").read_text())["training"]["data"]
    assert data["repeat"] == {"labelmefacade": 2} and data["datasets"]["labelmefacade"]["test"] == 2
    assert data["partial_labels"] == {"labelmefacade": {"building": ["building", "window"]}}
    assert main(["segment", str(tmp_path / "lmf" / "images" / "img3.jpg"), "--weights", str(weights), "--out", str(tmp_path / "out")]) == 0
    labels = np.array(Image.open(tmp_path / "out" / "img3_labels.png"))
    full = np.array(Image.open(tmp_path / "out" / "img3_labels_full.png"))
    assert labels.shape == (256, 256) and full.shape == (48, 64) and labels.max() < 9
    assert np.array(Image.open(tmp_path / "out" / "img3_labels_rgb.png")).shape == (256, 256, 3)
    capsys.readouterr()
    assert (
        main(
            [
                "eval-segmentation",
                "--dataset",
                str(tmp_path / "lmf"),
                "--layout",
                "labelmefacade",
                "--weights",
                str(weights),
                "--json",
                str(tmp_path / "scores.json"),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    header, row = printed.splitlines()[0], printed.splitlines()[2]
    assert header.split()[:5] == ["test", "split", "images", "pixel", "acc."] and "window" in header
    assert row.split()[:2] == ["labelmefacade", "2"]
    scores = json.loads((tmp_path / "scores.json").read_text())
    assert scores["results"]["labelmefacade"]["images"] == 2 and set(scores["results"]["labelmefacade"]["iou"]) == set(ETRIMS.names)
    assert scores["mirror"] is True
    single = ["eval-segmentation", "--dataset", str(tmp_path / "lmf"), "--layout", "labelmefacade", "--weights", str(weights)]
    assert main([*single, "--no-mirror", "--json", str(tmp_path / "single.json")]) == 0
    assert json.loads((tmp_path / "single.json").read_text())["mirror"] is False
    assert main(["segment", "x.jpg", "--weights", str(tmp_path / "none.pt")]) == 2
    assert "weights file not found" in capsys.readouterr().err


def test_training_tensors_repeat_a_dataset_and_follow_the_input_shape(tmp_path):
    write_labelmefacade(tmp_path / "lmf", np.random.default_rng(2))
    parts = load_split("labelmefacade", tmp_path / "lmf", 7)
    train, validation, record = training_tensors(
        {"labelmefacade": tmp_path / "lmf"}, SegmentationSettings(seed=7, repeat={"labelmefacade": 3})
    )
    assert len(train) == 3 * len(parts["train"]) and isinstance(train.augment, SquareAugment)
    assert (validation is None) == (not parts["val"]) and record["datasets"]["labelmefacade"]["train"] == len(parts["train"])
    assert record["repeat"] == {"labelmefacade": 3} and record["split_seed"] == 7
    native, _, _ = training_tensors({"labelmefacade": tmp_path / "lmf"}, SegmentationSettings(short_side=256))
    assert isinstance(native.augment, CropAugment) and native.short_side == 256
    with pytest.raises(ValueError, match="repeat names dataset"):
        training_tensors({"labelmefacade": tmp_path / "lmf"}, SegmentationSettings(repeat={"cmp": 2}))


def test_partial_labels_become_a_set_code_in_training_only(tmp_path):
    write_labelmefacade(tmp_path / "lmf", np.random.default_rng(2))
    opening = ["building", "window", "door"]
    settings = SegmentationSettings(seed=7, partial_labels={"labelmefacade": {"building": opening}})
    train, _, record = training_tensors({"labelmefacade": tmp_path / "lmf"}, settings)
    assert record["partial_labels"] == {"labelmefacade": {"building": opening}}
    code = len(target_codes(ETRIMS)[1])  # the first code after the global sets
    assert train.sets.shape[0] == code + 1 and train.sets[code].nonzero()[0].tolist() == sorted(ETRIMS.index(c) for c in opening)
    codes = train.sample(0)[1]
    assert (codes == code).any() and not (codes == ETRIMS.index("building")).any()
    held_out = SegmentationTensors(load_split("labelmefacade", tmp_path / "lmf", 7)["test"], ETRIMS)  # as drawn
    assert (held_out.sample(0)[1] == ETRIMS.index("building")).any() and held_out.sets.shape[0] == code
    with pytest.raises(ValueError, match="no class 'windows' in scheme etrims"):
        training_tensors(
            {"labelmefacade": tmp_path / "lmf"}, SegmentationSettings(partial_labels={"labelmefacade": {"building": ["windows"]}})
        )
    with pytest.raises(ValueError, match="partial_labels must map"):
        SegmentationSettings(partial_labels={"labelmefacade": ["building"]})


def test_synthetic_training_set_rectified_onto_the_wall(tmp_path):
    from facade3d.synth.training import generate_training_set

    generate_training_set(tmp_path, count=2, width=96, height=72, seed=3)
    split = load_split("synthetic", tmp_path)
    records = split["train"] + split["val"] + split["test"]
    assert 0 < len(records) <= 2 and all(r.corners and r.scheme is ETRIMS for r in records)
    image, labels = SegmentationTensors(records, ETRIMS)[0]
    counts = np.bincount(labels.numpy().ravel(), minlength=len(ETRIMS.names))
    assert image.shape == (3, 256, 256) and counts.argmax() == ETRIMS.index("building")
    assert counts[ETRIMS.index("sky")] < 0.01 * counts.sum()  # the wall fills the rectified view (sky covers ~half the photo)
    (tmp_path / "index.csv").write_text("id,image\n1,a.png\n")
    with pytest.raises(InputError, match="missing column.*labels"):
        load_split("synthetic", tmp_path)


@needs_data
def test_fixed_splits_of_the_real_datasets():
    lmf = load_split("labelmefacade", DATA / "labelmefacade")
    assert [len(lmf[p]) for p in ("train", "val", "test")] == [90, 10, 423]
    cmp = load_split("cmp", DATA / "cmp_facade_base")
    assert [len(cmp[p]) for p in ("train", "val", "test")] == [302, 38, 38]
    for split in (lmf, cmp):
        names = [set(r.name for r in split[p]) for p in ("train", "val", "test")]
        assert not (names[0] & names[1] or names[0] & names[2] or names[1] & names[2])
    assert [r.name for r in load_split("cmp", DATA / "cmp_facade_base")["test"]] == [r.name for r in cmp["test"]]
    assert load_split("cmp", DATA / "cmp_facade_base", seed=1)["test"] != cmp["test"]
    rue = load_split("ruemonge", DATA / "ruemonge2014_toy")
    assert [r.name for r in rue["test"]] == ["IMG_5504", "IMG_5505"] and len(rue["train"]) + len(rue["val"]) == 2
    tensors = SegmentationTensors(cmp["test"][:1], ETRIMS)
    background = int(target_codes(CMP)[0][CMP.index("background")])  # the set: whatever is not facade
    assert set(tensors[0][1].unique().tolist()) <= {ETRIMS.index(n) for n in ("various", "building", "window", "door")} | {background}
    assert tensors.sets[background].sum() == 6 and tensors.sets[background][ETRIMS.index("sky")]
