"""Class schemes and the real labelled facades (../shared/data; skipped where the folder is absent)."""

from pathlib import Path

import numpy as np
import pytest

from facade3d.classes import CMP, ETRIMS, FACADE, RUEMONGE, labels_from_colours, to_facade_classes
from facade3d.errors import InputError
from facade3d.segment.datasets import SegmentationRecord, load_cmp, load_labelmefacade, load_ruemonge, read_sample, training_records

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason=f"{DATA} not present")


def test_palette_round_trip_and_unknown_colours():
    labels = np.arange(len(CMP.names), dtype=np.uint8).reshape(1, -1)
    assert np.array_equal(labels_from_colours(CMP.colorize(labels), CMP), labels)
    with pytest.raises(ValueError, match=r"colours not in scheme etrims: \[\(1, 2, 3\)\]"):
        labels_from_colours(np.array([[[1, 2, 3]]]), ETRIMS)


def test_mapping_onto_the_3d_classes():
    assert to_facade_classes(np.array([CMP.index("molding"), CMP.index("blind"), CMP.index("balcony")]), CMP).tolist() == [
        FACADE.index("wall"),
        FACADE.index("window"),
        FACADE.index("other"),
    ]
    assert to_facade_classes(np.array([ETRIMS.index("pavement"), ETRIMS.index("car")]), ETRIMS).tolist() == [
        FACADE.index("ground"),
        FACADE.index("other"),
    ]
    assert to_facade_classes(np.array([RUEMONGE.index("roof")]), RUEMONGE).tolist() == [FACADE.index("wall")]


@needs_data
def test_cmp_base_set():
    records = load_cmp(DATA / "cmp_facade_base")
    assert len(records) == 378
    image, labels = read_sample(records[0])
    assert labels.shape == image.shape[:2] and 1 <= labels.min() and labels.max() <= 12


@needs_data
def test_labelmefacade_subset_and_split():
    records, split = load_labelmefacade(DATA / "labelmefacade")
    assert len(records) == 523 and len(split["train"]) == 100 and len(split["test"]) == 423
    assert not set(split["train"]) & set(split["test"])
    image, labels = read_sample(next(r for r in records if r.name == split["train"][0]))
    assert labels.shape == image.shape[:2] and labels.max() <= 8 and (labels == ETRIMS.index("window")).any()


@needs_data
def test_ruemonge_toy():
    records, split = load_ruemonge(DATA / "ruemonge2014_toy")
    assert len(records) == 4 and split == {"train": ["IMG_5717", "IMG_5718"], "test": ["IMG_5504", "IMG_5505"]}
    _, labels = read_sample(records[0])
    assert (labels == RUEMONGE.index("window")).any()


def test_missing_folder_is_named(tmp_path):
    with pytest.raises(InputError, match="dataset folder not found"):
        load_cmp(tmp_path)


def test_training_records_repeat_a_dataset():
    parts = {
        "cmp": {"train": ["c1", "c2"], "val": ["cv"], "test": []},
        "labelmefacade": {"train": ["l1"], "val": [], "test": ["lt"]},
    }
    assert training_records(parts, {}) == ["c1", "c2", "l1"]
    assert training_records(parts, {"labelmefacade": 3}) == ["c1", "c2", "l1", "l1", "l1"]
    with pytest.raises(ValueError, match="ruemonge"):
        training_records(parts, {"ruemonge": 2})


def test_training_records_mark_partial_labels_in_the_training_part_only():
    def record(name, scheme=ETRIMS):
        return SegmentationRecord(name, Path(f"{name}.jpg"), Path(f"{name}.png"), scheme, True)

    parts = {
        "cmp": {"train": [record("c1", CMP)], "val": [], "test": []},
        "labelmefacade": {"train": [record("l1")], "val": [record("lv")], "test": [record("lt")]},
    }
    marked = training_records(parts, {"labelmefacade": 2}, {"labelmefacade": {"building": ["building", "window"]}})
    assert [(r.name, r.partial_labels) for r in marked] == [
        ("c1", ()),
        ("l1", (("building", ("building", "window")),)),
        ("l1", (("building", ("building", "window")),)),
    ]
    assert parts["labelmefacade"]["val"][0].partial_labels == ()
    with pytest.raises(ValueError, match="partial_labels names dataset"):
        training_records(parts, {}, {"ruemonge": {"void": ["sky"]}})
    with pytest.raises(ValueError, match="cmp has no class 'building'"):
        training_records(parts, {}, {"cmp": {"building": ["window"]}})
