"""Native-aspect segmentation: partial labels, class weights, crops, tiles, the LR schedule, shipped checkpoints."""

import json

import numpy as np
import pytest
import torch
from test_segment_training import records  # noqa: F401  (fixture)

from facade3d.checkpoint import load_checkpoint, save_checkpoint, ship_checkpoint
from facade3d.classes import CMP, ETRIMS, RUEMONGE, target_codes
from facade3d.errors import InputError, InputErrors
from facade3d.models import check_brought_weights
from facade3d.segment.network import (
    KIND,
    SegmentationSettings,
    Segmenter,
    load_segmenter,
    partial_label_loss,
    predict,
    train_segmentation,
)
from facade3d.segment.pix2pix import to_unit_range
from facade3d.segment.train_data import CropAugment, SegmentationTensors

pytestmark = pytest.mark.usefixtures("one_thread")


def test_ambiguous_classes_become_sets_of_etrims_classes():
    table, sets = target_codes(CMP)
    background = table[CMP.index("background")]
    assert background >= len(ETRIMS.names)
    assert {ETRIMS.names[i] for i in np.flatnonzero(sets[background])} == {"various", "car", "pavement", "road", "sky", "vegetation"}
    assert table[CMP.index("window")] == table[CMP.index("blind")] == ETRIMS.index("window")
    assert table[CMP.index("balcony")] == ETRIMS.index("various")
    rue_table, rue_sets = target_codes(RUEMONGE)
    assert rue_sets[rue_table[RUEMONGE.index("void")]].all() and (rue_sets == sets).all()  # one code list for every source
    etrims_table, _ = target_codes(ETRIMS)
    assert etrims_table.tolist() == list(range(len(ETRIMS.names)))


def test_partial_label_loss_is_cross_entropy_on_single_classes_and_free_on_a_full_set():
    torch.manual_seed(0)
    logits = torch.randn(2, 9, 5, 7)
    sets = torch.from_numpy(target_codes(CMP)[1])
    codes = torch.randint(0, 9, (2, 5, 7))
    assert partial_label_loss(logits, codes, sets).item() == pytest.approx(
        torch.nn.functional.cross_entropy(logits, codes).item(), rel=1e-6
    )
    weights = torch.rand(len(sets)) + 0.5
    expected = torch.nn.functional.cross_entropy(logits, codes, weight=weights[:9]).item()
    assert partial_label_loss(logits, codes, sets, weights).item() == pytest.approx(expected, rel=1e-5)
    everything = torch.full((2, 5, 7), int(np.flatnonzero(sets.all(dim=1).numpy())[0]))
    assert partial_label_loss(logits, everything, sets).item() == pytest.approx(0.0, abs=1e-6)
    background = int(target_codes(CMP)[0][CMP.index("background")])
    set_loss = partial_label_loss(logits, torch.full((2, 5, 7), background), sets).item()
    assert 0 < set_loss < partial_label_loss(logits, torch.full((2, 5, 7), ETRIMS.index("sky")), sets).item()


def test_median_frequency_weights_favour_rare_classes(records):  # noqa: F811
    weights = SegmentationTensors(records, ETRIMS).class_weights()
    assert weights[ETRIMS.index("door")] > weights[ETRIMS.index("window")] > weights[ETRIMS.index("building")]
    assert weights[ETRIMS.index("car")] == 1.0 and weights.max() <= 10.0  # absent: neutral


def test_crops_keep_the_classes_and_are_seeded():
    labels = np.zeros((288, 600), np.uint8)
    labels[:, 300:] = 3
    image = np.dstack([labels * 60] * 3).astype(np.uint8)
    augment = CropAugment(max_rotation_deg=0.0, brightness=0, contrast=0, saturation=0)
    crops = [augment(image, labels, np.random.default_rng(k)) for k in range(12)]
    assert all(c[0].shape == (256, 256, 3) and c[1].shape == (256, 256) for c in crops)
    assert all(set(np.unique(c[1])) <= {0, 3} for c in crops)
    assert {tuple(np.unique(c[1])) for c in crops} >= {(0,), (0, 3)}  # crops land in different places
    first = augment(image, labels, np.random.default_rng(5))
    again = augment(image, labels, np.random.default_rng(5))
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    # image and labels stay registered: where the label says 3 the image is bright
    crop_image, crop_labels = next(c for c in crops if len(np.unique(c[1])) == 2)
    assert (crop_image[..., 0][crop_labels == 3] > 90).mean() > 0.98 and (crop_image[..., 0][crop_labels == 0] < 90).mean() > 0.98
    with pytest.raises(ValueError, match="scale_range"):
        CropAugment(scale_range=(1.2, 1.0))


def test_tiles_cover_the_facade_and_prediction_keeps_the_aspect():
    torch.manual_seed(0)
    model = Segmenter("unet_ce", ETRIMS, 4, short_side=288).eval()
    labels, colours = predict(model, np.zeros((500, 1000, 3), np.uint8))
    assert labels.shape == (288, 576) and colours.shape == (288, 576, 3)
    assert predict(model, np.zeros((1000, 400, 3), np.uint8))[0].shape == (720, 288)
    square = Segmenter("unet_ce", ETRIMS, 4).eval()
    assert predict(square, np.zeros((500, 1000, 3), np.uint8))[0].shape == (256, 256)


def test_tiled_prediction_equals_the_network_on_a_single_tile():
    torch.manual_seed(1)
    model = Segmenter("unet_ce", ETRIMS, 4, short_side=256).eval()
    image = np.random.default_rng(0).integers(0, 255, (256, 256, 3), dtype=np.uint8)
    with torch.no_grad():
        direct = model(to_unit_range(torch.from_numpy(image.transpose(2, 0, 1).copy())[None])).argmax(1)[0].numpy()
    assert (predict(model, image, mirror=False)[0] == direct).mean() > 0.999  # softmax then log: argmax ties may flip


def test_mirrored_prediction_treats_a_facade_and_its_mirror_image_alike():
    torch.manual_seed(2)
    model = Segmenter("unet_ce", ETRIMS, 4, short_side=288).eval()
    image = np.random.default_rng(1).integers(0, 255, (288, 512, 3), dtype=np.uint8)  # tiles placed symmetrically
    labels = predict(model, image)[0]
    assert (predict(model, image[:, ::-1].copy())[0] == labels[:, ::-1]).mean() > 0.999
    assert (predict(model, image[:, ::-1].copy(), mirror=False)[0] == labels[:, ::-1]).mean() < 0.99


def test_learning_rate_falls_linearly_over_the_decay_share():
    settings = SegmentationSettings(model="unet_ce", epochs=10, learning_rate=1.0, decay_share=0.5)
    rates = [settings.learning_rate_at(e) for e in range(10)]
    assert rates[:5] == [1.0] * 5 and rates[5:] == pytest.approx([5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6])
    assert SegmentationSettings(model="unet_ce", epochs=10).learning_rate_at(9) == SegmentationSettings().learning_rate
    with pytest.raises(ValueError, match="decay_share"):
        SegmentationSettings(decay_share=1.5)
    with pytest.raises(ValueError, match="short_side"):
        SegmentationSettings(short_side=100)


@pytest.fixture(scope="module")
def native_checkpoint(records, tmp_path_factory):  # noqa: F811
    path = tmp_path_factory.mktemp("native") / "seg.pt"
    settings = SegmentationSettings(
        model="unet_ce", ngf=4, epochs=2, batch_size=2, threads=1, short_side=256, class_weighting="median_frequency", decay_share=0.5
    )
    train = SegmentationTensors(records[:4], ETRIMS, CropAugment(), seed=3, short_side=256)
    validation = SegmentationTensors(records[4:], ETRIMS, short_side=256)
    result = train_segmentation(train, validation, path, settings, {"test": True})
    assert [h["learning_rate"] for h in result["history"]] == [settings.learning_rate, settings.learning_rate / 2]
    return path


def test_native_training_records_its_inference_and_loads_so(native_checkpoint, records):  # noqa: F811
    model, payload = load_segmenter(native_checkpoint)
    inference = payload["architecture"]["inference"]
    assert {k: inference[k] for k in ("mode", "short_side", "tile", "stride")} == {
        "mode": "tiles",
        "short_side": 256,
        "tile": 256,
        "stride": 128,
    }
    assert model.short_side == 256 and model.class_weights == inference["class_weights"] and len(model.class_weights) == 9
    settings = SegmentationSettings(model="unet_ce", ngf=4, epochs=1, threads=1, short_side=256)
    with pytest.raises(ValueError, match="need a CropAugment"):
        train_segmentation(SegmentationTensors(records, ETRIMS, short_side=256), None, native_checkpoint.parent / "x.pt", settings, {})
    with pytest.raises(ValueError, match="short_side is 256, the training samples' None"):
        train_segmentation(SegmentationTensors(records, ETRIMS), None, native_checkpoint.parent / "x.pt", settings, {})


def test_shipped_checkpoint_is_float16_with_provenance_and_predicts_the_same(native_checkpoint, tmp_path):
    shipped = tmp_path / "segmentation-v9.pt"
    summary = ship_checkpoint(native_checkpoint, KIND, shipped, {"version": "segmentation-v9", "test_scores": {"x": 1}})
    payload = torch.load(shipped, weights_only=True)
    floats = [t for t in payload["state_dict"].values() if t.is_floating_point()]
    assert floats and all(t.dtype == torch.float16 for t in floats)
    sidecar = json.loads((tmp_path / "segmentation-v9.pt.json").read_text())
    assert sidecar["training"]["provenance"]["test_scores"] == {"x": 1} and sidecar["file_sha256"] == summary["file_sha256"]
    original, _ = load_segmenter(native_checkpoint)
    small, _ = load_segmenter(shipped)
    image = np.random.default_rng(2).integers(0, 255, (300, 420, 3), dtype=np.uint8)
    agree = (predict(original, image)[0] == predict(small, image)[0]).mean()
    assert agree > 0.99


def test_brought_weights_are_refused_before_any_facade(native_checkpoint, tmp_path):
    shipped = tmp_path / "seg.pt"
    ship_checkpoint(native_checkpoint, KIND, shipped, {})
    found = check_brought_weights(segmentation=shipped)
    assert found["segmentation"]["kind"] == KIND
    before = shipped.read_bytes()
    with pytest.raises(InputErrors, match="holds a 'facade-segmentation' model, expected 'fcrn-depth'"):
        check_brought_weights(segmentation=shipped, depth=shipped)
    assert shipped.read_bytes() == before  # a check never writes the brought file
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(before[: len(before) // 2])
    with pytest.raises(InputErrors, match="truncated.pt: not a readable"):
        check_brought_weights(segmentation=truncated)
    sidecar = tmp_path / "seg.pt.json"
    provenance = json.loads(sidecar.read_text())
    sidecar.write_text(json.dumps({**provenance, "sha256": "0" * 64}))
    with pytest.raises(InputError, match="not those its provenance seg.pt.json describes"):
        load_checkpoint(shipped, KIND)
    sidecar.write_text(json.dumps({**provenance, "file_sha256": "0" * 64}))
    with pytest.raises(InputError, match="file's sha256 is not"):
        load_checkpoint(shipped, KIND)


def test_class_weights_are_divided_out_at_the_decision(tmp_path):
    """A pixel the network finds 60 % building / 40 % sky. Trained with building weighted 4 (and sky
    1) it over-calls building by that factor: with the weights divided out, 0.6 / 4 < 0.4 is sky."""
    model = Segmenter("unet_ce", ETRIMS, 4, class_weights=[1.0] * 9)
    logits = torch.full((1, 9, 1, 1), -20.0)
    logits[0, ETRIMS.index("building")] = np.log(0.6)
    logits[0, ETRIMS.index("sky")] = np.log(0.4)
    assert model.classes(logits).item() == ETRIMS.index("building")
    weights = [1.0] * 9
    weights[ETRIMS.index("building")] = 4.0  # building was up-weighted: the network over-calls it
    model.class_weights = weights
    assert model.classes(logits).item() == ETRIMS.index("sky")
    config = model.config()
    assert config["inference"]["class_weights"] == weights
    save_checkpoint(tmp_path / "w.pt", KIND, config, model.state_dict(), {})
    loaded, _ = load_segmenter(tmp_path / "w.pt")
    assert loaded.class_weights == weights and loaded.classes(logits).item() == ETRIMS.index("sky")
