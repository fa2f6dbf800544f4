"""The Snakemake workflow: dry run of the demo, a real small run, bad input, format and lint."""

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import REPO, chromium, console_errors
from PIL import Image

from facade3d.checkpoint import SHIPPED_SEGMENTATION
from facade3d.synth.campaign import CampaignSettings, sample_sheet

pytestmark = pytest.mark.workflow


def snakemake(workdir, *args):
    return subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", "2", *args], cwd=workdir, capture_output=True, text=True, timeout=900
    )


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
        "depth": {"weights": "results/models/fcrn_resnet18.pt", "train": {"epochs": 1, "batch_size": 2}},  # the training rule runs too
        "segmentation": {"source": "ground_truth", "train": {"epochs": 1, "ngf": 4, "ndf": 4}},
    }
    config.update(overrides)
    path = workdir / "config" / "small.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_demo_dry_run(workdir):
    result = snakemake(workdir, "-n")
    assert result.returncode == 0, result.stderr
    for rule in ("synth_campaign", "synth_training_set", "inputs", "check_weights"):
        assert rule in result.stdout
    assert "rule train_depth:" not in result.stdout and "rule train_segmentation:" not in result.stdout  # both models are shipped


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
    segmentation = json.loads((workdir / "results" / "historic_front" / "segment.json").read_text())
    assert segmentation["source"] == "ground_truth" and segmentation["grid"] == [256, 256]
    depth_info = json.loads((workdir / "results" / "historic_front" / "depth.json").read_text())
    assert depth_info["source"] == "network" and depth_info["target"] == "relative"
    fit = depth_info["scale_fit"]  # a 1-epoch network's depth: the fit may leave points out, never below 3
    assert fit["points"] >= 3 and fit["points"] + len(fit["outliers"]) >= 4
    assert np.load(workdir / "results" / "historic_front" / "depth.npy").shape == (256, 256)
    from facade3d.cloud import read_cloud_ply

    cloud = read_cloud_ply(workdir / "results" / "historic_front" / "cloud_labelled.ply")
    assert {"x", "y", "z", "red", "green", "blue", "class", "instance", "u", "v"} <= set(cloud.dtype.names) and len(cloud) > 60000
    features = read_cloud_ply(workdir / "results" / "historic_front" / "cloud_features.ply")
    assert "feature" in features.dtype.names and len(features) <= len(cloud)
    registration = json.loads((workdir / "results" / "historic_front" / "registration.json").read_text())
    assert registration["crs"] == "EPSG:2100" and registration["method"] == "resection" and registration["converged"] is True
    assert registration["camera"]["points_used"] >= 4 and registration["check_accuracy"]["points"] >= 1
    resection = json.loads((workdir / "results" / "historic_front" / "resection.json").read_text())
    assert {u["photo"] for u in resection["unused_control_points"]} == {"side.jpg"}  # the other view's points, each with its reason
    assert "local_origin" in (workdir / "results" / "historic_front" / "cloud_registered.ply").read_bytes()[:2000].decode(errors="replace")
    table1 = (workdir / "results" / "table1.md").read_text()
    assert "Table 1" in table1 and "historic_side" in table1
    # Table 1's oracle column (exact depth, table1.compare_sources): every opening found, each protrusion within 3 mm.
    oracle = pd.read_csv(workdir / "results" / "table1.csv").query("source == 'ground_truth'")
    assert (oracle["status"] != "not found").all() and (oracle["status"] == "matched").sum() == 4
    assert oracle.loc[oracle["status"] == "matched", "abs_error_m"].between(0.0, 0.003).all()
    for facade in ("historic_front", "historic_side", "modern_front", "modern_side"):
        assert json.loads((workdir / "results" / facade / "registration.json").read_text())["converged"] is True, facade
        rectify = json.loads((workdir / "results" / facade / "rectify.json").read_text())
        assert rectify["method"] == "corners" and rectify["metres_per_pixel"][0] == pytest.approx(rectify["metres_per_pixel"][1], rel=0.02)
        assert Image.open(workdir / "results" / facade / "rectified.png").size == (rectify["width"], rectify["height"])
    for facade in ("historic_front", "modern_front"):
        folder = workdir / "results" / facade
        mesh = json.loads((folder / "mesh.json").read_text())
        assert mesh["faces"] > 1000 and (folder / "mesh.glb").read_bytes()[:4] == b"glTF"
        assert "map_Kd diffuse.png" in (folder / "mesh.mtl").read_text() and (folder / "normal.png").is_file()
        assert json.loads((folder / "georef.json").read_text())["crs"] == "EPSG:2100"
        deviation = json.loads((folder / "deviation.json").read_text())
        assert deviation["model"]["to_survey"]["count"] == mesh["vertices"] and deviation["model"]["to_truth"]["rms_m"] is not None
        assert deviation["model"]["wall_to_truth"]["p95_m"] < 0.005  # the resected wall, whatever the (8-image) network's depth
        assert (folder / "elevation.dxf").read_text(errors="replace").startswith("  0\nSECTION")
        assert json.loads((folder / "facade.city.json").read_text())["type"] == "CityJSON"
        assert json.loads((folder / "orthophoto.json").read_text())["metres_per_pixel"] > 0
        assert (folder / "cloud_registered.las").read_bytes()[:4] == b"LASF"
    summary = json.loads((workdir / "results" / "summary.json").read_text())
    assert summary["count"] == 4 and "table1" in summary
    again = snakemake(workdir, "--configfile", str(config), "-n")
    assert "Nothing to be done" in again.stdout + again.stderr
    report = snakemake(workdir, "--report", "report.html", "--configfile", str(config))
    assert report.returncode == 0, report.stderr[-2000:]
    html = (workdir / "report.html").read_text(errors="replace")
    assert "Demo campaign" in html
    check_report_images(
        html,
        {
            "rectified.png",
            "depth.png",
            "labels_rgb.png",
            "registration.png",
            "deviation_hist.png",
            "deviation_map.png",
            "orthophoto_preview.png",
            "elevation_preview.png",
        },
    )
    assert "viewer.html" in html  # the 3D view, one per facade with a model
    if not shutil.which("chromium"):
        assert not os.environ.get("FACADE3D_BROWSER_TEST"), "FACADE3D_BROWSER_TEST is set but chromium is not installed"
        warnings.warn(pytest.PytestWarning("chromium is not installed: the report's headless-browser check did not run"), stacklevel=1)
    else:
        dom = subprocess.run(
            [
                "chromium",
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--virtual-time-budget=15000",
                "--dump-dom",
                (workdir / "report.html").as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert dom.returncode == 0 and all(c in dom.stdout for c in ("Facades", "Registration", "Deviation", "Heritage outputs", "Table 1"))
        viewer = (workdir / "results" / "historic_front" / "viewer.html").as_uri()
        page = chromium(viewer, "--dump-dom")
        assert 'data-state="drawn"' in page.stdout and not console_errors(page.stderr), console_errors(page.stderr)
        shot = chromium(viewer, f"--screenshot={workdir / 'viewer.png'}")
        assert shot.returncode == 0 and not console_errors(shot.stderr), console_errors(shot.stderr)
        picture = np.array(Image.open(workdir / "viewer.png").convert("RGB")).astype(int)[60:]
        assert (np.abs(picture - (32, 36, 42)).max(axis=2) > 30).mean() > 0.05  # the model is drawn on the background


def check_report_images(html, expected):
    """Every image embedded in the report decodes, and each expected figure is among them."""
    import base64
    import io
    import re

    found = set()
    for _kind, name, data in re.findall(r"data:image/(png|jpeg);charset=utf8;filename=([^;]+);base64,([A-Za-z0-9+/=]+)", html):
        Image.open(io.BytesIO(base64.b64decode(data))).verify()
        found.add(name)
    assert expected <= found, expected - found


def test_segmentation_network_trains_and_labels(workdir, recipe):
    """train_segmentation and segment with the network (a tiny one: its labels are not good)."""
    config = small_config(
        workdir,
        recipe,
        segmentation={
            "source": "network",
            "weights": "results/models/segmentation_unet_ce_ngf8.pt",
            "train": {"epochs": 1, "ngf": 4, "ndf": 4, "model": "pix2pix"},
        },
    )
    result = snakemake(workdir, "results/historic_front/labels.png", "--configfile", str(config))
    assert result.returncode == 0, result.stderr[-3000:]
    checkpoint = json.loads((workdir / "results" / "models" / "segmentation_unet_ce_ngf8.pt.json").read_text())
    assert checkpoint["architecture"]["model"] == "pix2pix" and checkpoint["architecture"]["ngf"] == 4
    folder = workdir / "results" / "historic_front"
    segmentation = json.loads((folder / "segment.json").read_text())
    assert segmentation["source"] == "network" and segmentation["sha256"] and abs(sum(segmentation["class_share"].values()) - 1) < 0.01
    assert np.array(Image.open(folder / "labels.png")).shape == (256, 256)
    assert Image.open(folder / "labels_full.png").size == Image.open(folder / "rectified.png").size


def test_the_relief_training_command_plans_its_set_and_training(workdir):
    """config/train-relief.yaml's one command: the relief views, then a relief FCRN into results/models/."""
    result = snakemake(workdir, "-n", "train_depth", "--configfile", "config/train-relief.yaml")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "rule relief_training_set:" in result.stdout and "rule train_depth:" in result.stdout
    assert "results/models/depth-relief.pt" in result.stdout and "results/training/relief/index.csv" in result.stdout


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
    corners = [(0, 0, 0, 10, 10), (8, 0, 0, 90, 12), (8, 0, 6, 88, 70), (0, 0, 6, 12, 68)]  # E, N, H offsets and pixels: a wall's corners
    (tmp_path / "gcp_list.txt").write_text(
        "EPSG:2100\n"
        + "".join(
            f"{502000 + e} {3931000 + n} {4 + h} {x} {y} {photo} G{photo[0]}{i}\n"
            for photo in ("a.jpg", "b.jpg", "c.jpg")
            for i, (e, n, h, x, y) in enumerate(corners)
        )
    )
    sheet = tmp_path / "sheet.tsv"
    rows = [("long", f"{tmp_path / 'a.jpg'};{tmp_path / 'b.jpg'}", "1,1;150,1;150,79;1,79"), ("single", str(tmp_path / "c.jpg"), "")]
    sheet.write_text(
        "facade\timage\tcorners\tsurvey\tgcp\n"
        + "".join(f"{f}\t{i}\t{c}\t{tmp_path / 'survey.csv'}\t{tmp_path / 'gcp_list.txt'}\n" for f, i, c in rows)
    )
    config = tmp_path / "mine.yaml"
    config.write_text(yaml.safe_dump({"samples": str(sheet), "synthetic_campaign": {"enabled": False}, "training_set": {"enabled": False}}))
    result = snakemake(workdir, "-n", "--configfile", str(config))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "results/long/mosaic.png" in result.stdout and "results/single/mosaic.png" not in result.stdout


def test_a_brought_checkpoint_is_never_planned_for_training(workdir, tmp_path, recipe):
    """Weights outside results/models/ are the user's: an input, never a training rule's output
    (Snakemake deletes a job's outputs before it runs); a missing one is named before any job."""
    brought = tmp_path / "elsewhere" / "fcrn.pt"
    brought.parent.mkdir()
    brought.write_bytes(b"the user's weights")
    config = small_config(workdir, recipe, depth={"weights": str(brought)})
    result = snakemake(workdir, "--configfile", str(config), "-n")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "rule train_depth" not in result.stdout and "rule depth:" in result.stdout
    assert str(brought) in result.stdout  # the depth jobs read it
    config = small_config(workdir, recipe, depth={"weights": str(tmp_path / "elsewhere" / "fcrm.pt")})
    result = snakemake(workdir, "--configfile", str(config), "-n")
    output = result.stdout + result.stderr
    assert result.returncode != 0 and "depth.weights: the brought checkpoint" in output and "fcrm.pt does not exist" in output
    assert brought.read_bytes() == b"the user's weights"


def test_brought_weights_of_the_wrong_kind_stop_the_run_before_any_facade(workdir, tmp_path, recipe):
    """A segmentation checkpoint given as depth weights: check_weights fails first, no facade job runs,
    and the brought file is unchanged."""
    brought = tmp_path / "depth.pt"
    shutil.copy(SHIPPED_SEGMENTATION, brought)
    before = brought.read_bytes()
    config = small_config(workdir, recipe, depth={"weights": str(brought)})
    result = snakemake(workdir, "results/historic_front/depth.npy", "--configfile", str(config))
    output = result.stdout + result.stderr
    assert result.returncode != 0 and "Error in rule check_weights" in output
    log = (workdir / "logs" / "check_weights" / "check_weights.log").read_text()
    assert f"{brought}: holds a 'facade-segmentation' model, expected 'fcrn-depth'" in log
    assert not (workdir / "results" / "historic_front").exists() and brought.read_bytes() == before


def test_a_row_without_corners_is_rectified_on_the_surveyed_wall(workdir, unseen_campaign):
    """Resection before rectification: the wall's surveyed outline, projected, gives the corners."""
    outdir, _ = unseen_campaign
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False)
    true_corners = np.array([[float(v) for v in p.split(",")] for p in sheet.loc[0, "corners"].split(";")])
    sheet.loc[0, "corners"] = ""
    sheet.to_csv(workdir / "config" / "unseen.tsv", sep="\t", index=False)
    config = workdir / "config" / "unseen.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "samples": "config/unseen.tsv",
                "synthetic_campaign": {"enabled": False},
                "training_set": {"enabled": False},
                "ground_truth": "",
            }
        )
    )
    target = f"results/{sheet.loc[0, 'facade']}/rectify.json"
    result = snakemake(workdir, target, "--configfile", str(config))
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
    assert "Empty file path" not in result.stdout + result.stderr  # the documented ground_truth: ""
    rectify = json.loads((workdir / target).read_text())
    assert rectify["method"] == "survey"
    assert np.linalg.norm(np.array(rectify["corners"]) - true_corners, axis=1).max() < 1.5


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
    ruff = Path(sys.executable).parent / "ruff"
    for command in (["check", "."], ["format", "--check", "."]):
        result = subprocess.run([str(ruff), *command], cwd=REPO, capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr


def two_facades(tmp_path, bad_survey):
    """A sheet of two one-photo facades (own survey and control points); one survey optionally corrupt."""
    rows = []
    for name in ("good", "bad"):
        folder = tmp_path / name
        folder.mkdir()
        Image.fromarray(np.random.default_rng(0).integers(0, 255, (80, 100, 3), dtype=np.uint8)).save(folder / "photo.jpg")
        corrupt = name == "bad" and bad_survey
        (folder / "survey.csv").write_text("id,E,N,H,code\n" + ("P1,502000,#garbage\n" if corrupt else "P1,502000,3931000,4,wall\n"))
        corners = [(0, 0, 10, 10), (8, 0, 90, 12), (8, 6, 88, 70), (0, 6, 12, 68)]  # E and H offsets, pixels: the wall's corners
        (folder / "gcp_list.txt").write_text(
            "EPSG:2100\n" + "".join(f"{502000 + e} 3931000 {4 + h} {x} {y} photo.jpg G{i}\n" for i, (e, h, x, y) in enumerate(corners))
        )
        rows.append(f"{name}\t{folder / 'photo.jpg'}\t1,1;99,1;99,79;1,79\t10\t8\t{folder / 'survey.csv'}\t{folder / 'gcp_list.txt'}\n")
    sheet = tmp_path / "sheet.tsv"
    sheet.write_text("facade\timage\tcorners\twidth_m\theight_m\tsurvey\tgcp\n" + "".join(rows))
    config = tmp_path / "two.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "samples": str(sheet),
                "synthetic_campaign": {"enabled": False},
                "training_set": {"enabled": False},
                "input_checks": "per_facade",
            }
        )
    )
    return config


def test_a_corrupt_file_stops_only_its_facade(workdir, tmp_path):
    config = two_facades(tmp_path, bad_survey=True)
    result = snakemake(workdir, "results/good/rectify.json", "results/bad/rectify.json", "--keep-going", "--configfile", str(config))
    assert result.returncode != 0
    assert "survey.csv, line 2 (id 'P1')" in result.stderr
    assert (workdir / "results" / "good" / "rectify.json").is_file()
    assert not (workdir / "results" / "bad" / "inputs.json").exists() and not (workdir / "results" / "bad" / "rectify.json").exists()


def test_an_interrupted_run_resumes_to_the_same_outputs(workdir, tmp_path, recipe):
    """Kill a campaign mid-run, resume with --rerun-incomplete: the outputs equal an uninterrupted run's."""
    import hashlib
    import os
    import signal
    import time

    config = small_config(workdir, recipe, depth={"source": "ground_truth"})
    targets = [f"results/{f}/cloud_labelled.ply" for f in ("historic_front", "historic_side", "modern_front", "modern_side")]

    def digest(root):
        return {
            str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted((root / "results").rglob("*"))
            if p.is_file() and p.suffix != ".json"
        }

    reference = tmp_path / "reference"
    shutil.copytree(workdir, reference)
    assert snakemake(reference, *targets, "--configfile", str(config)).returncode == 0
    command = [sys.executable, "-m", "snakemake", "--cores", "2", *targets, "--configfile", str(config)]
    run = subprocess.Popen(command, cwd=workdir, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 300
    while not (workdir / "results" / "campaign" / "manifest.json").exists() and time.time() < deadline and run.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)
    assert run.poll() is None, "the run ended before it could be interrupted"
    os.killpg(run.pid, signal.SIGKILL)
    run.wait()
    assert snakemake(workdir, *targets, "--unlock", "--configfile", str(config)).returncode == 0  # a killed run leaves its lock
    resumed = snakemake(workdir, *targets, "--rerun-incomplete", "--configfile", str(config))
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert digest(workdir) == digest(reference)
