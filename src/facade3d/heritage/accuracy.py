"""Accuracy of the heritage outputs against a synthetic campaign's truth (benchmarks, not the workflow).

- :func:`true_opening_rings`: a wall's true opening outlines (``scene.json``) on an elevation frame;
- :func:`dxf_opening_rings`: the opening outlines an elevation drawing (DXF) draws, one ring each;
- :func:`outline_errors`: each drawn opening's mean boundary distance to the true outline it lies on;
- :func:`control_point_scale`: the orthophoto's scale from control points marked in its texture,
  found again in the rendered orthophoto and compared with their surveyed positions.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from shapely.geometry import Polygon

from ..crs import LocalOrigin
from .elevation_frame import ElevationFrame, mean_boundary_distance, rectangle_ring, round_arch_ring
from .orthophoto import render_orthophoto

#: Colour of the control points' marks in the texture (found again by it in the orthophoto).
MARK_RGB = (255, 0, 255)


def true_opening_rings(scene: dict, wall: str, frame: ElevationFrame) -> list[tuple[str, str, np.ndarray]]:
    """(name, kind, ring (k, 2) in the frame's s, t metres) of every opening of ``wall`` in a
    synthetic campaign's ``scene.json`` record (wall metres, the scene's local origin)."""
    record = scene["walls"][wall]
    scene_origin = np.array([scene["local_origin"][k] for k in "ENH"], dtype=np.float64)
    origin = np.asarray(record["origin_local"], dtype=np.float64)
    axis = np.asarray(record["axis"], dtype=np.float64)
    rings = []
    for o in record["openings"]:
        s0, t0, s1, t1 = o["s0"], o["t0"], o["s0"] + o["width"], o["t0"] + o["height"]
        ring = round_arch_ring(s0, t0, s1, t1, segments=96) if o["arch"] else rectangle_ring(s0, t0, s1, t1)
        points = scene_origin + origin + ring[:, :1] * axis + ring[:, 1:] * np.array([0.0, 0.0, 1.0])
        rings.append((o["name"], o["kind"], frame.to_frame(points)[:, :2]))
    return rings


def dxf_opening_rings(
    path, layers: dict[str, str] | None = None, sagitta_m: float = 0.001, join_m: float = 0.001
) -> list[tuple[str, np.ndarray]]:
    """(class, ring (k, 2) in the drawing's s, t metres) of every opening drawn in an elevation
    drawing (:func:`facade3d.heritage.write_elevation_dxf`): a closed polyline, or the open
    polyline and the arc of an arched head (joined where their ends meet within ``join_m``);
    curves are flattened to ``sagitta_m``. ``layers``: layer -> class (default WINDOW, DOOR)."""
    import ezdxf
    from ezdxf import path as dxf_path

    layers = layers or {"WINDOW": "window", "DOOR": "door"}
    msp = ezdxf.readfile(path).modelspace()
    rings = []
    for layer, cls in layers.items():
        pieces = [
            np.array([(v.x, v.y) for v in dxf_path.make_path(e).flattening(sagitta_m)])
            for e in msp.query(f'*[layer=="{layer}"]')
            if e.dxftype() in ("LWPOLYLINE", "ARC", "LINE", "POLYLINE")
        ]
        while pieces:
            chain = pieces.pop(0)
            joined = True
            while joined and np.linalg.norm(chain[0] - chain[-1]) > join_m:
                joined = False
                for k, piece in enumerate(pieces):
                    if np.linalg.norm(piece[0] - chain[-1]) <= join_m:
                        chain, joined = np.vstack([chain, piece[1:]]), True
                    elif np.linalg.norm(piece[-1] - chain[-1]) <= join_m:
                        chain, joined = np.vstack([chain, piece[::-1][1:]]), True
                    if joined:
                        pieces.pop(k)
                        break
            if np.linalg.norm(chain[0] - chain[-1]) <= join_m:
                chain = chain[:-1]
            if len(chain) >= 3:
                rings.append((cls, chain))
    return rings


def outline_errors(drawn: list[tuple[str, np.ndarray]], truth: list[tuple[str, str, np.ndarray]]) -> list[dict]:
    """Per drawn opening (class, ring): the true opening its outline overlaps most (``None`` when
    none) and the mean boundary distance (metres) between the two outlines."""
    rows = []
    for cls, ring in drawn:
        polygon = Polygon(ring).buffer(0)
        overlap = [polygon.intersection(Polygon(true).buffer(0)).area for _, _, true in truth]
        best = int(np.argmax(overlap)) if overlap and max(overlap) > 0 else None
        rows.append(
            {
                "class": cls,
                "true_opening": None if best is None else truth[best][0],
                "true_class": None if best is None else truth[best][1],
                "mean_boundary_distance_m": np.nan if best is None else mean_boundary_distance(ring, truth[best][2]),
            }
        )
    return rows


def control_point_scale(
    vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray,
    texture: np.ndarray,
    origin: LocalOrigin,
    frame: ElevationFrame,
    gsd_m: float,
    texture_px: np.ndarray,
    surveyed: np.ndarray,
    radius_px: float = 3.0,
) -> dict:
    """The orthophoto's scale measured by control points.

    Each control point is marked (a disc of ``radius_px`` in :data:`MARK_RGB`) at its pixel
    ``texture_px`` (n, 2; column, row, pixel centres on integers) in a copy of the texture; the
    orthophoto of the textured mesh (:func:`render_orthophoto`, arguments as there) is rendered,
    the marks are found in it and their centres taken to campaign coordinates by the orthophoto's
    georeferencing. Returns the marks found of those drawn, the scale (least squares of their
    pairwise distances against the ``surveyed`` ones, (n, 3) campaign metres; 1 is true), the
    largest pairwise ratio's distance from 1, and the largest position error (metres).
    """
    marked = np.array(texture, dtype=np.uint8, copy=True)
    rows, cols = np.mgrid[0 : marked.shape[0], 0 : marked.shape[1]]
    texture_px = np.asarray(texture_px, dtype=np.float64)
    surveyed = np.asarray(surveyed, dtype=np.float64)
    for col, row in texture_px:
        marked[(cols - col) ** 2 + (rows - row) ** 2 <= radius_px**2] = MARK_RGB
    ortho = render_orthophoto(vertices, faces, uv, marked, origin, frame, gsd_m)
    rgb = ortho.image[..., :3].astype(np.int32)
    mark = (ortho.image[..., 3] == 255) & (rgb[..., 0] > 200) & (rgb[..., 1] < 80) & (rgb[..., 2] > 200)
    labels, count = ndimage.label(mark)
    centres = np.array(ndimage.center_of_mass(mark, labels, range(1, count + 1))).reshape(-1, 2)
    found = ortho.pixel_to_campaign(centres[:, 1] + 0.5, centres[:, 0] + 0.5) if count else np.empty((0, 3))
    # each mark is the control point nearest to it; a control point found twice (or not at all) is left out
    nearest = np.linalg.norm(found[:, None] - surveyed[None], axis=2).argmin(axis=1) if count else np.empty(0, dtype=int)
    unique = [k for k in range(count) if (nearest == nearest[k]).sum() == 1]
    found, truth = found[unique], surveyed[nearest[unique]]
    result = {"marks": len(texture_px), "found": len(unique), "scale": np.nan, "max_ratio_off": np.nan, "max_error_m": np.nan}
    if len(unique) >= 2:
        a, b = np.triu_indices(len(unique), 1)
        d_found = np.linalg.norm(found[a] - found[b], axis=1)
        d_true = np.linalg.norm(truth[a] - truth[b], axis=1)
        result.update(
            scale=float(d_found @ d_true / (d_true @ d_true)),
            max_ratio_off=float(np.abs(d_found / d_true - 1.0).max()),
            max_error_m=float(np.linalg.norm(found - truth, axis=1).max()),
        )
    return result
