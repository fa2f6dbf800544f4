"""The randomized training set: shapes, exact labels/depth agreement, determinism."""

import hashlib

import numpy as np
import pandas as pd
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.synth.training import generate_training_set


def digest(folder):
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_training_set(tmp_path):
    index = generate_training_set(tmp_path / "a", count=4, width=96, height=72, seed=5)
    assert list(index["id"]) == ["00000", "00001", "00002", "00003"]
    assert (pd.read_csv(tmp_path / "a" / "index.csv", dtype={"id": str})["id"] == index["id"]).all()
    for _, row in index.iterrows():
        image = np.array(Image.open(tmp_path / "a" / row["image"]))
        depth = np.load(tmp_path / "a" / row["depth"])
        labels = np.array(Image.open(tmp_path / "a" / row["labels"]))
        assert image.shape == (72, 96, 3) and depth.shape == (72, 96) and labels.shape == (72, 96)
        assert np.isnan(depth[labels == ETRIMS.index("sky")]).all()
        assert (labels == ETRIMS.index("building")).any()
    generate_training_set(tmp_path / "b", count=4, width=96, height=72, seed=5)
    assert digest(tmp_path / "a") == digest(tmp_path / "b")
