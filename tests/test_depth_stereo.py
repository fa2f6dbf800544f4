"""Stereo depth on a rendered pair of the demo's historic facade, against the renderer's exact depth."""

from pathlib import Path

import numpy as np
import pytest

from facade3d.classes import ETRIMS
from facade3d.depth.stereo import default_num_disparities, stereo_depth
from facade3d.synth.campaign import load_recipe, view_camera
from facade3d.synth.render import Renderer
from facade3d.synth.scene import build_scene

BASELINE_M = 0.4


@pytest.fixture(scope="module")
def pair():
    recipe = load_recipe(Path(__file__).parents[1] / "resources" / "demo_campaign.v1.yaml")
    scene = build_scene("historic", recipe["scenes"]["historic"])
    camera = view_camera(scene, recipe["scenes"]["historic"]["views"]["front"], 480, 360)
    renderer = Renderer(scene.mesh, scene.lighting, seed=1)
    return camera, renderer.render(camera, noise_seed=0), renderer.render(camera.shifted(BASELINE_M), noise_seed=1)


def test_stereo_depth_matches_the_rendered_depth(pair):
    """Building pixels (8 px from the borders): >= 95 % matched, median relative error < 3 %.

    Measured: 98.2 % valid (the misses are the leftmost 64 columns, which have no
    partner in the right image) and a 1.8 % median error. The facade is 15-19 m
    away, a disparity of ~10 px; SGBM's sub-pixel disparity is unbiased here with a
    median absolute error of ~0.18 px, i.e. ~1.8 % in depth (relative depth error =
    relative disparity error). The 3 % bound leaves room for that, not for a
    systematic error.
    """
    camera, left, right = pair
    depth = stereo_depth(left.photo, right.photo, camera.focal_px, BASELINE_M)
    assert depth.shape == left.depth.shape and depth.dtype == np.float32
    inner = np.zeros(depth.shape, dtype=bool)
    inner[8:-8, 8:-8] = True
    building = inner & (left.labels == ETRIMS.index("building"))
    matched = building & np.isfinite(depth)
    assert matched.sum() >= 0.95 * building.sum()
    relative = np.abs(depth[matched] - left.depth[matched]) / left.depth[matched]
    assert np.median(relative) < 0.03
    assert np.isnan(depth[:, : default_num_disparities(camera.width)]).all()
    assert np.all(depth[np.isfinite(depth)] > 0)


def test_stereo_depth_is_deterministic_and_checks_its_input(pair):
    camera, left, right = pair
    first = stereo_depth(left.photo, right.photo, camera.focal_px, BASELINE_M, num_disparities=32, block_size=3)
    again = stereo_depth(left.photo, right.photo, camera.focal_px, BASELINE_M, num_disparities=32, block_size=3)
    assert np.array_equal(first, again, equal_nan=True)
    assert default_num_disparities(480) == 64 and default_num_disparities(2048) == 256 and default_num_disparities(50) == 16
    with pytest.raises(ValueError, match="multiple of 16"):
        stereo_depth(left.photo, right.photo, camera.focal_px, BASELINE_M, num_disparities=40)
    with pytest.raises(ValueError, match="differ in shape"):
        stereo_depth(left.photo, right.photo[:, :-1], camera.focal_px, BASELINE_M)
    with pytest.raises(ValueError, match="uint8"):
        stereo_depth(left.photo.astype(np.float32), right.photo.astype(np.float32), camera.focal_px, BASELINE_M)
    with pytest.raises(ValueError, match="block_size"):
        stereo_depth(left.photo, right.photo, camera.focal_px, BASELINE_M, block_size=4)
    with pytest.raises(ValueError, match="baseline_m"):
        stereo_depth(left.photo, right.photo, camera.focal_px, -BASELINE_M)
