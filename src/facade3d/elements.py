"""Facade element instances and their protrusions.

Instances: connected components of each element class on the label grid
(blob detection), a minimum-area rectangle fitted to each (the paper's
rectangle assumption), the outline polygon kept where the blob is not
rectangular (arched doors and windows).

Protrusion: the element's points against the building wall in a band of
``band_px`` pixels around it. The wall's plane is fitted to the band's 3D
points (least squares), and the element's points' signed distances behind that
plane (metres, positive into the wall: the paper's Table 1 sign) give the
protrusion, by ``method``:

- ``back_face`` (default): the depth of the opening's back face, the densest 1 cm
  mode of the distances refined by the median of the points within
  ``BACK_FACE_BAND_M`` of it. The reveals seen at an angle spread over every depth
  between the wall and the back face, so they neither form the mode nor pull it.
- ``median`` or ``mean`` (the paper's mean depth difference) of all the points:
  reveals pull these towards the wall (a 1.8 m door seen at 30 degrees: 0.7 m short).

Where the survey measured points on an opening's back face (``survey_protrusions``:
outline-coded points behind the wall plane that project into the blob) their median
depth takes precedence, and where the survey outlines an opening without back-face
points its reveal seen in the photo may (:mod:`facade3d.reveal`); ``protrusion_source``
says which (``survey``, ``reveal``, ``depth``).

Hollow openings (the room is seen through them) are those deeper than
``hollow_depth_m``: no wall is that thick, and the mesh stage cuts them out.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import cv2
import numpy as np
import pandas as pd
from scipy import ndimage

from .classes import ClassScheme
from .plane import fit_plane

log = logging.getLogger(__name__)

RECTANGULAR = 0.95  # blobs filling at least this share of their rectangle count as rectangles
PROTRUSION_METHODS = ("back_face", "median", "mean")
BACK_FACE_BIN_M = 0.01
BACK_FACE_BAND_M = 0.03
COMPACT = 0.7  # profile_cuts: the share of its rectangle each part fills
VALLEY = 0.6  # profile_cuts: a column (row) at most this share of the highest on either side parts two openings


@dataclass(frozen=True)
class Element:
    """One element instance on the grid.

    instance : 1-based id (0 = none in the instance map); rect : (cx, cy, w, h, angle_deg) in grid pixels;
    polygon : (k, 2) outline in grid pixels; area_px : pixels; rectangular : fills its rectangle.
    """

    instance: int
    cls: str
    rect: tuple[float, float, float, float, float]
    polygon: np.ndarray
    area_px: int
    rectangular: bool
    protrusion_m: float = float("nan")
    wall_points: int = 0
    spread_m: float = float("nan")
    source: str = "depth"
    depth_protrusion_m: float = float("nan")

    @property
    def name(self) -> str:
        return f"{self.cls}_{self.instance}"


def profile_cuts(mask: np.ndarray, min_area_px: int, valley: float = VALLEY) -> list[np.ndarray]:
    """A blob (boolean mask) cut into the openings a row of them makes when the segmentation bridges the
    piers or spandrels between them (X-Y cuts of document layout analysis): where the blob's column (or row)
    profile, its pixels per column, falls in its interior to at most ``valley`` of the highest column on
    either side, the blob is cut there (at the deepest such column, then each part again, both ways), as
    long as each part keeps ``min_area_px`` pixels, its highest column is at least half the other
    part's, it spans at least a third as many columns, and it fills ``COMPACT`` of the rectangle of its
    columns and highest column (a ragged edge's sliver, a ragged blob, is no row of openings). The valley's
    own columns (the bridge: those at most ``valley`` of the lower side's highest) go to neither part, so
    the pier read as opening is not recessed with them. A convex blob (a window, an arched door) has no such
    valley and stays whole. Returns the parts' masks (the blob itself when nothing is cut)."""
    parts, done = [mask], []
    while parts:
        part = parts.pop()
        cut = _deepest_cut(part, min_area_px, valley)
        if cut is None:
            done.append(part)
            continue
        axis, start, stop = cut
        lines = np.arange(part.shape[1 - axis])
        before = part & np.expand_dims(lines < start, axis=axis)
        after = part & np.expand_dims(lines >= stop, axis=axis)
        parts += [before, after]
    return done


def _deepest_cut(mask: np.ndarray, min_area_px: int, valley: float) -> tuple[int, int, int] | None:
    """(axis, start, stop) of the deepest profile valley of ``mask`` (axis 0: columns, 1: rows; the valley's
    lines start..stop-1, those at most ``valley`` of the lower side's highest), or None."""
    best, best_ratio = None, valley
    for axis in (0, 1):
        profile = mask.sum(axis=axis)
        filled = np.nonzero(profile)[0]
        if len(filled) < 3:
            continue
        profile = profile[filled[0] : filled[-1] + 1]
        left, right = np.maximum.accumulate(profile), np.maximum.accumulate(profile[::-1])[::-1]
        area = np.cumsum(profile)
        for i in range(1, len(profile) - 1):
            (low, high), (short, long) = sorted((left[i - 1], right[i + 1])), sorted((i + 1, len(profile) - i - 1))
            ratio = profile[i] / low
            if ratio > best_ratio or low < high / 2 or short < long / 3 or min(area[i], area[-1] - area[i]) < min_area_px:
                continue
            compact = area[i] >= COMPACT * (i + 1) * left[i] and area[-1] - area[i] >= COMPACT * (len(profile) - i - 1) * right[i + 1]
            if compact:
                low_lines = profile <= valley * low
                start, stop = i, i + 1
                while start > 0 and low_lines[start - 1]:
                    start -= 1
                while stop < len(profile) and low_lines[stop]:
                    stop += 1
                best, best_ratio = (axis, filled[0] + start, filled[0] + stop), ratio
    return best


def find_elements(
    labels: np.ndarray,
    scheme: ClassScheme,
    classes=("window", "door"),
    min_area_px: int = 30,
    valley: float | None = VALLEY,
    class_min_area_px: Mapping[str, int] | None = None,
) -> tuple[list[Element], np.ndarray]:
    """Element instances of ``classes`` in a label grid (h, w) and the instance map (h, w) int32: connected
    components, each cut where its profile has a valley (:func:`profile_cuts`; ``valley`` None: not cut).
    A part under ``min_area_px`` pixels, or under its class's ``class_min_area_px``, is no element."""
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels must be (h, w), got {labels.shape}")
    instances = np.zeros(labels.shape, dtype=np.int32)
    elements = []
    for cls in classes:
        components, count = ndimage.label(labels == scheme.index(cls))
        blobs = (components == k for k in range(1, count + 1))
        if valley is not None:
            blobs = (part for blob in blobs for part in profile_cuts(blob, min_area_px, valley))
        smallest = max(min_area_px, (class_min_area_px or {}).get(cls, 0))
        for mask in blobs:
            area = int(mask.sum())
            if area < smallest:
                continue
            contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            contour = max(contours, key=cv2.contourArea)
            (cx, cy), (w, h), angle = cv2.minAreaRect(contour)
            rectangular = area >= RECTANGULAR * (w + 1) * (h + 1)  # the rectangle of pixel centres, grown to pixel edges
            polygon = cv2.approxPolyDP(contour, 1.0, True)[:, 0, :].astype(np.float64)
            if len(polygon) < 3:  # a blob one or two pixels thin: its rectangle is the outline
                polygon = cv2.boxPoints(((cx, cy), (w, h), angle)).astype(np.float64)
            instance = len(elements) + 1
            instances[mask] = instance
            elements.append(
                Element(instance, cls, (float(cx), float(cy), float(w), float(h), float(angle)), polygon, area, bool(rectangular))
            )
    return elements, instances


def back_face_depth(distance: np.ndarray) -> tuple[float, float]:
    """Depth of an opening's back face from its points' distances (n,) behind the wall, and its spread
    (1.4826 x the median absolute deviation of the points near the face)."""
    distance = np.asarray(distance, dtype=np.float64)
    edges = np.arange(distance.min(), distance.max() + 2 * BACK_FACE_BIN_M, BACK_FACE_BIN_M)
    counts = np.convolve(np.histogram(distance, edges)[0], np.ones(3), mode="same")
    mode = edges[int(np.argmax(counts))] + BACK_FACE_BIN_M / 2
    near = distance[np.abs(distance - mode) <= BACK_FACE_BAND_M]
    value = float(np.median(near))
    return value, float(1.4826 * np.median(np.abs(near - value)))


def with_protrusions(
    elements: list[Element],
    instances: np.ndarray,
    points: np.ndarray,
    wall: np.ndarray,
    band_px: int = 6,
    method: str = "back_face",
    hollow_depth_m: float = 2.0,
) -> list[Element]:
    """Elements with their protrusion from the 3D points (h, w, 3) of the grid; ``wall`` (h, w) bool; ``method``
    one of PROTRUSION_METHODS. Openings whose median point lies beyond ``hollow_depth_m`` (a room seen through
    them) have no back face: their median is kept, and marks them hollow."""
    if method not in PROTRUSION_METHODS:
        raise ValueError(f"protrusion method {method!r} is not one of {', '.join(PROTRUSION_METHODS)}")
    out = []
    finite = np.isfinite(points).all(axis=2)
    for element in elements:
        inside = (instances == element.instance) & finite
        band = ndimage.binary_dilation(instances == element.instance, iterations=band_px) & (instances == 0) & wall & finite
        if inside.sum() < 3 or band.sum() < 3:
            log.warning("%s: too few points for a protrusion (%d inside, %d wall)", element.name, inside.sum(), band.sum())
            out.append(element)
            continue
        centre, normal = _plane(points[band])
        distance = (points[inside] - centre) @ normal
        if method == "back_face" and np.median(distance) <= hollow_depth_m:
            value, spread = back_face_depth(distance)
        else:
            value = float(np.median(distance) if method == "median" else np.mean(distance))
            spread = float(np.std(distance))
        out.append(replace(element, protrusion_m=value, wall_points=int(band.sum()), spread_m=spread, depth_protrusion_m=value))
    return out


def survey_protrusions(
    elements: list[Element],
    instances: np.ndarray,
    grid,
    camera,
    planes,
    survey_local: np.ndarray,
    codes: np.ndarray,
    outline_codes=("opening",),
    min_depth_m: float = 0.05,
    max_depth_m: float = 3.0,
    band_px: int = 2,
) -> list[Element]:
    """Elements whose back face the survey measured: outline-coded survey points (k, 3) local metres at least
    ``min_depth_m`` (and at most ``max_depth_m``) behind the nearest wall plane that project (through ``camera``, the resected reference photo)
    into the element's blob grown by ``band_px``. Their median depth becomes the protrusion (source ``survey``)."""
    candidates = np.isin(np.asarray(codes).astype(str), outline_codes)
    if not candidates.any() or not planes:
        return elements
    chosen = np.asarray(survey_local, dtype=np.float64)[candidates]
    behind = np.stack([-p.signed_distance(chosen) for p in planes])
    depth = behind[np.argmin(np.abs(behind), axis=0), np.arange(len(chosen))]
    pixels, z = camera.project(chosen)
    on_grid = np.rint(grid.from_photo(grid.reference, pixels)).astype(int)
    height, width = instances.shape
    visible = (
        (z > 0)
        & (on_grid[:, 0] >= 0)
        & (on_grid[:, 0] < width)
        & (on_grid[:, 1] >= 0)
        & (on_grid[:, 1] < height)
        & (depth >= min_depth_m)
        & (depth <= max_depth_m)
    )
    out = []
    for element in elements:
        blob = ndimage.binary_dilation(instances == element.instance, iterations=band_px)
        hits = visible.copy()
        hits[visible] = blob[on_grid[visible, 1], on_grid[visible, 0]]
        if hits.sum() >= 1:
            value = float(np.median(depth[hits]))
            spread = float(1.4826 * np.median(np.abs(depth[hits] - value)))
            log.info(
                "%s: back face from %d survey point(s): %.3f m (depth source: %.3f m)",
                element.name,
                hits.sum(),
                value,
                element.protrusion_m,
            )
            element = replace(element, protrusion_m=value, spread_m=spread, source="survey")
        out.append(element)
    return out


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane of (n, 3) camera-frame points: centre and unit normal pointing away from the camera."""
    centre, axes = fit_plane(points)
    normal = axes[2]
    return centre, normal if normal @ centre > 0 else -normal


COLUMNS = [
    "facade",
    "element",
    "class",
    "instance",
    "cx_px",
    "cy_px",
    "width_px",
    "height_px",
    "angle_deg",
    "rectangular",
    "polygon_px",
    "area_px",
    "area_m2",
    "s_min_m",
    "s_max_m",
    "t_min_m",
    "t_max_m",
    "protrusion_m",
    "protrusion_method",
    "protrusion_source",
    "protrusion_spread_m",
    "depth_protrusion_m",
    "wall_points",
    "hollow",
]


def class_min_area_px(min_area_m2: Mapping[str, float], metres_per_pixel: tuple[float, float] | None) -> dict[str, int]:
    """Each class's smallest element in grid pixels from its smallest in square metres (no door is
    0.3 m wide), on a grid of ``metres_per_pixel``; none without the façade's metric scale."""
    if metres_per_pixel is None:
        return {}
    pixel_m2 = metres_per_pixel[0] * metres_per_pixel[1]
    return {cls: math.ceil(area / pixel_m2) for cls, area in min_area_m2.items()}


def elements_table(
    facade: str,
    elements: list[Element],
    metres_per_pixel: tuple[float, float] | None,
    grid_shape: tuple[int, int],
    method: str,
    hollow_depth_m: float = 2.0,
) -> pd.DataFrame:
    """``elements.csv`` rows: class, id, rectangle and polygon in grid pixels, area, extent on the facade (metres), protrusion,
    and whether the opening is hollow (protrusion beyond ``hollow_depth_m``)."""
    rows = []
    height = grid_shape[0]
    for e in elements:
        row = {
            "facade": facade,
            "element": e.name,
            "class": e.cls,
            "instance": e.instance,
            "cx_px": round(e.rect[0], 2),
            "cy_px": round(e.rect[1], 2),
            "width_px": round(e.rect[2], 2),
            "height_px": round(e.rect[3], 2),
            "angle_deg": round(e.rect[4], 2),
            "rectangular": e.rectangular,
            "polygon_px": ";".join(f"{x:.0f},{y:.0f}" for x, y in e.polygon),
            "area_px": e.area_px,
        }
        if metres_per_pixel is not None:
            mx, my = metres_per_pixel
            xs, ys = e.polygon[:, 0], e.polygon[:, 1]
            row.update(
                area_m2=round(e.area_px * mx * my, 4),
                s_min_m=round(xs.min() * mx, 4),
                s_max_m=round((xs.max() + 1) * mx, 4),
                t_min_m=round((height - 1 - ys.max()) * my, 4),
                t_max_m=round((height - ys.min()) * my, 4),
            )
        row.update(
            protrusion_m=round(e.protrusion_m, 4),
            protrusion_method=method,
            protrusion_source=e.source,
            protrusion_spread_m=round(e.spread_m, 4),
            depth_protrusion_m=round(e.depth_protrusion_m, 4),
            wall_points=e.wall_points,
            hollow=bool(e.protrusion_m > hollow_depth_m),
        )
        rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)
