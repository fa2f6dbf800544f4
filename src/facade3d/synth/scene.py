"""Scenes: a box building whose walls carry openings and ledges, ground, props,
all in one labelled mesh in local metres around a :class:`LocalOrigin`."""

from __future__ import annotations

from dataclasses import dataclass

import mapbox_earcut
import numpy as np

from ..crs import LocalOrigin
from .geometry import UP, Facade, LabelledMesh, Ledge, MeshBuilder, Opening, add_facade, box_walls, frame
from .render import Lighting

PAVEMENT_WIDTH_M = 3.0
GROUND_HALF_SIZE_M = 150.0


@dataclass(frozen=True)
class Scene:
    """A built scene: its walls by name, the mesh and the light."""

    name: str
    origin: LocalOrigin
    walls: dict[str, Facade]
    mesh: LabelledMesh
    lighting: Lighting


def build_scene(name: str, spec: dict) -> Scene:
    """Scene from one recipe entry (see ``resources/demo_campaign.v1.yaml``)."""
    corner = np.asarray(spec["corner"], dtype=np.float64)
    origin = LocalOrigin.around(corner[None, :])
    local_corner = origin.to_local(corner[None, :])[0]
    width, depth, height = (float(v) for v in spec["size"])
    outline = box_walls(local_corner, float(spec["bearing_deg"]), width, depth, height)
    material = spec["material"]
    walls = {}
    named = {int(w["index"]): (key, w) for key, w in spec.get("walls", {}).items()}
    for index, (wall_origin, axis, wall_width) in enumerate(outline):
        key, wall = named.get(index, (f"wall{index}", {}))
        openings = tuple(Opening(**o) for o in wall.get("openings") or ())
        ledges = tuple(Ledge(**ledge) for ledge in wall.get("ledges") or ())
        walls[key] = Facade(key, wall_origin, axis, wall_width, height, material, openings, ledges)
    builder = MeshBuilder()
    for facade in walls.values():
        add_facade(builder, facade)
    _add_roof(builder, outline, height, local_corner[2])
    thickness = float(spec.get("wall_thickness", 0.3))
    if any(o.hollow for f in walls.values() for o in f.openings):
        _add_interior(builder, walls, outline, thickness, height)
    _add_ground(builder, outline, local_corner[2])
    for prop in spec.get("props") or ():
        _add_prop(builder, walls[prop["wall"]], prop)
    return Scene(name, origin, walls, builder.build(), Lighting(**spec.get("lighting", {})))


def _footprint(outline) -> np.ndarray:
    return np.array([o[:2] for o, _, _ in outline])


def _add_roof(builder: MeshBuilder, outline, height: float, ground: float) -> None:
    corners = np.array([[x, y, ground + height] for x, y in _footprint(outline)])
    builder.add_quad(corners, "building", "roof", frame(corners[0], outline[0][1], outline[1][1]))


def _add_interior(builder: MeshBuilder, walls: dict[str, Facade], outline, thickness: float, height: float) -> None:
    """Room surfaces seen through hollow openings (labelled as the opening: window)."""
    hollow_walls = {i for i, f in enumerate(walls.values()) if any(o.hollow for o in f.openings)}
    footprint = _footprint(outline)
    axes = np.array([axis[:2] for _, axis, _ in outline])
    inner = footprint + thickness * (axes - np.roll(axes, 1, axis=0))
    ground = outline[0][0][2]
    low, high = ground + 0.05, ground + height - thickness
    for i in range(4):
        if i in hollow_walls:
            continue
        a, b = inner[i], inner[(i + 1) % 4]
        quad = np.array([[*a, low], [*b, low], [*b, high], [*a, high]])
        builder.add_quad(quad, "window", "interior", frame(quad[0], outline[i][1], UP))
    for z in (low, high):
        quad = np.array([[x, y, z] for x, y in inner])
        builder.add_quad(quad, "window", "interior", frame(quad[0], outline[0][1], outline[1][1]))


def _add_ground(builder: MeshBuilder, outline, ground: float) -> None:
    """Pavement around the building, road beyond it (one plane, no overlap)."""
    footprint = _footprint(outline)
    u, w = outline[0][1][:2], outline[1][1][:2]
    p = footprint[0] - PAVEMENT_WIDTH_M * (u + w)
    size_u = np.linalg.norm(footprint[1] - footprint[0]) + 2 * PAVEMENT_WIDTH_M
    size_w = np.linalg.norm(footprint[3] - footprint[0]) + 2 * PAVEMENT_WIDTH_M
    pavement = np.array([p, p + size_u * u, p + size_u * u + size_w * w, p + size_w * w])
    centre = footprint.mean(axis=0)
    g = GROUND_HALF_SIZE_M
    road = centre + np.array([[-g, -g], [g, -g], [g, g], [-g, g]])
    ground_frame = frame([0, 0, ground], [1, 0, 0], [0, 1, 0])
    builder.add_quad(np.column_stack([pavement, np.full(4, ground)]), "pavement", "paving", ground_frame)
    points = np.vstack([road, pavement[::-1]])
    triangles = mapbox_earcut.triangulate_float64(points, np.array([4, 8], dtype=np.uint32)).reshape(-1, 3)
    builder.add(np.column_stack([points, np.full(len(points), ground)]), triangles, "road", "asphalt", ground_frame)


def _add_prop(builder: MeshBuilder, facade: Facade, prop: dict) -> None:
    """Trees, bushes and cars placed in a wall's (s, d) coordinates on the ground."""
    import open3d as o3d

    base = facade.point(prop["s"], 0.0, prop["d"])
    kind = prop["kind"]
    if kind in ("tree", "bush"):
        crown = float(prop["crown"])
        top = float(prop.get("height", 2 * crown))
        if kind == "tree":
            trunk = o3d.geometry.TriangleMesh.create_cylinder(radius=0.18, height=top - crown, resolution=10, split=1)
            trunk.translate(base + np.array([0, 0, (top - crown) / 2]))
            builder.add_o3d(trunk, "vegetation", "paint:0.25,0.17,0.10", frame(base, [1, 0, 0], UP))
        sphere = o3d.geometry.TriangleMesh.create_sphere(radius=crown, resolution=14)
        sphere.translate(base + np.array([0, 0, top - crown]))
        builder.add_o3d(sphere, "vegetation", "foliage", frame(base, [0.7071, 0.7071, 0], UP))
    elif kind == "car":
        body = o3d.geometry.TriangleMesh.create_box(4.3, 1.8, 1.0)
        cabin = o3d.geometry.TriangleMesh.create_box(2.2, 1.6, 0.5)
        cabin.translate([1.0, 0.1, 1.0])
        heading = np.radians(float(prop.get("heading_deg", 0.0)))
        axis = facade.axis * np.cos(heading) + facade.normal * np.sin(heading)
        rotation = np.column_stack([axis, np.cross(UP, axis), UP])
        for part, tint in ((body, "paint:0.55,0.06,0.05"), (cabin, "paint:0.10,0.12,0.15")):
            part.translate([-2.15, -0.9, 0.25])
            part.rotate(rotation, center=[0, 0, 0])
            part.translate(base)
            builder.add_o3d(part, "car", tint, frame(base, axis, UP))
    else:
        raise ValueError(f"unknown prop kind {kind!r} (tree, bush, car)")
