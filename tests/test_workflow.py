"""The Snakemake workflow: dry run of the demo, a real small run, bad input, format and lint."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from facade3d.synth.campaign import CampaignSettings, sample_sheet

from conftest import REPO

pytestmark = pytest.mark.workflow


def snakemake(workdir, *args):
    return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *args], cwd=workdir, capture_output=True, text=True, timeout=900)


@pytest.fixture
def workdir(tmp_path):
    """A copy of the workflow (not of results) to run in."""
    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, tmp_path / name)
    return tmp_path


def small_config(workdir, recipe, **overrides):
    settings = CampaignSettings(width=320, height=240)
    sample_sheet(recipe, "results/campaign", settings).to_csv(workdir / "config" / "small.tsv", sep="\t", index=False)
    config = {
        "samples": "config/small.tsv",
        "synthetic_campaign": {"width": settings.width, "height": settings.height},
        "training_set": {"count": 8, "width": 96, "height": 72},
        "depth": {"train": {"epochs": 1, "batch_size": 2}},
    }
    config.update(overrides)
    path = workdir / "config" / "small.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_demo_dry_run(workdir):
    result = snakemake(workdir, "-n")
    assert result.returncode == 0, result.stderr
    for rule in ("synth_campaign", "synth_training_set", "inputs"):
        assert rule in result.stdout


def test_small_real_run(workdir, recipe):
    config = small_config(workdir, recipe)
    result = snakemake(workdir, "--configfile", str(config))
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((workdir / "results" / "historic_side" / "inputs.json").read_text())
    assert summary["images"][0]["width"] == 320
    assert summary["gcp"]["control"] >= 4 and summary["gcp"]["check"] >= 1
    assert summary["survey"]["by_code"]["ledge"] > 0
    assert (workdir / "logs" / "synth_campaign" / "campaign.log").is_file()
    assert len(list((workdir / "results" / "training" / "synthetic" / "images").glob("*.png"))) == 8
    checkpoint = json.loads((workdir / "results" / "models" / "fcrn_resnet18.pt.json").read_text())
    assert checkpoint["architecture"]["resnet_depth"] == 18 and checkpoint["training"]["history"][0]["epoch"] == 1
    depth_info = json.loads((workdir / "results" / "historic_front" / "depth.json").read_text())
    assert depth_info["source"] == "network" and depth_info["scale_fit"]["points"] >= 4
    assert np.load(workdir / "results" / "historic_front" / "depth.npy").shape == (256, 256)
    from facade3d.cloud import read_cloud_ply

    cloud = read_cloud_ply(workdir / "results" / "historic_front" / "cloud_labelled.ply")
    assert {"x", "y", "z", "red", "green", "blue", "class", "instance", "u", "v"} <= set(cloud.dtype.names) and len(cloud) > 60000
    features = read_cloud_ply(workdir / "results" / "historic_front" / "cloud_features.ply")
    assert "feature" in features.dtype.names and len(features) <= len(cloud)
    registration = json.loads((workdir / "results" / "historic_front" / "registration.json").read_text())
    assert registration["crs"] == "EPSG:2100" and isinstance(registration["converged"], bool) and registration["refinement"]["iterations"]
    assert "local_origin" in (workdir / "results" / "historic_front" / "cloud_registered.ply").read_bytes()[:2000].decode(errors="replace")
    table1 = (workdir / "results" / "table1.md").read_text()
    assert "Table 1" in table1 and "historic_side" in table1
    for facade in ("historic_front", "historic_side", "modern_front", "modern_side"):
        rectify = json.loads((workdir / "results" / facade / "rectify.json").read_text())
        assert rectify["method"] == "corners" and rectify["metres_per_pixel"][0] == pytest.approx(rectify["metres_per_pixel"][1], rel=0.02)
        assert Image.open(workdir / "results" / facade / "rectified.png").size == (rectify["width"], rectify["height"])
    again = snakemake(workdir, "--configfile", str(config), "-n")
    assert "Nothing to be done" in again.stdout + again.stderr
    report = snakemake(workdir, "--report", "report.html", "--configfile", str(config))
    assert report.returncode == 0, report.stderr[-2000:]
    assert "Demo campaign" in (workdir / "report.html").read_text(errors="replace")


def test_sheet_from_other_settings_fails_in_the_inputs_rule(workdir, recipe):
    """The demo sheet (2048x1536 corners) with a 320x240 campaign stops with a clear message."""
    config = small_config(workdir, recipe, samples="config/samples.tsv")
    result = snakemake(workdir, "results/historic_front/inputs.json", "--configfile", str(config))
    assert result.returncode != 0
    assert "copy results/campaign/samples.tsv" in result.stderr
    assert not (workdir / "results" / "historic_front" / "inputs.json").exists()


def test_bad_input_stops_before_any_job(workdir, tmp_path):
    (tmp_path / "survey.csv").write_text("id,E,N,H,code\nP1,502000,3931000,x,wall\n")
    (tmp_path / "gcp_list.txt").write_text("EPSG:2100\n1 2 3 4 5 photo.jpg G1\n")
    Image.new("RGB", (100, 80)).save(tmp_path / "photo.jpg")
    sheet = tmp_path / "sheet.tsv"
    sheet.write_text(
        "facade\timage\tcorners\tsurvey\tgcp\n"
        f"mine\t{tmp_path / 'photo.jpg'}\t1,1;99,1;99,79\t{tmp_path / 'survey.csv'}\t{tmp_path / 'gcp_list.txt'}\n"
    )
    config = tmp_path / "mine.yaml"
    config.write_text(yaml.safe_dump({"samples": str(sheet), "synthetic_campaign": {"enabled": False}, "training_set": {"enabled": False}}))
    result = snakemake(workdir, "--configfile", str(config))
    assert result.returncode != 0
    assert f"{sheet}, row 1 (facade 'mine'): corners: expected 4 points" in result.stderr
    sheet.write_text(sheet.read_text().replace("1,1;99,1;99,79", "1,1;99,1;99,79;1,79"))
    result = snakemake(workdir, "--configfile", str(config))
    assert "survey.csv, line 2 (id 'P1'): H coordinate 'x' is not a number" in result.stderr
    assert "gcp_list.txt: 1 control point(s); at least 3" in result.stderr
    assert not (workdir / "results").exists()


def test_rows_with_several_photos_get_a_mosaic(workdir, tmp_path):
    for name in ("a.jpg", "b.jpg", "c.jpg"):
        Image.new("RGB", (100, 80)).save(tmp_path / name)
    (tmp_path / "survey.csv").write_text("id,E,N,H,code\nP1,502000,3931000,4,wall\n")
    (tmp_path / "gcp_list.txt").write_text("EPSG:2100\n" + "".join(f"1 2 3 4 5 {n} G{i}\n" for i, n in enumerate(["a.jpg", "a.jpg", "b.jpg", "c.jpg", "c.jpg", "c.jpg"])))
    sheet = tmp_path / "sheet.tsv"
    rows = [("long", f"{tmp_path / 'a.jpg'};{tmp_path / 'b.jpg'}", "1,1;150,1;150,79;1,79"), ("single", str(tmp_path / "c.jpg"), "")]
    sheet.write_text("facade\timage\tcorners\tsurvey\tgcp\n" + "".join(f"{f}\t{i}\t{c}\t{tmp_path / 'survey.csv'}\t{tmp_path / 'gcp_list.txt'}\n" for f, i, c in rows))
    config = tmp_path / "mine.yaml"
    config.write_text(yaml.safe_dump({"samples": str(sheet), "synthetic_campaign": {"enabled": False}, "training_set": {"enabled": False}}))
    result = snakemake(workdir, "-n", "--configfile", str(config))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "results/long/mosaic.png" in result.stdout and "results/single/mosaic.png" not in result.stdout


def test_misspelt_config_key_is_refused(workdir, tmp_path):
    config = tmp_path / "typo.yaml"
    config.write_text(yaml.safe_dump({"synthetic_campaign": {"widht": 100}}))
    result = snakemake(workdir, "--configfile", str(config), "-n")
    assert result.returncode != 0
    assert "Additional properties are not allowed ('widht' was unexpected)" in result.stdout + result.stderr


def test_snakefmt_and_lint():
    snakefmt = Path(sys.executable).parent / "snakefmt"
    formatted = subprocess.run([str(snakefmt), "--check", "Snakefile", "workflow/rules"], cwd=REPO, capture_output=True, text=True)
    assert formatted.returncode == 0, formatted.stderr
    lint = subprocess.run([sys.executable, "-m", "snakemake", "--lint"], cwd=REPO, capture_output=True, text=True)
    assert lint.returncode == 0, lint.stdout + lint.stderr
