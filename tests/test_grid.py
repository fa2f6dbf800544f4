"""The facade grid: rays through the rectification back-project exact depth onto the true wall."""

import json

import numpy as np
import pandas as pd
from PIL import Image

from facade3d.camera import PinholeCamera, intrinsics_for
from facade3d.classes import ETRIMS
from facade3d.exchange import read_exif_focal_px
from facade3d.grid import FacadeGrid
from facade3d.rectify import rectify_from_corners
from facade3d.samples import parse_corners
from facade3d.synth.scene import build_scene


def test_exact_depth_on_the_grid_lies_on_the_wall(small_campaign, recipe):
    outdir, _ = small_campaign
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade")
    camera = PinholeCamera.from_dict(json.loads((outdir / "historic" / "front_camera.json").read_text())["camera"])
    wall = build_scene("historic", recipe["scenes"]["historic"]).walls["front"]
    rect = rectify_from_corners(
        parse_corners(sheet.loc["historic_front", "corners"]), (wall.width, wall.height), 1024, sources={"front.jpg": np.eye(3)}
    )
    grid = FacadeGrid.of(rect, 256, 256, camera.intrinsics, "front.jpg")
    depth = grid.resample_depth(np.load(outdir / "historic" / "front_depth.npy"))
    labels = grid.resample(np.array(Image.open(outdir / "historic" / "front_labels.png")), fill=0)
    world = grid.back_project(depth).reshape(-1, 3) @ camera.rotation + camera.center
    offset = wall.to_facade(world)[:, 2]
    building = labels.ravel() == ETRIMS.index("building")
    assert building.mean() > 0.6
    assert np.nanmax(np.abs(offset[building])) < 0.015  # nearest photo pixel (3 cm wide here) at depth edges
    assert np.nanmedian(np.abs(offset[building])) < 1e-5  # exact away from edges (bilinear inverse depth)
    assert np.nanpercentile(np.abs(offset[building]), 99) < 1e-3
    window = labels.ravel() == ETRIMS.index("window")
    assert np.nanmin(offset[window]) > -0.65 - 0.015
    gcp_pixel = camera.project(wall.point([7.0], [4.5]))[0]
    assert np.allclose(grid.from_photo("front.jpg", gcp_pixel), [[7.0 / 14 * 256 - 0.5, (1 - 4.5 / 9) * 256 - 0.5]], atol=0.05)


def test_intrinsics_sources(small_campaign):
    outdir, _ = small_campaign
    exif = read_exif_focal_px(outdir / "historic" / "front.jpg")
    camera = PinholeCamera.from_dict(json.loads((outdir / "historic" / "front_camera.json").read_text())["camera"])
    assert abs(exif - camera.focal_px) / camera.focal_px < 0.02  # EXIF keeps a whole-millimetre 35 mm focal
    K, source = intrinsics_for(480, 360, exif_focal_px=exif)
    assert source == "EXIF" and K[0, 2] == 239.5
    K, source = intrinsics_for(480, 360, focal_px=500.0, cx=200.0)
    assert source == "sample sheet" and K[0, 0] == 500.0 and K[0, 2] == 200.0 and K[1, 2] == 179.5
    K, source = intrinsics_for(480, 360)
    assert K[0, 0] == 576.0 and source.startswith("default")
