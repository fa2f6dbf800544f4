"""Facade geometry: walls with openings (recessed or hollow, rectangular or arched)
and ledges, built into one triangle mesh with per-triangle class, material and
texture frame.

Facade coordinates: ``s`` metres along the wall from its bottom-left corner
(seen from outside), ``t`` metres up, ``d`` metres along the outward normal
(negative = into the wall). World coordinates are local metres, z up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mapbox_earcut
import numpy as np

from ..classes import ETRIMS

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Opening:
    """A window or door: a hole in the wall, recessed (closed, with a back face) or hollow.

    s0, t0 : bottom-left corner in facade metres; width, height : metres;
    arch : semicircular top of radius width/2 inside ``height``;
    depth : recess of the back face (closed) or wall thickness (hollow), metres.
    """

    name: str
    kind: str
    s0: float
    t0: float
    width: float
    height: float
    depth: float
    arch: bool = False
    hollow: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("window", "door"):
            raise ValueError(f"opening {self.name}: kind must be window or door, got {self.kind!r}")
        if min(self.width, self.height, self.depth) <= 0:
            raise ValueError(f"opening {self.name}: width, height and depth must be positive")
        if self.arch and self.height < self.width / 2:
            raise ValueError(f"opening {self.name}: an arched opening needs height >= width/2")

    def outline(self, arch_segments: int = 24) -> np.ndarray:
        """(n, 2) counter-clockwise outline in facade (s, t) metres."""
        s0, t0, w, h = self.s0, self.t0, self.width, self.height
        if not self.arch:
            return np.array([[s0, t0], [s0 + w, t0], [s0 + w, t0 + h], [s0, t0 + h]])
        r = w / 2
        angles = np.linspace(0.0, np.pi, arch_segments + 1)
        arc = np.column_stack([s0 + r + r * np.cos(angles), t0 + h - r + r * np.sin(angles)])
        return np.vstack([[[s0, t0], [s0 + w, t0]], arc])

    def contains(self, st: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which facade points (n, 2) lie inside the opening grown by ``margin`` metres."""
        st = np.atleast_2d(st)
        s, t = st[:, 0], st[:, 1]
        inside = (
            (s >= self.s0 - margin) & (s <= self.s0 + self.width + margin) & (t >= self.t0 - margin) & (t <= self.t0 + self.height + margin)
        )
        if self.arch:
            r = self.width / 2
            centre = np.array([self.s0 + r, self.t0 + self.height - r])
            above = t > centre[1]
            inside &= ~above | (np.hypot(s - centre[0], t - centre[1]) <= r + margin)
        return inside


@dataclass(frozen=True)
class Ledge:
    """A shallow block standing ``depth`` metres proud of the wall, same material as the wall."""

    name: str
    s0: float
    t0: float
    width: float
    height: float
    depth: float
    description: str = ""

    def contains(self, st: np.ndarray, margin: float = 0.0) -> np.ndarray:
        st = np.atleast_2d(st)
        return (
            (st[:, 0] >= self.s0 - margin)
            & (st[:, 0] <= self.s0 + self.width + margin)
            & (st[:, 1] >= self.t0 - margin)
            & (st[:, 1] <= self.t0 + self.height + margin)
        )


@dataclass(frozen=True)
class Facade:
    """A vertical wall rectangle: bottom-left ``origin`` (3,), unit horizontal ``axis`` (3,), size in metres."""

    name: str
    origin: np.ndarray
    axis: np.ndarray
    width: float
    height: float
    material: str
    openings: tuple[Opening, ...] = ()
    ledges: tuple[Ledge, ...] = ()

    @property
    def normal(self) -> np.ndarray:
        """Outward unit normal (axis x up)."""
        return np.cross(self.axis, UP)

    def point(self, s, t, d=0.0) -> np.ndarray:
        """Facade coordinates -> world points; broadcasts over arrays, returns (..., 3)."""
        s, t, d = (np.asarray(v, dtype=np.float64)[..., None] for v in (s, t, d))
        return self.origin + s * self.axis + t * UP + d * self.normal

    def to_facade(self, points: np.ndarray) -> np.ndarray:
        """World points (n, 3) -> facade (s, t, d) (n, 3)."""
        rel = np.asarray(points, dtype=np.float64) - self.origin
        return np.column_stack([rel @ self.axis, rel @ UP, rel @ self.normal])

    def corners(self) -> np.ndarray:
        """(4, 3) world corners clockwise from top-left as seen from outside: TL, TR, BR, BL."""
        return self.point([0, self.width, self.width, 0], [self.height, self.height, 0, 0])

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "origin_local": self.origin.tolist(),
            "axis": self.axis.tolist(),
            "normal": self.normal.tolist(),
            "width_m": self.width,
            "height_m": self.height,
        }


@dataclass
class MeshBuilder:
    """Accumulates triangles with a class index, a material name and a texture frame per triangle.

    The texture frame maps a world point p to texture metres
    ``((p - origin) . u, (p - origin) . v)``; ``size`` is the patch size (used by
    framed materials such as windows).
    """

    vertices: list[np.ndarray] = field(default_factory=list)
    triangles: list[np.ndarray] = field(default_factory=list)
    classes: list[np.ndarray] = field(default_factory=list)
    materials: list[str] = field(default_factory=list)
    material_of: list[np.ndarray] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    _count: int = 0

    def add(self, vertices: np.ndarray, triangles: np.ndarray, cls: str, material: str, frame: np.ndarray) -> None:
        """Add triangles (m, 3) over ``vertices`` (n, 3); ``frame`` (11,) = origin, u, v, size."""
        vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if material not in self.materials:
            self.materials.append(material)
        self.vertices.append(vertices)
        self.triangles.append(triangles + self._count)
        self.classes.append(np.full(len(triangles), ETRIMS.index(cls), dtype=np.uint8))
        self.material_of.append(np.full(len(triangles), self.materials.index(material), dtype=np.int32))
        self.frames.append(np.tile(np.asarray(frame, dtype=np.float64), (len(triangles), 1)))
        self._count += len(vertices)

    def add_quad(self, corners: np.ndarray, cls: str, material: str, frame: np.ndarray) -> None:
        """Add a planar quad (4, 3) given in order around its boundary."""
        self.add(corners, [[0, 1, 2], [0, 2, 3]], cls, material, frame)

    def add_o3d(self, mesh, cls: str, material: str, frame: np.ndarray) -> None:
        """Add an open3d legacy TriangleMesh."""
        self.add(np.asarray(mesh.vertices), np.asarray(mesh.triangles), cls, material, frame)

    def build(self) -> LabelledMesh:
        return LabelledMesh(
            np.vstack(self.vertices),
            np.vstack(self.triangles),
            np.concatenate(self.classes),
            np.concatenate(self.material_of),
            tuple(self.materials),
            np.vstack(self.frames),
        )


@dataclass(frozen=True)
class LabelledMesh:
    """Triangle mesh with per-triangle labels.

    vertices : (n, 3) float64 local metres; triangles : (m, 3) int64;
    classes : (m,) uint8 ETRIMS index; material_ids : (m,) int32 into ``materials``;
    frames : (m, 11) texture frame per triangle (origin 3, u 3, v 3, size 2).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    classes: np.ndarray
    material_ids: np.ndarray
    materials: tuple[str, ...]
    frames: np.ndarray


def frame(origin, u, v, size=(0.0, 0.0)) -> np.ndarray:
    return np.concatenate([np.asarray(origin, float), np.asarray(u, float), np.asarray(v, float), np.asarray(size, float)])


def _triangulate(outer: np.ndarray, holes: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Earcut triangulation of a 2D polygon with holes -> (points (n, 2), triangles (m, 3))."""
    rings = [outer] + holes
    points = np.vstack(rings)
    ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    triangles = mapbox_earcut.triangulate_float64(points, ends).reshape(-1, 3)
    return points, triangles


def add_facade(builder: MeshBuilder, facade: Facade, wall_class: str = "building") -> None:
    """Add a wall with its openings (reveals, back faces) and ledges to ``builder``."""
    wall_frame = frame(facade.origin, facade.axis, UP)
    outlines = [o.outline() for o in facade.openings]
    for opening, outline in zip(facade.openings, outlines):
        if (
            outline[:, 0].min() <= 0
            or outline[:, 0].max() >= facade.width
            or outline[:, 1].min() < 0
            or outline[:, 1].max() >= facade.height
        ):
            raise ValueError(f"opening {opening.name} does not fit inside facade {facade.name}")
    # Openings standing on the ground (doors) become notches of the outer ring;
    # the others are holes.
    outer = [np.array([[0.0, 0.0]])]
    holes = []
    for opening, outline in sorted(zip(facade.openings, outlines), key=lambda pair: pair[0].s0):
        if opening.t0 <= 1e-9:
            outer.append(np.vstack([outline[:1], outline[:0:-1]]))
        else:
            holes.append(outline[::-1])
    outer.append(np.array([[facade.width, 0.0], [facade.width, facade.height], [0.0, facade.height]]))
    points, triangles = _triangulate(np.vstack(outer), holes)
    builder.add(facade.point(points[:, 0], points[:, 1]), triangles, wall_class, facade.material, wall_frame)
    for opening, outline in zip(facade.openings, outlines):
        _add_opening(builder, facade, opening, outline)
    for ledge in facade.ledges:
        _add_ledge(builder, facade, ledge)


def _add_opening(builder: MeshBuilder, facade: Facade, opening: Opening, outline: np.ndarray) -> None:
    s, t = outline[:, 0], outline[:, 1]
    front = facade.point(s, t, 0.0)
    back = facade.point(s, t, -opening.depth)
    n = len(outline)
    for i in range(n):
        j = (i + 1) % n
        edge = front[j] - front[i]
        length = np.linalg.norm(edge)
        if length < 1e-9:
            continue
        builder.add_quad(
            np.array([front[i], front[j], back[j], back[i]]),
            opening.kind,
            facade.material,
            frame(front[i], edge / length, -facade.normal),
        )
    if not opening.hollow:
        material = "glass" if opening.kind == "window" else "wood"
        points, triangles = _triangulate(outline, [])
        origin = facade.point(opening.s0, opening.t0, -opening.depth)
        builder.add(
            facade.point(points[:, 0], points[:, 1], -opening.depth),
            triangles,
            opening.kind,
            material,
            frame(origin, facade.axis, UP, (opening.width, opening.height)),
        )


def _add_ledge(builder: MeshBuilder, facade: Facade, ledge: Ledge) -> None:
    s = np.array([ledge.s0, ledge.s0 + ledge.width, ledge.s0 + ledge.width, ledge.s0])
    t = np.array([ledge.t0, ledge.t0, ledge.t0 + ledge.height, ledge.t0 + ledge.height])
    front = facade.point(s, t, ledge.depth)
    base = facade.point(s, t, 0.0)
    wall_frame = frame(facade.origin, facade.axis, UP)
    builder.add_quad(front, "building", facade.material, wall_frame)
    for i in range(4):
        j = (i + 1) % 4
        builder.add_quad(np.array([base[i], base[j], front[j], front[i]]), "building", facade.material, wall_frame)


def box_walls(
    corner: np.ndarray, bearing_deg: float, width: float, depth: float, height: float
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The four walls of a box building as (origin, axis, width), counter-clockwise from above.

    Wall 0 (front) runs from ``corner`` along ``bearing_deg`` (degrees from east,
    counter-clockwise); the building lies on its left. Each wall's axis points
    to the right of a viewer standing outside it.
    """
    theta = np.radians(bearing_deg)
    u = np.array([np.cos(theta), np.sin(theta), 0.0])
    w = np.array([-np.sin(theta), np.cos(theta), 0.0])
    corner = np.asarray(corner, dtype=np.float64)
    return [
        (corner, u, width),
        (corner + width * u, w, depth),
        (corner + width * u + depth * w, -u, width),
        (corner + depth * w, -w, depth),
    ]
