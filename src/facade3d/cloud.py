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
from .exchange import atomic_path, read_ply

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


def wall_mask(cloud: np.ndarray) -> np.ndarray:
    """The wall points (n,) bool of a labelled cloud: the building class, outside any feature (openings)."""
    from .classes import ETRIMS

    wall = cloud["class"] == ETRIMS.index("building")
    if "feature" in cloud.dtype.names:
        wall &= cloud["feature"] == 0
    return wall


def write_cloud_ply(path: str | PathLike[str], cloud: np.ndarray, comments: list[str] = ()) -> None:
    """Binary little-endian PLY of a structured vertex array (plyfile; open3d and CloudCompare read it)."""
    from plyfile import PlyData, PlyElement

    data = PlyData([PlyElement.describe(np.asarray(cloud), "vertex")], text=False, byte_order="<", comments=list(comments))
    with atomic_path(path) as tmp:
        data.write(str(tmp))


def read_cloud_ply(path: str | PathLike[str]) -> np.ndarray:
    """The vertex array of a PLY cloud (:func:`facade3d.exchange.read_ply`: InputError naming a bad file)."""
    return read_ply(path).fields


#: ASPRS LAS classification of each facade class name (LAS 1.4 R15, table 17); others 1 (unclassified).
ASPRS = {"building": 6, "window": 6, "door": 6, "vegetation": 5, "road": 11, "pavement": 2}


def write_cloud_las(path: str | PathLike[str], cloud: np.ndarray, scheme: ClassScheme, origin, crs) -> None:
    """LAS 1.4 (point format 7) of a registered cloud in absolute campaign coordinates (laspy).

    cloud : structured vertex array, x/y/z local (campaign minus ``origin``, a
    :class:`~facade3d.crs.LocalOrigin`); crs : the campaign's pyproj CRS, written as a WKT VLR.
    LAS stores integers: offsets are the local origin and the scale 1 mm, so no
    precision is lost. ASPRS classes in ``classification``; the scheme's own class,
    instance, feature and hollow as extra dimensions.
    """
    import laspy

    cloud = np.asarray(cloud)
    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = np.asarray(origin.offset, dtype=np.float64)
    header.scales = np.array([0.001, 0.001, 0.001])
    header.add_crs(crs)
    extra = [name for name in ("class", "instance", "feature", "hollow") if name in cloud.dtype.names]
    header.add_extra_dims([laspy.ExtraBytesParams(name=f"facade_{name}" if name == "class" else name, type=cloud.dtype[name].str) for name in extra])
    las = laspy.LasData(header)
    absolute = origin.to_campaign(np.column_stack([cloud["x"], cloud["y"], cloud["z"]]))
    las.x, las.y, las.z = absolute.T
    las.red, las.green, las.blue = (cloud[c].astype(np.uint16) * 257 for c in ("red", "green", "blue"))
    table = np.array([ASPRS.get(name, 1) for name in scheme.names], dtype=np.uint8)
    las.classification = table[cloud["class"]]
    for name in extra:
        las[f"facade_{name}" if name == "class" else name] = cloud[name]
    with atomic_path(path) as tmp:
        las.write(str(tmp))
