"""Openings as the survey outlines them, on the elevation frame's plane, and the class their place says.

A model opening (from ``elements.csv``) that a surveyed outline (:func:`facade3d.openings.surveyed_openings`)
overlaps takes the survey's shape: the sill and the jambs as straight lines and the head as a straight
line or, where a circle fits its points much closer, a circular arc (a round or segmental arch). Each
outline point is assigned to the nearest part of the current shape and each part refit by least squares
(the lines upright, as the frame; the circle algebraically, then geometrically), a few times over.

An opening whose sill stands on the ground (within ``door_sill_m`` of the lowest surveyed point on the
wall, or of the façade's foot without a survey) is a door whatever the segmentation called it: windows
do not reach the ground. It is renamed ``door_N`` (its instance number kept).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np
import pandas as pd
import shapely
from scipy.optimize import least_squares
from shapely.geometry import LineString, Polygon

from ..openings import surveyed_openings
from .elevation_frame import Arc, ElevationFrame, OpeningOutline, arched_ring, rectangle_ring

log = logging.getLogger(__name__)

#: An arch replaces a straight head only when its RMS distance to the outline points is below this share of the rectangle's.
ARCH_GAIN = 0.5
#: A surveyed outline belongs to the model opening it overlaps most, if by at least this share of the smaller of the two.
MIN_OVERLAP = 0.3
#: Outline points within this distance (metres) of a surveyed opening's hull are its outline points.
ON_HULL_M = 0.03
ITERATIONS = 5
#: A fitted jamb may pass this far (metres) outside the fitted circle and still spring from it (the survey's noise on a semicircle).
SPRING_GAP_M = 0.01


def fit_outline(points: np.ndarray) -> tuple[np.ndarray, Arc | None, float]:
    """The ring (counter-clockwise, from the sill's left corner), arc (None for a straight head) and RMS distance (metres)
    of the upright rectangle or arched opening fitted to outline points (n, 2) in façade metres (n >= 4)."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 4:
        raise ValueError(f"an outline fit needs (n, 2) points with n >= 4, got {points.shape}")
    (s0, t0), (s1, t1) = points.min(axis=0), points.max(axis=0)
    rectangle = _fit_rectangle(points, s0, t0, s1, t1)
    arched = _fit_arch(points, s0, t0, s1, t1)
    if arched is not None and arched[2] < ARCH_GAIN * rectangle[2]:
        return arched
    return rectangle


def _rms(points: np.ndarray, ring: np.ndarray) -> float:
    return float(np.sqrt(np.mean(shapely.distance(shapely.points(points), shapely.LinearRing(ring)) ** 2)))


def _nearest_part(points: np.ndarray, parts: list[LineString]) -> np.ndarray:
    return np.argmin(np.stack([shapely.distance(shapely.points(points), part) for part in parts]), axis=0)


def _fit_rectangle(points, s0, t0, s1, t1) -> tuple[np.ndarray, None, float]:
    for _ in range(ITERATIONS):
        ring = rectangle_ring(s0, t0, s1, t1)
        sides = [LineString([ring[k], ring[(k + 1) % 4]]) for k in range(4)]  # sill, right jamb, head, left jamb
        part = _nearest_part(points, sides)
        s0, t0, s1, t1 = (
            float(np.mean(points[part == k, axis])) if (part == k).any() else value
            for k, axis, value in ((3, 0, s0), (0, 1, t0), (1, 0, s1), (2, 1, t1))
        )
    ring = rectangle_ring(s0, t0, s1, t1)
    return ring, None, _rms(points, ring)


def _fit_arch(points, s0, t0, s1, t1) -> tuple[np.ndarray, Arc, float] | None:
    """Jambs s0, s1, sill t0 and a circle through the head's points; None where no circle meets both jambs above the sill."""
    r = (s1 - s0) / 2
    centre, radius = np.array([s0 + r, t1 - r]), r
    arc = None
    for _ in range(ITERATIONS):
        arc = _springing(centre, radius, s0, s1, t0)
        if arc is None:
            return None
        ring = arched_ring(s0, t0, s1, arc, 96)
        parts = [LineString(ring[:2]), LineString(ring[1:3]), LineString(ring[2:]), LineString([ring[-1], ring[0]])]
        part = _nearest_part(points, parts)  # sill, right jamb, arc, left jamb
        if (part == 2).sum() < 3:
            return None
        centre, radius = _fit_circle(points[part == 2])
        t0 = float(np.mean(points[part == 0, 1])) if (part == 0).any() else t0
        s1 = float(np.mean(points[part == 1, 0])) if (part == 1).any() else s1
        s0 = float(np.mean(points[part == 3, 0])) if (part == 3).any() else s0
    arc = _springing(centre, radius, s0, s1, t0)
    if arc is None:
        return None
    ring = arched_ring(s0, t0, s1, arc)
    return ring, arc, _rms(points, arched_ring(s0, t0, s1, arc, 96))


def _springing(centre: np.ndarray, radius: float, s0: float, s1: float, t0: float) -> Arc | None:
    """The arc of the circle above where it meets the jambs s0 and s1 (a jamb up to :data:`SPRING_GAP_M` outside a semicircle
    meets it at its widest); None where the circle misses a jamb or meets it below the sill."""
    if radius <= 0 or max(abs(s0 - centre[0]), abs(s1 - centre[0])) > radius + SPRING_GAP_M:
        return None
    rise = [np.sqrt(max(radius**2 - (s - centre[0]) ** 2, 0.0)) for s in (s1, s0)]
    if min(centre[1] + rise[0], centre[1] + rise[1]) <= t0:
        return None
    start = np.degrees(np.arctan2(rise[0], s1 - centre[0]))
    end = np.degrees(np.arctan2(rise[1], s0 - centre[0]))
    return Arc((float(centre[0]), float(centre[1])), float(radius), float(start), float(end))


def _fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius of the circle through points (n, 2): the algebraic (Kasa) fit refined on the geometric distances."""
    a = np.column_stack([2 * points, np.ones(len(points))])
    (cx, cy, c), *_ = np.linalg.lstsq(a, (points**2).sum(axis=1), rcond=None)
    start = np.array([cx, cy, np.sqrt(max(c + cx**2 + cy**2, 1e-12))])
    fit = least_squares(lambda p: np.hypot(points[:, 0] - p[0], points[:, 1] - p[1]) - p[2], start)
    return fit.x[:2], float(abs(fit.x[2]))


def survey_outlines(
    openings: list[OpeningOutline],
    frame: ElevationFrame,
    survey: pd.DataFrame | None,
    *,
    outline_codes=("opening",),
    on_plane_m: float = 0.05,
    link_m: float = 0.6,
    door_sill_m: float = 0.3,
    survey_tolerance_m: float = 0.25,
) -> list[OpeningOutline]:
    """The openings with the shape of their surveyed outline where the survey has one (``source`` ``survey``),
    and a window standing on the ground turned into a door.

    survey : ``read_survey`` table (id, E, N, H, code; campaign CRS) or None; outline_codes, on_plane_m, link_m :
    as :func:`facade3d.openings.surveyed_openings`; door_sill_m : how far above the ground a door's sill may lie;
    survey_tolerance_m : the survey points within this of the plane and the façade's width fix the ground.
    """
    if door_sill_m < 0:
        raise ValueError(f"door_sill_m must be >= 0, got {door_sill_m}")
    ground = 0.0
    shaped = list(openings)
    if survey is not None and len(survey):
        points = survey[["E", "N", "H"]].to_numpy(dtype=np.float64)
        stn = frame.to_frame(points)
        codes = survey["code"].to_numpy().astype(str)
        m = survey_tolerance_m
        near = (np.abs(stn[:, 2]) <= m) & (stn[:, 0] >= -m) & (stn[:, 0] <= frame.width_m + m)
        if near.any():
            ground = float(stn[near, 1].min())
        # plane_axes(frame.normal) are the frame's s and t: the hulls come in façade metres
        surveyed = surveyed_openings(points - frame.origin, codes, np.zeros(3), frame.normal, outline_codes, on_plane_m, link_m)
        base = np.array([c.split(":", 1)[0] for c in codes])
        outline_st = stn[np.isin(base, outline_codes) & (np.abs(stn[:, 2]) <= on_plane_m), :2]
        shaped = _with_surveyed_shapes(shaped, surveyed, outline_st)
    out = []
    for opening in shaped:
        sill = opening.extent[1]
        if opening.cls == "window" and abs(sill - ground) <= door_sill_m:  # far below the lowest survey point: the ground is not known
            name = "door_" + opening.name.rsplit("_", 1)[-1]
            log.info("%s: its sill is %.2f m above the ground, a window does not reach it: drawn as %s", opening.name, sill - ground, name)
            opening = replace(opening, cls="door", name=name)
        out.append(opening)
    return out


def _with_surveyed_shapes(openings: list[OpeningOutline], surveyed, outline_st: np.ndarray) -> list[OpeningOutline]:
    """Each model opening with the fitted shape of the surveyed outline that overlaps it most."""
    out = list(openings)
    models = [Polygon(o.ring) for o in openings]
    for opening in surveyed:
        hull = Polygon(opening.hull)
        shares = [hull.intersection(m).area / min(hull.area, m.area) if m.area > 0 else 0.0 for m in models]
        if not shares or max(shares) < MIN_OVERLAP:
            log.info("surveyed opening %s overlaps no modelled opening: not drawn", opening.name)
            continue
        k = int(np.argmax(shares))
        members = outline_st[shapely.distance(shapely.points(outline_st), hull.exterior) <= ON_HULL_M]
        if len(members) < 4:
            continue
        ring, arc, rms = fit_outline(members)
        log.info(
            "%s: the surveyed outline %s (%d points, %s head, %.3f m RMS)",
            out[k].name,
            opening.name,
            len(members),
            "arched" if arc else "straight",
            rms,
        )
        out[k] = replace(out[k], ring=ring, arc=arc, source="survey")
    return out
