"""Depth on the facade grid: oracle resampling, control points on the grid, the metric scale fit."""

import json

import numpy as np
import pandas as pd
import pytest

from facade3d.camera import PinholeCamera, intrinsics_for
from facade3d.depth import facade
from facade3d.depth.facade import control_points_on_grid, facade_depth, fit_to_control_points, preview
from facade3d.depth.metrics import depth_metrics
from facade3d.exchange import read_exif_focal_px
from facade3d.gcp import GcpList, GroundControlPoint, read_gcp_list
from facade3d.grid import FacadeGrid
from facade3d.rectify import rectify_from_corners
from facade3d.samples import image_size, oracle_depth_path, parse_corners, read_sample_sheet


def facade_grid(outdir, facade, scene, view):
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade")
    camera = PinholeCamera.from_dict(json.loads((outdir / scene / f"{view}_camera.json").read_text())["camera"])
    row = sheet.loc[facade]
    rect = rectify_from_corners(
        parse_corners(row["corners"]), (float(row["width_m"]), float(row["height_m"])), 1024, sources={f"{view}.jpg": np.eye(3)}
    )
    return FacadeGrid.of(rect, 256, 256, camera.intrinsics, f"{view}.jpg"), row


@pytest.mark.parametrize("facade, scene, view", [("historic_front", "historic", "front"), ("modern_side", "modern", "oblique")])
def test_scale_fit_recovers_a_wrong_scale(small_campaign, facade, scene, view):
    outdir, _ = small_campaign
    grid, row = facade_grid(outdir, facade, scene, view)
    truth = grid.resample_depth(np.load(oracle_depth_path(row["image"])))
    gcps = read_gcp_list(row["gcp"])
    fit, names = fit_to_control_points(truth / 1.7, grid, gcps, [row["image"]])
    assert fit.scale == pytest.approx(1.7 * 0.99960, rel=5e-3)  # 480 px photos, 0.3 px clicks, 5 mm survey; k = 0.9996
    assert fit.residual_rms_m < 0.1  # at 480 px a control point by the building corner samples the other wall
    assert not {p.name for p in gcps.checks(f"{view}.jpg")} & set(names), "check points never fit"
    assert depth_metrics(fit.apply(truth / 1.7), truth)["abs_rel"] < 5e-3


def test_a_blunder_stays_out_of_the_scale_fit(small_campaign):
    """Rejected by the resection, it is not given to the fit; not rejected (the similarity method), the fit finds it."""
    outdir, _ = small_campaign
    grid, row = facade_grid(outdir, "historic_front", "historic", "front")
    truth = grid.resample_depth(np.load(oracle_depth_path(row["image"])))
    gcps = read_gcp_list(row["gcp"])
    first = gcps.controls("front.jpg")[0]
    moved = GroundControlPoint(first.name, (first.geo[0] + 5.0, first.geo[1], first.geo[2]), first.pixel, first.image, first.role)
    blundered = GcpList(gcps.crs, tuple(moved if p is first else p for p in gcps.points))
    with_blunder, names = fit_to_control_points(truth, grid, blundered, [row["image"]])
    without, kept = fit_to_control_points(truth, grid, blundered, [row["image"]], rejected=[first.name])
    assert first.name in names and first.name not in kept and len(kept) == len(names) - 1
    assert without.outliers == () and [names[k] for k in with_blunder.outliers] == [first.name]
    assert with_blunder.points == without.points == len(kept)
    assert without.residual_rms_m < 0.1 and with_blunder.scale == pytest.approx(without.scale, rel=1e-6)
    assert without.scale == pytest.approx(0.99960, rel=5e-3)


def test_control_points_of_the_other_side_are_left_out(small_campaign):
    outdir, _ = small_campaign
    front, row = facade_grid(outdir, "modern_front", "modern", "oblique")
    side, _ = facade_grid(outdir, "modern_side", "modern", "oblique")
    gcps = read_gcp_list(row["gcp"])
    _, _, on_front = control_points_on_grid(front, gcps, [row["image"]])
    _, _, on_side = control_points_on_grid(side, gcps, [row["image"]])
    assert len(on_front) >= 4 and len(on_side) >= 4 and not set(on_front) & set(on_side)


def depth_job(outdir, tmp_path, facade_id="historic_front", view="front"):
    """(sheet row, rule inputs, grid) of one façade's depth job, its rectification written to ``tmp_path``."""
    row = read_sample_sheet(outdir / "samples.tsv").loc[facade_id]
    rectification = rectify_from_corners(
        parse_corners(row["corners"]), (float(row["width_m"]), float(row["height_m"])), 1024, sources={f"{view}.jpg": np.eye(3)}
    )
    rectification.save(tmp_path / "rectify.json")
    K, _ = intrinsics_for(*image_size(row["image"]), row["focal_px"], row["cx_px"], row["cy_px"], read_exif_focal_px(row["image"]))
    files = {"transform": str(tmp_path / "rectify.json"), "rectified": row["image"], "gcp": row["gcp"], "weights": "w.pt"}
    return row, files, FacadeGrid.of(rectification, 128, 96, K, f"{view}.jpg")


def test_facade_depth_of_the_oracle_is_its_exact_depth_on_the_grid_unscaled(small_campaign, tmp_path):
    outdir, _ = small_campaign
    row, files, grid = depth_job(outdir, tmp_path)
    depth, info = facade_depth("ground_truth", row, files, (128, 96), {"enabled": True, "with_shift": False}, 1.2)
    np.testing.assert_array_equal(depth, grid.resample_depth(np.load(oracle_depth_path(row["image"]))))
    assert info["source"] == "ground_truth" and info["grid"] == [128, 96] and info["reference_photo"] == "front.jpg"
    assert info["intrinsics"] == grid.intrinsics.tolist()
    assert info["oracle"] == str(oracle_depth_path(row["image"])) and "scale_fit" not in info


def test_facade_depth_fits_the_network_to_the_control_points_without_the_rejected(small_campaign, tmp_path, monkeypatch):
    outdir, _ = small_campaign
    row, files, grid = depth_job(outdir, tmp_path)
    truth = grid.resample_depth(np.load(oracle_depth_path(row["image"])))
    monkeypatch.setattr(facade, "network_depth", lambda *args: (truth / 1.7, {"target": "relative"}))
    raw, info = facade_depth("network", row, files, (128, 96), {"enabled": False, "with_shift": False}, 1.2)
    np.testing.assert_array_equal(raw, truth / 1.7)
    assert info["target"] == "relative" and "scale_fit" not in info
    rejected = read_gcp_list(row["gcp"]).controls("front.jpg")[0].name
    (tmp_path / "resection.json").write_text(json.dumps({"control_points": [{"name": rejected, "used": False}]}))
    fitted, info = facade_depth(
        "network", row, {**files, "resection": str(tmp_path / "resection.json")}, (128, 96), {"enabled": True, "with_shift": False}, 1.2
    )
    assert info["scale_fit"]["scale"] == pytest.approx(1.7 * 0.99960, rel=5e-3)
    assert info["scale_fit"]["rejected_by_resection"] == [rejected] and rejected not in info["scale_fit"]["control_points"]
    assert fitted.dtype == np.float32 and depth_metrics(fitted, truth)["abs_rel"] < 5e-3


def test_metrics_known_values():
    truth = np.array([[10.0, 20.0], [np.nan, 5.0]])
    metrics = depth_metrics(truth * 1.1, truth)
    assert metrics["abs_rel"] == pytest.approx(0.1) and metrics["pixels"] == 3 and metrics["delta1"] == 1.0
    with pytest.raises(ValueError, match="no pixel"):
        depth_metrics(np.full((2, 2), np.nan), truth)


def test_preview_marks_unknown_black():
    image = preview(np.array([[1.0, np.nan], [2.0, 3.0]]))
    assert image.shape == (2, 2, 3) and (image[0, 1] == 0).all() and image[1, 1].any()


def test_the_resections_focal_is_used_where_it_was_estimated():
    from facade3d.depth.facade import resected_intrinsics

    camera = PinholeCamera.look_at([3.0, -12.0, 1.6], [4.0, 0.0, 3.0], 2048, 1536, 1700.0)
    guessed = intrinsics_for(2048, 1536, None, None, None, None, 1.2)[0]
    record = {
        "reference_photo": "p.jpg",
        "photos": {"p.jpg": {"camera": camera.as_dict(), "focal_source": "estimated from 9 control points"}},
    }
    K, source = resected_intrinsics(record, guessed, "default")
    np.testing.assert_allclose(K, camera.intrinsics)
    assert source == "resection: estimated from 9 control points"
    record["photos"]["p.jpg"]["focal_source"] = "sheet"  # a focal the sheet gave stays the sheet's
    K, source = resected_intrinsics(record, guessed, "sheet")
    assert K is guessed and source == "sheet"
