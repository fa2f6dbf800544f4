"""The façade's elevation frame and façade-plane outlines of its openings.

Elevation frame: a best-fit *vertical* plane through the wall's points, with
axes ``s`` (along the façade, horizontal, left to right seen from outside),
``t`` (up, +H) and ``n`` (the outward, horizontal normal), right-handed
(s x t = n), origin at the façade's bottom-left corner. The frame stores
campaign coordinates (E, N, H, float64): the CRS itself is only carried as a
label, every CRS step stays in :mod:`facade3d.crs`.

The vertical plane is fitted as the total-least-squares line of the points'
(E, N): a vertical plane's orthogonal distances are horizontal, so this is the
exact least-squares vertical plane (fitting a free plane and tilting its normal
to the horizontal is not, on façades with strong relief).

Openings come from ``elements.csv`` (grid pixels) and are turned into façade
metres with the rectified rectangle's size: grid pixel (u, v) covers
s in [u, u + 1] * width / W and t in [H - v - 1, H - v] * height / H.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from os import PathLike

import numpy as np
import pandas as pd
import shapely
from shapely.geometry import LinearRing, Polygon
from shapely.geometry.polygon import orient

from ..crs import LocalOrigin
from ..errors import InputError

log = logging.getLogger(__name__)

UP = np.array([0.0, 0.0, 1.0])
#: Wall points farther than this RMS (metres) from their vertical plane get a warning (bad depth or registration).
OFF_PLANE_WARN_M = 0.1

#: An opening's outline becomes its upright rectangle or a round (semicircular) arch, whichever is closer, when within this
#: many grid pixels of it (mean boundary distance); otherwise it keeps its polygon.
MODEL_TOLERANCE_PX = 1.0
#: Segments of a semicircular arch in a ring (CityJSON, measurements); the DXF draws a true arc.
ARCH_SEGMENTS = 24

ELEMENT_COLUMNS = ("element", "class", "polygon_px", "protrusion_m")


@dataclass(frozen=True)
class ElevationFrame:
    """A vertical façade plane in campaign coordinates.

    origin : (3,) float64, E, N, H of the façade's bottom-left corner; s_axis : (3,) unit horizontal,
    left to right seen from outside; normal : (3,) unit horizontal, outward; width_m, height_m : the
    façade rectangle's size on the plane; crs : the campaign CRS label (e.g. ``EPSG:2100``).
    """

    origin: np.ndarray
    s_axis: np.ndarray
    normal: np.ndarray
    width_m: float
    height_m: float
    crs: str

    @property
    def t_axis(self) -> np.ndarray:
        return UP.copy()

    @property
    def axes(self) -> np.ndarray:
        """(3, 3) rows s, t, n."""
        return np.vstack([self.s_axis, UP, self.normal])

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """Campaign points (n, 3) E, N, H -> (n, 3) s, t, n metres (float64)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return (points - self.origin) @ self.axes.T

    def to_campaign(self, stn: np.ndarray) -> np.ndarray:
        """(n, 3) s, t, n metres (or (n, 2) s, t on the plane) -> campaign points (n, 3) float64."""
        stn = np.asarray(stn, dtype=np.float64)
        if stn.ndim == 2 and stn.shape[1] == 2:
            stn = np.column_stack([stn, np.zeros(len(stn))])
        return self.origin + stn.reshape(-1, 3) @ self.axes

    @property
    def azimuth_deg(self) -> float:
        """Grid azimuth of the outward normal, degrees clockwise from grid north."""
        return float(np.degrees(np.arctan2(self.normal[0], self.normal[1])) % 360.0)

    def as_dict(self) -> dict:
        """JSON-ready: origin and axes as {E, N, H}, size, CRS."""

        def enh(vector):
            return {"E": float(vector[0]), "N": float(vector[1]), "H": float(vector[2])}

        return {
            "crs": self.crs,
            "origin": enh(self.origin),
            "s_axis": enh(self.s_axis),
            "t_axis": enh(UP),
            "normal": enh(self.normal),
            "width_m": float(self.width_m),
            "height_m": float(self.height_m),
            "normal_azimuth_deg": round(self.azimuth_deg, 6),
        }

    @classmethod
    def from_dict(cls, data: dict) -> ElevationFrame:
        def vec(key):
            return np.array([data[key]["E"], data[key]["N"], data[key]["H"]], dtype=np.float64)

        return cls(vec("origin"), vec("s_axis"), vec("normal"), float(data["width_m"]), float(data["height_m"]), str(data["crs"]))

    @classmethod
    def fit(
        cls,
        points: np.ndarray,
        crs: str,
        *,
        st: np.ndarray | None = None,
        outside: np.ndarray | None = None,
        size_m: tuple[float, float] | None = None,
    ) -> ElevationFrame:
        """Frame of a façade's wall points.

        points : (n, 3) float64, campaign E, N, H of wall points (n >= 3, not all on one vertical line).
        st : (n, 2) the same points' known façade coordinates (e.g. :func:`grid_st` of their grid pixels):
            they fix the direction of s and put the origin at the rectified rectangle's bottom-left
            (least squares). Without them, ``outside`` (3,) — any point in front of the façade, e.g. the
            camera centre — fixes the outward side, and the origin is the points' bottom-left extent.
        size_m : (width, height) of the façade rectangle; default the points' extent from the origin.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
            raise ValueError(f"a façade frame needs (n, 3) wall points with n >= 3, got {points.shape}")
        centre = points.mean(axis=0)
        _, spread, rows = np.linalg.svd(points[:, :2] - centre[:2], full_matrices=False)
        if spread[0] <= 1e-6:
            raise ValueError("wall points lie on one vertical line: no facade plane")
        if spread[0] < 3 * spread[1]:
            log.warning(
                "wall points hardly lie along a vertical plane (horizontal spread %.3g vs %.3g): the frame is poorly defined",
                spread[0],
                spread[1],
            )
        off_plane = spread[1] / np.sqrt(len(points))
        if off_plane > OFF_PLANE_WARN_M:
            log.warning("wall points lie %.3f m RMS off their vertical plane: the façade is far from planar", off_plane)
        s_axis = np.array([rows[0, 0], rows[0, 1], 0.0])
        if st is not None:
            st = np.asarray(st, dtype=np.float64)
            if st.shape != (len(points), 2):
                raise ValueError(f"st must be (n, 2) for {len(points)} points, got {st.shape}")
            along = (points - centre) @ s_axis
            if np.corrcoef(along, st[:, 0])[0, 1] < 0:
                s_axis = -s_axis
        elif outside is not None:
            normal = np.cross(s_axis, UP)
            if (np.asarray(outside, dtype=np.float64) - centre) @ normal < 0:
                s_axis = -s_axis
        else:
            raise ValueError("give st (the points' façade coordinates) or outside (a point in front of the façade) to orient the frame")
        normal = np.cross(s_axis, UP)
        along, height = (points - centre) @ s_axis, points[:, 2]
        if st is not None:
            s0, h0 = float(np.mean(along - st[:, 0])), float(np.mean(height - st[:, 1]))
        else:
            s0, h0 = float(along.min()), float(height.min())
        origin = centre + s0 * s_axis
        origin[2] = h0
        if size_m is None:
            size_m = (float(along.max() - s0), float(height.max() - h0))
        width, tall = (float(v) for v in size_m)
        if width <= 0 or tall <= 0:
            raise ValueError(f"façade size must be positive, got {size_m}")
        return cls(origin, s_axis, normal, width, tall, str(crs))


def grid_st(u: np.ndarray, v: np.ndarray, grid_shape: tuple[int, int], size_m: tuple[float, float]) -> np.ndarray:
    """Façade (s, t) metres (n, 2) of grid pixel centres (u, v) on a (h, w) grid covering a size_m = (width, height) rectangle."""
    h, w = grid_shape
    mx, my = size_m[0] / w, size_m[1] / h
    u, v = np.asarray(u, dtype=np.float64), np.asarray(v, dtype=np.float64)
    return np.column_stack([(u + 0.5) * mx, (h - v - 0.5) * my])


@dataclass(frozen=True)
class Arc:
    """An arched head: a circle's centre (s, t) and radius (metres), drawn counter-clockwise from
    ``start_deg`` (the right springing) to ``end_deg`` (the left one)."""

    centre: tuple[float, float]
    radius: float
    start_deg: float
    end_deg: float

    def points(self, segments: int = ARCH_SEGMENTS) -> np.ndarray:
        """(segments + 1, 2) points along the arc, start to end."""
        angles = np.radians(np.linspace(self.start_deg, self.end_deg, segments + 1))
        return np.column_stack([self.centre[0] + self.radius * np.cos(angles), self.centre[1] + self.radius * np.sin(angles)])


@dataclass(frozen=True)
class OpeningOutline:
    """An opening on the façade plane.

    ring : (k, 2) float64, counter-clockwise outline in façade (s, t) metres, not closed, starting at the
    sill's left and right corners; arc : the arched head (the ring's points after the first two lie on it),
    None for straight heads and free polygons; protrusion_m : recess, positive into the wall (NaN unknown);
    hollow : the room is seen through it; source : ``model`` (elements.csv) or ``survey`` (its surveyed outline).
    """

    name: str
    cls: str
    ring: np.ndarray
    arc: Arc | None
    protrusion_m: float
    hollow: bool
    source: str = "model"

    @property
    def arch(self) -> bool:
        return self.arc is not None

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(s_min, t_min, s_max, t_max) metres."""
        return (*self.ring.min(axis=0), *self.ring.max(axis=0))


def round_arch(s0: float, s1: float, t1: float) -> Arc:
    """The semicircular head spanning s0..s1 with its crown at t1."""
    r = (s1 - s0) / 2
    return Arc((s0 + r, t1 - r), r, 0.0, 180.0)


def arched_ring(s0: float, t0: float, s1: float, arc: Arc, segments: int = ARCH_SEGMENTS) -> np.ndarray:
    """Counter-clockwise ring (segments + 3, 2): the sill t0 from s0 to s1, then up the right jamb and along the arc."""
    return np.vstack([[[s0, t0], [s1, t0]], arc.points(segments)])


def round_arch_ring(s0: float, t0: float, s1: float, t1: float, segments: int = ARCH_SEGMENTS) -> np.ndarray:
    """Counter-clockwise ring (segments + 3, 2) of an opening with a semicircular head spanning s0..s1, sill t0, crown t1."""
    return arched_ring(s0, t0, s1, round_arch(s0, s1, t1), segments)


def rectangle_ring(s0: float, t0: float, s1: float, t1: float) -> np.ndarray:
    return np.array([[s0, t0], [s1, t0], [s1, t1], [s0, t1]], dtype=np.float64)


def read_openings(path: str | PathLike[str], grid_shape: tuple[int, int], size_m: tuple[float, float]) -> list[OpeningOutline]:
    """Openings of an ``elements.csv`` in façade metres.

    grid_shape : (h, w) of the grid the polygons refer to; size_m : (width, height) metres of the rectified rectangle.
    The polygon (through boundary pixel centres) is grown by half a pixel to the pixel edges; it becomes the upright
    rectangle or the semicircular arch of its pixel-edge extent, whichever is closer, when within :data:`MODEL_TOLERANCE_PX`
    (the ``rectangular`` flag is not used: a tall arch fills 95 % of its rectangle), else it is kept as it is.
    InputError naming the file for a missing column or a malformed polygon.
    """
    try:
        table = pd.read_csv(path, dtype={"polygon_px": str})
    except FileNotFoundError:
        raise InputError(path, "elements file not found") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(path, f"not a readable CSV ({exc})") from None
    missing = [c for c in ELEMENT_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(path, f"missing column(s) {', '.join(missing)}")
    h, w = grid_shape
    mx, my = size_m[0] / w, size_m[1] / h
    out = []
    for i, row in table.iterrows():
        where = f"line {i + 2} ({row['element']})"
        try:
            pixels = np.array([[float(a) for a in pair.split(",")] for pair in str(row["polygon_px"]).split(";")])
        except ValueError:
            raise InputError(path, f"malformed polygon_px {row['polygon_px']!r}", row=where) from None
        if pixels.ndim != 2 or pixels.shape[1] != 2 or len(pixels) < 3:
            raise InputError(path, f"polygon_px needs at least 3 x,y points, got {row['polygon_px']!r}", row=where)
        # pixel-edge extent, in metres (as elements.csv's s/t columns)
        s0, s1 = pixels[:, 0].min() * mx, (pixels[:, 0].max() + 1) * mx
        t0, t1 = (h - 1 - pixels[:, 1].max()) * my, (h - pixels[:, 1].min()) * my
        grown = orient(Polygon(pixels).buffer(0.5, join_style="mitre"), sign=-1.0)  # clockwise in (x, y down) = ccw in (s, t)
        ring_px = np.asarray(grown.exterior.coords)[:-1]
        outline = np.column_stack([(ring_px[:, 0] + 0.5) * mx, (h - ring_px[:, 1] - 0.5) * my])
        models = [(rectangle_ring(s0, t0, s1, t1), None)]
        if s1 - s0 <= 2 * (t1 - t0):
            models.append((round_arch_ring(s0, t0, s1, t1), round_arch(s0, s1, t1)))
        errors = [mean_boundary_distance(model, outline) for model, _ in models]
        best = int(np.argmin(errors))
        if errors[best] <= MODEL_TOLERANCE_PX * min(mx, my):
            ring, arc = models[best]
        else:
            ring, arc = outline, None
        protrusion = float(row["protrusion_m"]) if pd.notna(row["protrusion_m"]) else float("nan")
        hollow = _truthy(row["hollow"]) if "hollow" in table.columns else False
        out.append(OpeningOutline(str(row["element"]), str(row["class"]), ring, arc, protrusion, hollow))
    return out


def _truthy(value) -> bool:
    return str(value).strip().lower() in ("true", "1", "yes")


def mean_boundary_distance(a: np.ndarray, b: np.ndarray, step: float = 0.005) -> float:
    """Symmetric mean distance (metres) between the boundaries of rings a (k, 2) and b (l, 2): each sampled every ``step``."""
    ring_a, ring_b = LinearRing(a), LinearRing(b)

    def one_way(src: LinearRing, dst: LinearRing) -> np.ndarray:
        return shapely.distance(shapely.line_interpolate_point(src, np.arange(0.0, src.length, step)), dst)

    return float(np.concatenate([one_way(ring_a, ring_b), one_way(ring_b, ring_a)]).mean())


def frame_of_registered(
    cloud: np.ndarray, origin: LocalOrigin, registration: dict, grid_shape: tuple[int, int], size_m: tuple[float, float] | None
) -> ElevationFrame:
    """The elevation frame of a registered cloud (``cloud_registered.ply`` + ``registration.json``).

    Wall points (building class, no feature) fix the plane; with the facade's real size the grid
    pixels fix s and the origin (the rectified rectangle's bottom-left), else the camera centre
    (``camera_centre_local``) fixes the outward side and the origin is the wall's extent.
    """
    from ..cloud import wall_mask

    wall = wall_mask(cloud)
    points = origin.to_campaign(np.column_stack([cloud[k][wall] for k in "xyz"]))
    if size_m is not None:
        return ElevationFrame.fit(
            points, registration["crs"], st=grid_st(cloud["u"][wall], cloud["v"][wall], grid_shape, size_m), size_m=size_m
        )
    camera = origin.to_campaign(np.asarray(registration["camera_centre_local"], dtype=np.float64)[None])[0]
    return ElevationFrame.fit(points, registration["crs"], outside=camera)


def load_frame(
    cloud_ply: str | PathLike[str], registration_json: str | PathLike[str], rectify_json: str | PathLike[str], grid_shape: tuple[int, int]
) -> tuple[ElevationFrame, LocalOrigin, tuple[float, float]]:
    """Frame, local origin and facade size (metres) of a registered facade from its stage files."""
    import json

    from ..cloud import read_cloud_ply

    registration = json.loads(open(registration_json).read())
    rectification = json.loads(open(rectify_json).read())
    origin = LocalOrigin(tuple(float(registration["local_origin"][k]) for k in "ENH"))
    size = None
    if rectification.get("metres_per_pixel"):
        size = (
            rectification["width"] * rectification["metres_per_pixel"][0],
            rectification["height"] * rectification["metres_per_pixel"][1],
        )
    frame = frame_of_registered(read_cloud_ply(cloud_ply), origin, registration, grid_shape, size)
    return frame, origin, size or (frame.width_m, frame.height_m)
