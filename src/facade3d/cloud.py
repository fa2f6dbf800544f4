"""The labelled point cloud: one point per grid pixel with depth, coloured by class.

Points are in the reference camera's frame (x right, y down, z forward,
metres; see :mod:`facade3d.grid`), small numbers, stored as float32. Each
point keeps its grid pixel (``u``, ``v``) so the cloud maps one-to-one onto
``labels.png``; pixels without depth (sky) have no point.
"""

from __future__ import annotations

from os import PathLike

import numpy as np

from .classes import ClassScheme
from .exchange import atomic_path

VERTEX = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
          ("class", "u1"), ("instance", "i4"), ("u", "u2"), ("v", "u2")]


def labelled_cloud(points: np.ndarray, labels: np.ndarray, instances: np.ndarray, scheme: ClassScheme) -> np.ndarray:
    """Structured vertex array (n,) from grid points (h, w, 3), labels (h, w) and instances (h, w)."""
    points = np.asarray(points)
    if points.shape[:2] != labels.shape or labels.shape != instances.shape or points.shape[2:] != (3,):
        raise ValueError(f"points {points.shape}, labels {labels.shape} and instances {instances.shape} must share (h, w)")
    keep = np.isfinite(points).all(axis=2)
    v, u = np.nonzero(keep)
    cloud = np.empty(len(u), dtype=VERTEX)
    cloud["x"], cloud["y"], cloud["z"] = points[v, u].T
    colours = scheme.colorize(labels[v, u])
    cloud["red"], cloud["green"], cloud["blue"] = colours.T
    cloud["class"] = labels[v, u]
    cloud["instance"] = instances[v, u]
    cloud["u"], cloud["v"] = u, v
    return cloud


def write_cloud_ply(path: str | PathLike[str], cloud: np.ndarray, comments: list[str] = ()) -> None:
    """Binary little-endian PLY of a structured vertex array (plyfile; open3d and CloudCompare read it)."""
    from plyfile import PlyData, PlyElement

    data = PlyData([PlyElement.describe(np.asarray(cloud), "vertex")], text=False, byte_order="<", comments=list(comments))
    with atomic_path(path) as tmp:
        data.write(str(tmp))


def read_cloud_ply(path: str | PathLike[str]) -> np.ndarray:
    """The vertex array of a PLY cloud."""
    from plyfile import PlyData

    return PlyData.read(str(path))["vertex"].data
