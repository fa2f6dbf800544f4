"""Openings and raised features from the survey: outlines on the wall plane, back faces behind it,
the recess they make, and the ledges standing proud of it.

A surveyed opening is the convex hull (on the wall plane) of its outline points: survey
points with an outline code (``opening``) on the wall plane. Points coded ``opening:NAME``
are grouped by name; plain ``opening`` points as the surveyor walked the outline: in the
file's order, a step longer than ``link_m`` starts the next opening (spatial linkage would
merge neighbours closer than the outline's own spacing, such as a row of garage doors). Outline-coded points at least ``MIN_BACK_M`` behind the
plane whose footprint falls inside a hull are that opening's back face; their median
depth is its recess.

Anything seen in a recess is seen through the hole the outline makes in the wall, so a
pixel belongs to an opening exactly when its ray meets the wall plane inside the
outline. With the recess depth known, the ray then hits either the back face or a reveal
(the prism's side): :func:`prism_relief` finds which, and at what depth, with no depth map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .plane import inside_hull, plane_axes

MIN_BACK_M = 0.05
MIN_PROUD_M = 0.01


def outline_on_plane_m(relief_inlier_m: float) -> float:
    """How far from the wall plane an outline point may lie: twice the relief planes' inlier distance
    (the registration's ``relief_inlier_m``)."""
    return 2 * relief_inlier_m


@dataclass(frozen=True)
class SurveyedOpening:
    """One opening: its name, outline hull (k, 2) in the plane's (s, t) metres, and its recess (metres, NaN when
    the survey has no point on its back face) from ``back_points`` points."""

    name: str
    hull: np.ndarray
    depth_m: float
    back_points: int

    def contains(self, st: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Which plane points (n, 2) lie inside the outline grown by ``margin_m``."""
        return inside_hull(st, self.hull, margin_m)


def surveyed_openings(
    points: np.ndarray,
    codes: np.ndarray,
    centre: np.ndarray,
    normal: np.ndarray,
    outline_codes=("opening",),
    on_plane_m: float = 0.05,
    link_m: float = 0.6,
) -> list[SurveyedOpening]:
    """The openings a survey outlines on the wall plane (``centre``, unit ``normal`` out of the wall).

    points : (n, 3) survey points in the survey file's order, local metres; codes : (n,) their codes.
    """
    from scipy.spatial import ConvexHull, QhullError

    points = np.asarray(points, dtype=np.float64)
    codes = np.asarray(codes).astype(str)
    base = np.array([c.split(":", 1)[0] for c in codes])
    coded = np.isin(base, outline_codes)
    offset = (points - centre) @ normal
    flat = (points - centre) @ plane_axes(normal).T
    outline = coded & (np.abs(offset) <= on_plane_m)
    back = coded & (offset <= -MIN_BACK_M)
    groups: dict[str, np.ndarray] = {}
    named = outline & (np.char.find(codes, ":") >= 0)
    for name in sorted(set(codes[named])):
        groups[name.split(":", 1)[1]] = np.flatnonzero(outline & (codes == name))
    plain = np.flatnonzero(outline & ~named)
    if len(plain):
        steps = np.linalg.norm(np.diff(flat[plain], axis=0), axis=1)
        for run in np.split(plain, np.flatnonzero(steps > link_m) + 1):
            groups[f"opening_{len(groups) + 1}"] = run
    openings = []
    for name, members in groups.items():
        if len(members) < 3:
            continue
        try:
            hull = flat[members][ConvexHull(flat[members]).vertices]
        except QhullError:  # points on one line
            continue
        candidate = SurveyedOpening(name, hull, float("nan"), 0)
        behind = back & candidate.contains(flat, 0.05)
        depth = float(np.median(-offset[behind])) if behind.any() else float("nan")
        openings.append(SurveyedOpening(name, hull, depth, int(behind.sum())))
    return openings


def prism_relief(
    start: np.ndarray, direction: np.ndarray, normal: np.ndarray, centre: np.ndarray, opening: SurveyedOpening, iterations: int = 30
) -> np.ndarray:
    """Relief (n,) of rays entering an opening's recess: the depth behind the wall at which each ray, starting at
    its cut ``start`` (n, 3) with the wall plane and going along ``direction`` (n, 3), meets the back face (the
    recess depth) or a reveal (where its footprint leaves the outline), by bisection."""
    axes = plane_axes(normal)
    into = -(np.asarray(direction, dtype=np.float64) @ normal)  # metres of depth per unit along the ray
    low, high = np.zeros(len(start)), np.full(len(start), opening.depth_m)

    def inside(depth):
        footprint = start + (depth / into)[:, None] * direction
        return opening.contains((footprint - centre) @ axes.T, 1e-6)

    full = inside(high)
    for _ in range(iterations):
        middle = (low + high) / 2
        ok = inside(middle)
        low = np.where(ok, middle, low)
        high = np.where(ok, high, middle)
    return np.where(full, opening.depth_m, low)


@dataclass(frozen=True)
class RaisedFeature:
    """A ledge, string course or pilaster: the rectangle (s0, t0, s1, t1) its survey points span on the wall
    plane and how far it stands proud (metres)."""

    box: tuple[float, float, float, float]
    proud_m: float
    points: int

    def contains(self, st: np.ndarray) -> np.ndarray:
        st = np.asarray(st)
        s0, t0, s1, t1 = self.box
        with np.errstate(invalid="ignore"):
            return (st[:, 0] >= s0) & (st[:, 0] <= s1) & (st[:, 1] >= t0) & (st[:, 1] <= t1)


def surveyed_raised(
    points: np.ndarray,
    codes: np.ndarray,
    centre: np.ndarray,
    normal: np.ndarray,
    raised_codes=("ledge",),
    reach_m: float = 0.5,
    rise_m: float = 1.0,
    same_m: float = 0.02,
) -> list[RaisedFeature]:
    """The raised features a survey measured on a wall: points with a raised code standing ``MIN_PROUD_M`` to
    ``reach_m`` proud of the plane, in the file's order; the next feature starts where the survey steps up or
    down more than ``rise_m`` or to another offset (more than ``same_m``). A string course surveyed at both ends
    is one feature however long. Features of fewer than 3 points are left out."""
    points = np.asarray(points, dtype=np.float64)
    offset = (points - centre) @ normal
    chosen = np.flatnonzero(np.isin(np.asarray(codes).astype(str), raised_codes) & (offset >= MIN_PROUD_M) & (offset <= reach_m))
    if not len(chosen):
        return []
    flat = (points[chosen] - centre) @ plane_axes(normal).T
    steps = np.flatnonzero((np.abs(np.diff(flat[:, 1])) > rise_m) | (np.abs(np.diff(offset[chosen])) > same_m)) + 1
    features = []
    for run in np.split(np.arange(len(chosen)), steps):
        if len(run) >= 3:
            s, t = flat[run, 0], flat[run, 1]
            features.append(
                RaisedFeature(
                    (float(s.min()), float(t.min()), float(s.max()), float(t.max())), float(np.median(offset[chosen][run])), len(run)
                )
            )
    return features
