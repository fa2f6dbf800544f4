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
from .exchange import atomic_path, read_ply, with_ply_names, write_ply

VERTEX = [
    ("x", "f4"),
    ("y", "f4"),
    ("z", "f4"),
    ("red", "u1"),
    ("green", "u1"),
    ("blue", "u1"),
    ("class", "u1"),
    ("instance", "i4"),
    ("u", "u2"),
    ("v", "u2"),
]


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
    """Binary little-endian PLY of a structured vertex array (plyfile; open3d and CloudCompare read it).

    ``class``, ``instance``, ``feature``, ``hollow``, ``u`` and ``v`` are written as ``scalar_*``
    properties (:func:`facade3d.exchange.with_ply_names`), which CloudCompare keeps as scalar fields.
    """
    from plyfile import PlyData, PlyElement

    write_ply(
        path,
        PlyData([PlyElement.describe(with_ply_names(np.asarray(cloud)), "vertex")], text=False, byte_order="<", comments=list(comments)),
    )


def read_cloud_ply(path: str | PathLike[str]) -> np.ndarray:
    """The vertex array of a PLY cloud, fields by their in-memory names (:func:`facade3d.exchange.read_ply`: InputError naming a bad file)."""
    return read_ply(path).fields


#: ASPRS LAS classification of each facade class name (LAS 1.4 R15, table 17); others 1 (unclassified).
ASPRS = {"building": 6, "window": 6, "door": 6, "vegetation": 5, "road": 11, "pavement": 2}

#: The cloud's per-point properties kept as LAS extra-byte dimensions: property -> (LAS name, description).
LAS_EXTRA_DIMENSIONS = {
    "class": ("facade_class", "ETRIMS class index"),
    "instance": ("instance", "elements.csv instance, 0 = none"),
    "feature": ("feature", "feature region id, 0 = none"),
    "hollow": ("hollow", "1 = inside a hollow opening"),
}


def write_cloud_las(path: str | PathLike[str], cloud: np.ndarray, scheme: ClassScheme, origin, crs, photo_colours: np.ndarray) -> None:
    """LAS 1.4 (point format 7) of a registered cloud in absolute campaign coordinates (laspy).

    cloud : structured vertex array, x/y/z local (campaign minus ``origin``, a
    :class:`~facade3d.crs.LocalOrigin`); crs : the campaign's pyproj CRS; photo_colours :
    (n, 3) uint8 RGB of each point from the photo (the cloud's own colours are the class
    palette), written as 16-bit RGB.

    What LAS readers (PDAL, LAStools, QGIS, CloudCompare) check: every point is a single
    return (return number 1 of 1) and the header counts them per return; the CRS is one
    OGC coordinate system WKT VLR in WKT1 (GDAL flavour: the OGC 01-009 WKT the LAS 1.4
    specification names, and the one every reader parses) with the global-encoding WKT bit set; LAS
    stores integers, so offsets are the local origin and the scale 1 mm (no precision
    lost). ASPRS classes in ``classification``; the scheme's own class, instance, feature
    and hollow as extra-byte dimensions whose min/max statistics are the data's (laspy
    2.7 records the first point's value, so they are set before the writer rewrites the header).
    """
    import laspy
    from pyproj.enums import WktVersion

    cloud = np.asarray(cloud)
    photo_colours = np.asarray(photo_colours)
    if not len(cloud):
        raise ValueError("the cloud has no point to write to LAS")
    if photo_colours.shape != (len(cloud), 3) or photo_colours.dtype != np.uint8:
        raise ValueError(f"photo colours must be ({len(cloud)}, 3) uint8, one per point; got {photo_colours.dtype} {photo_colours.shape}")
    wkt = crs.to_wkt(WktVersion.WKT1_GDAL)
    if wkt is None:
        raise ValueError(f"the CRS {crs.name!r} has no WKT1 form, which LAS 1.4 readers need")
    header = laspy.LasHeader(point_format=7, version="1.4")
    header.offsets = np.asarray(origin.offset, dtype=np.float64)
    header.scales = np.array([0.001, 0.001, 0.001])
    header.vlrs.append(laspy.vlrs.known.WktCoordinateSystemVlr(wkt))
    header.global_encoding.wkt = True
    extra = {name: LAS_EXTRA_DIMENSIONS[name] for name in LAS_EXTRA_DIMENSIONS if name in cloud.dtype.names}
    header.add_extra_dims(
        [
            laspy.ExtraBytesParams(name=las_name, type=cloud.dtype[name].str, description=description)
            for name, (las_name, description) in extra.items()
        ]
    )
    las = laspy.LasData(header)
    absolute = origin.to_campaign(np.column_stack([cloud["x"], cloud["y"], cloud["z"]]))
    las.x, las.y, las.z = absolute.T
    las.return_number[:] = 1
    las.number_of_returns[:] = 1
    las.red, las.green, las.blue = (photo_colours[:, k].astype(np.uint16) * 257 for k in range(3))
    table = np.array([ASPRS.get(name, 1) for name in scheme.names], dtype=np.uint8)
    las.classification = table[cloud["class"]]
    for name, (las_name, _) in extra.items():
        las[las_name] = cloud[name]
    with atomic_path(path) as tmp, laspy.open(tmp, mode="w", header=las.header, do_compress=False) as writer:
        writer.write_points(las.points)
        _set_extra_byte_statistics(writer.header, {las_name: cloud[name] for name, (las_name, _) in extra.items()})


def _set_extra_byte_statistics(header, values: dict[str, np.ndarray]) -> None:
    """Write each extra-byte dimension's true min/max (``values``: LAS name -> that dimension's data) into ``header``."""
    for record in header.vlrs.get("ExtraBytesVlr")[0].extra_bytes_structs:
        data = values[record.name.decode("ascii")]
        record._raw_min()[:] = data.min()
        record._raw_max()[:] = data.max()
