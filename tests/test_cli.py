"""The facade3d command line."""

import json

import numpy as np
import torch
from PIL import Image

from facade3d.checkpoint import save_checkpoint
from facade3d.cli import main
from facade3d.depth.fcrn import FCRN


def test_depth_command_writes_the_rule_files(tmp_path, capsys):
    torch.manual_seed(0)
    model = FCRN(18)
    save_checkpoint(tmp_path / "w.pt", "fcrn-depth", model.config(), model.state_dict(), {"data": "test"}, target="relative")
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (90, 120, 3), dtype=np.uint8)).save(tmp_path / "photo.png")
    assert (
        main(
            [
                "depth",
                str(tmp_path / "photo.png"),
                "--weights",
                str(tmp_path / "w.pt"),
                "--out",
                str(tmp_path / "out"),
                "--size",
                "64",
                "64",
            ]
        )
        == 0
    )
    out = tmp_path / "out" / "photo"
    assert np.load(out / "depth.npy").shape == (64, 64)
    assert Image.open(out / "depth.png").size == (64, 64)
    assert json.loads((out / "depth.json").read_text())["units"].startswith("relative")


def test_depth_command_names_a_missing_weights_file(tmp_path, capsys):
    assert main(["depth", "x.png", "--weights", str(tmp_path / "none.pt")]) == 2
    assert "none.pt: weights file not found" in capsys.readouterr().err


def test_depth_command_asks_a_view_slope_model_for_its_camera(tmp_path, capsys):
    model = FCRN(18, signed=True, view_slopes=True)
    save_checkpoint(tmp_path / "w.pt", "fcrn-depth", model.config(), model.state_dict(), {}, target="relief")
    Image.fromarray(np.full((90, 120, 3), 128, dtype=np.uint8)).save(tmp_path / "photo.png")
    command = ["depth", str(tmp_path / "photo.png"), "--weights", str(tmp_path / "w.pt"), "--out", str(tmp_path / "out")]
    assert main([*command, "--facade-size", "4.8", "3.6"]) == 2
    assert "give the camera's place with --camera S_M T_M D_M" in capsys.readouterr().err
    assert main([*command, "--facade-size", "4.8", "3.6", "--camera", "2.4", "1.6", "12"]) == 0
    assert np.load(tmp_path / "out" / "photo" / "depth.npy").shape == (90, 120)


def test_check_inputs_command(tmp_path, capsys):
    (tmp_path / "s.tsv").write_text("facade\timage\tcorners\tsurvey\tgcp\nf\tno.jpg\t\tno.csv\tno.txt\n")
    assert main(["check-inputs", "--samples", str(tmp_path / "s.tsv")]) == 2
    assert "image file no.jpg does not exist" in capsys.readouterr().err


def test_compare_runs_puts_configurations_side_by_side(tmp_path, capsys):
    import json

    from facade3d.cli import main

    for run, mean in (("oracle", 0.001), ("network", 0.2)):
        for facade in ("a", "b"):
            folder = tmp_path / run / facade
            folder.mkdir(parents=True)
            stats = {"count": 10, "mean_m": mean, "rms_m": mean * 2, "median_m": mean, "p95_m": mean * 3, "max_m": mean * 4}
            (folder / "deviation.json").write_text(json.dumps({"model": {"to_truth": stats, "to_survey": stats}}))
    assert main(["compare-runs", f"oracle={tmp_path / 'oracle'}", f"network={tmp_path / 'network'}", "--out", str(tmp_path / "c.md")]) == 0
    text = (tmp_path / "c.md").read_text()
    assert "oracle mean_m" in text and "network rms_m" in text and "0.400" in text and "| a " in text
    assert main(["compare-runs", f"x={tmp_path}"]) == 2 and "no */deviation.json" in capsys.readouterr().err
