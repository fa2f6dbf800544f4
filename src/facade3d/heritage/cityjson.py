"""CityJSON 2.0 LoD3 façade: a ``Building`` with one MultiSurface in the campaign CRS.

Surfaces (CityJSON 2.0 semantic types): the wall (WallSurface) with every
opening as a hole; each opening's own surface (Window or Door, ``parent`` the
wall), set back by its measured recess when it has one (protrusion > 0, not
hollow), the reveals (the recess's sides, WallSurface) joining it to the wall.
Rings are counter-clockwise seen from outside (normals point out of the
building, into the opening for reveals). Vertices are integers with
``transform`` (default 1 mm), deduplicated.
"""

from __future__ import annotations

import json
import logging
from os import PathLike

import numpy as np

from ..crs import parse_crs
from ..exchange import atomic_path
from .elevation_frame import ElevationFrame, OpeningOutline

log = logging.getLogger(__name__)

SEMANTIC = {"window": "Window", "door": "Door"}


def reference_system_url(crs: str) -> str | None:
    """OGC CRS URL (``https://www.opengis.net/def/crs/EPSG/0/2100``) of a CRS with an authority code, else None."""
    parsed = parse_crs(crs)
    authority = parsed.to_authority()
    if authority is None:
        return None
    name, code = authority
    return f"https://www.opengis.net/def/crs/{name}/0/{code}"


def facade_cityjson(
    frame: ElevationFrame,
    openings: list[OpeningOutline],
    building_id: str,
    *,
    scale_m: float = 0.001,
    recess: bool = True,
    attributes: dict | None = None,
) -> dict:
    """CityJSON 2.0 document (dict) of the façade.

    frame : the façade's elevation frame (campaign CRS, its ``crs`` is the reference system); openings : façade
    metres; scale_m : vertex quantisation (metres); recess : set openings back by their protrusion (with reveals),
    else every opening lies in the wall plane. A CRS without an authority code gets no referenceSystem (warning).
    """
    if not scale_m > 0:
        raise ValueError(f"scale_m must be positive, got {scale_m}")
    w, h = frame.width_m, frame.height_m
    outer = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    rings_3d: list[list[np.ndarray]] = []  # surfaces: each a list of rings (k, 3) in s, t, n
    values: list[int] = []
    types = ["WallSurface"]
    surface_index: dict[str, int] = {}

    def on_plane(ring: np.ndarray, n: float = 0.0) -> np.ndarray:
        return np.column_stack([ring, np.full(len(ring), n)])

    wall = [on_plane(outer)] + [on_plane(o.ring[::-1]) for o in openings]  # holes clockwise
    rings_3d.append(wall)
    values.append(0)
    for opening in openings:
        semantic = SEMANTIC.get(opening.cls)
        if semantic is None:
            raise ValueError(f"opening {opening.name}: class {opening.cls!r} has no CityJSON surface (known: {', '.join(SEMANTIC)})")
        if semantic not in surface_index:
            surface_index[semantic] = len(types)
            types.append(semantic)
        depth = (
            opening.protrusion_m
            if recess and np.isfinite(opening.protrusion_m) and opening.protrusion_m > 0 and not opening.hollow
            else 0.0
        )
        rings_3d.append([on_plane(opening.ring, -depth)])
        values.append(surface_index[semantic])
        if depth > 0:
            ring = opening.ring
            for a, b in zip(ring, np.roll(ring, -1, axis=0)):
                rings_3d.append([np.array([[*a, 0.0], [*b, 0.0], [*b, -depth], [*a, -depth]])])
                values.append(0)

    campaign = [[frame.to_campaign(r) for r in surface] for surface in rings_3d]
    everything = np.vstack([r for surface in campaign for r in surface])
    translate = np.floor(everything.min(axis=0))
    quantised = [[np.round((r - translate) / scale_m).astype(np.int64) for r in surface] for surface in campaign]
    table, boundaries, kept_values = {}, [], []
    for surface, value in zip(quantised, values):
        rings = []
        for ring in surface:
            ids = [table.setdefault(tuple(p), len(table)) for p in ring.tolist()]
            ids = [i for k, i in enumerate(ids) if i != ids[k - 1]]  # vertices closer than scale_m merge
            if len(set(ids)) != len(ids):
                raise ValueError(f"a ring of {building_id} touches itself at the {scale_m} m scale; use a finer scale_m")
            rings.append(ids)
        if len(rings[0]) < 3:
            log.warning("%s: a surface narrower than %g m is left out", building_id, scale_m)
            continue
        boundaries.append([r for r in rings if len(r) >= 3])
        kept_values.append(value)
    values = kept_values
    vertices = [list(p) for p in table]
    semantics = {"surfaces": [{"type": t} for t in types], "values": values}
    children = [i for i, t in enumerate(types) if i > 0]
    if children:
        semantics["surfaces"][0]["children"] = children
        for i in children:
            semantics["surfaces"][i]["parent"] = 0
    low, high = everything.min(axis=0), everything.max(axis=0)
    metadata = {"geographicalExtent": [float(v) for v in (*low, *high)], "title": f"façade {building_id} (facade3d, LoD3)"}
    url = reference_system_url(frame.crs)
    if url is None:
        log.warning("CRS %s has no authority code: the CityJSON file gets no referenceSystem", frame.crs)
    else:
        metadata["referenceSystem"] = url
    building = {"type": "Building", "geometry": [{"type": "MultiSurface", "lod": "3", "boundaries": boundaries, "semantics": semantics}]}
    if attributes:
        building["attributes"] = dict(attributes)
    return {
        "type": "CityJSON",
        "version": "2.0",
        "transform": {"scale": [scale_m] * 3, "translate": [float(v) for v in translate]},
        "metadata": metadata,
        "CityObjects": {building_id: building},
        "vertices": vertices,
    }


def write_cityjson(path: str | PathLike[str], data: dict) -> None:
    """Compact JSON (``.city.json``), written atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, separators=(",", ":")) + "\n", encoding="utf-8")
