"""Facade element instances and their protrusions.

Instances: connected components of each element class on the label grid
(blob detection), a minimum-area rectangle fitted to each (the paper's
rectangle assumption), the outline polygon kept where the blob is not
rectangular (arched doors and windows).

Protrusion: the element's points against the building wall in a band of
``band_px`` pixels around it. The wall's plane is fitted to the band's 3D
points (least squares), and the protrusion is the mean (or the median:
``robust``) signed distance of the element's points behind that plane, metres,
positive into the wall (the paper's Table 1 sign). On a frontal view this is
the paper's mean depth difference; on an oblique one it is still measured
along the wall's normal.

Hollow openings (the room is seen through them) are those deeper than
``hollow_depth_m``: no wall is that thick, and the mesh stage cuts them out.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import cv2
import numpy as np
import pandas as pd
from scipy import ndimage

from .classes import ClassScheme
from .plane import fit_plane

log = logging.getLogger(__name__)

RECTANGULAR = 0.95  # blobs filling at least this share of their rectangle count as rectangles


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

    @property
    def name(self) -> str:
        return f"{self.cls}_{self.instance}"


def find_elements(labels: np.ndarray, scheme: ClassScheme, classes=("window", "door"), min_area_px: int = 30) -> tuple[list[Element], np.ndarray]:
    """Element instances of ``classes`` in a label grid (h, w) and the instance map (h, w) int32."""
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels must be (h, w), got {labels.shape}")
    instances = np.zeros(labels.shape, dtype=np.int32)
    elements = []
    for cls in classes:
        components, count = ndimage.label(labels == scheme.index(cls))
        for k in range(1, count + 1):
            mask = components == k
            area = int(mask.sum())
            if area < min_area_px:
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
            elements.append(Element(instance, cls, (float(cx), float(cy), float(w), float(h), float(angle)), polygon, area, bool(rectangular)))
    return elements, instances


def with_protrusions(elements: list[Element], instances: np.ndarray, points: np.ndarray, wall: np.ndarray, band_px: int = 6, robust: bool = False) -> list[Element]:
    """Elements with their protrusion from the 3D points (h, w, 3) of the grid; ``wall`` (h, w) bool."""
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
        value = float(np.median(distance) if robust else np.mean(distance))
        out.append(replace(element, protrusion_m=value, wall_points=int(band.sum())))
    return out


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares plane of (n, 3) camera-frame points: centre and unit normal pointing away from the camera."""
    centre, axes = fit_plane(points)
    normal = axes[2]
    return centre, normal if normal @ centre > 0 else -normal


COLUMNS = ["facade", "element", "class", "instance", "cx_px", "cy_px", "width_px", "height_px", "angle_deg", "rectangular", "polygon_px",
           "area_px", "area_m2", "s_min_m", "s_max_m", "t_min_m", "t_max_m", "protrusion_m", "protrusion_method", "wall_points", "hollow"]


def elements_table(facade: str, elements: list[Element], metres_per_pixel: tuple[float, float] | None, grid_shape: tuple[int, int], method: str,
                   hollow_depth_m: float = 2.0) -> pd.DataFrame:
    """``elements.csv`` rows: class, id, rectangle and polygon in grid pixels, area, extent on the facade (metres), protrusion,
    and whether the opening is hollow (protrusion beyond ``hollow_depth_m``)."""
    rows = []
    height = grid_shape[0]
    for e in elements:
        row = {
            "facade": facade, "element": e.name, "class": e.cls, "instance": e.instance,
            "cx_px": round(e.rect[0], 2), "cy_px": round(e.rect[1], 2), "width_px": round(e.rect[2], 2), "height_px": round(e.rect[3], 2),
            "angle_deg": round(e.rect[4], 2), "rectangular": e.rectangular,
            "polygon_px": ";".join(f"{x:.0f},{y:.0f}" for x, y in e.polygon), "area_px": e.area_px,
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
        row.update(protrusion_m=round(e.protrusion_m, 4), protrusion_method=method, wall_points=e.wall_points,
                   hollow=bool(e.protrusion_m > hollow_depth_m))
        rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)
