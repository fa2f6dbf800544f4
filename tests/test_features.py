"""Feature clearing: planted outlier clusters go, planted regions stay, each region one instance."""

import numpy as np
import pytest

from facade3d.classes import ETRIMS
from facade3d.cloud import VERTEX
from facade3d.features import FeatureSettings, alpha_regions, identify_features, statistical_inliers
from facade3d.plane import ransac_plane

BUILDING, WINDOW, SKY = ETRIMS.index("building"), ETRIMS.index("window"), ETRIMS.index("sky")


def grid_cloud(labels, depth, mpp=0.05):
    v, u = np.mgrid[0 : labels.shape[0], 0 : labels.shape[1]]
    cloud = np.zeros(labels.size, dtype=VERTEX)
    cloud["x"], cloud["y"], cloud["z"] = (u.ravel() - 80) * mpp, (v.ravel() - 60) * mpp, depth.ravel()
    cloud["class"], cloud["u"], cloud["v"] = labels.ravel(), u.ravel(), v.ravel()
    return cloud


def test_alpha_regions_separate_clusters_by_area():
    rng = np.random.default_rng(0)
    big = rng.uniform([0, 0], [2, 1], (800, 2))
    small = rng.uniform([5, 5], [5.5, 5.4], (100, 2))
    region, areas = alpha_regions(np.vstack([big, small]), radius=0.2)
    assert len(areas) == 2 and areas[0] > 1.5 and 0.1 < areas[1] < 0.25
    assert (region[:800] == 0).all() and (region[800:] == 1).all()


def test_planted_regions_kept_outliers_cleared():
    labels = np.full((120, 160), BUILDING, np.uint8)
    labels[:10] = SKY
    depth = np.full(labels.shape, 10.0)
    labels[30:60, 20:50] = WINDOW  # a labelled window, recessed
    depth[30:60, 20:50] = 10.5
    depth[30:60, 100:130] = 10.8  # an opening the labels missed: found by depth
    depth[90, 140] = 12.0  # a single stray point behind the wall
    labels[100:102, 10:12] = WINDOW  # a mislabelled speck
    cloud = grid_cloud(labels, depth)
    out, summary = identify_features(cloud, ETRIMS, (0.05, 0.05), FeatureSettings(alpha_radius_m=0.12, min_area_fraction=0.1))
    assert len(out) == len(cloud) - 10 * 160  # sky dropped
    features = out[out["feature"] > 0]
    assert summary["features"] == 2 and set(np.unique(features["feature"])) == {1, 2}
    assert len(features) >= 0.95 * (2 * 30 * 30)
    speck = (out["u"] >= 10) & (out["u"] < 12) & (out["v"] >= 100) & (out["v"] < 102)
    stray = (out["u"] == 140) & (out["v"] == 90)
    assert (out["feature"][speck | stray] == 0).all()
    assert (features["blue"] == 255).all() and (features["red"] == 0).all()


def test_statistical_inliers_are_open3ds():
    o3d = pytest.importorskip("open3d")
    rng = np.random.default_rng(5)
    v, u = np.mgrid[0:40, 0:50]
    grid = np.column_stack([u.ravel() * 0.05, v.ravel() * 0.05, 10 + rng.normal(0, 0.01, u.size)])
    specks = rng.uniform([0, 0, 8], [2.5, 2, 12], (60, 3))
    points = np.vstack([grid, specks, grid[:30]])  # 30 duplicated points: their mean distance can be 0
    for neighbours, ratio in ((20, 2.0), (4, 0.5), (1, 1.0)):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        expected = np.asarray(cloud.remove_statistical_outlier(neighbours, ratio)[1])
        assert np.array_equal(statistical_inliers(points, neighbours, ratio), expected)
    kept = statistical_inliers(points, 20, 2.0)
    assert np.isin(np.arange(len(grid), len(grid) + 60), kept).mean() < 0.5


def test_ransac_plane_finds_the_wall_among_outliers_and_repeats_exactly():
    rng = np.random.default_rng(3)
    wall = np.column_stack([rng.uniform(-5, 5, 4000), rng.uniform(0, 8, 4000), 10 + rng.normal(0, 0.005, 4000)])
    clutter = rng.uniform([-5, 0, 4], [5, 8, 9.5], (3000, 3))  # 43 % of the points, all in front of the wall
    points = np.vstack([wall, clutter])
    normal, offset, inliers = ransac_plane(points, 0.03, 200, seed=7)
    assert abs(abs(normal[2]) - 1) < 1e-4 and abs(abs(offset) - 10) < 2e-3
    assert inliers[:4000].all() and inliers[4000:].mean() < 0.01
    again = ransac_plane(points, 0.03, 200, seed=7)
    assert np.array_equal(again[0], normal) and again[1] == offset and np.array_equal(again[2], inliers)
    with pytest.raises(ValueError, match="collinear"):
        ransac_plane(np.column_stack([np.arange(5.0), np.zeros(5), np.zeros(5)]), 0.1)
