"""Distances of a facade model to the survey and to a true mesh, and the survey-only baseline.

Per model vertex (metres):

- ``distance_to_survey_m`` — the paper's measure: the distance to the nearest
  survey point of the facade (CloudCompare's nearest-neighbour cloud-to-cloud
  distance; scipy ``cKDTree``). Unsigned. Between survey points it cannot fall
  below the distance to the nearest one, so a perfect model of a wall surveyed
  on a grid of spacing g still averages ~0.38 g (0.38 m on the demo's 1 m
  grid): compare models with each other (or with the baseline), not with zero.
- ``signed_distance_to_truth_m`` — where a true mesh exists: the distance to
  the closest point on it, signed by the normal of the closest face,
  n = (b - a) x (c - a) of its vertices (a, b, c) in file order: positive where
  (vertex - closest point) . n >= 0, i.e. in front of the surface, in the air
  outside the building for a mesh whose faces are wound outwards (the
  synthetic campaign's are). Where several faces are closest (the closest
  point on an edge or a corner) the one the vertex is most in front of
  decides; a vertex level with it (within ``LEVEL_M``, e.g. beside it beyond a
  free edge) counts as in front. The true mesh is open (walls, reveals,
  ground), so open3d's inside/outside test (``compute_signed_distance``) is not
  used. open3d's ``RaycastingScene.compute_closest_points`` (float32) gives a
  first closest face; as it is millimetres off on long, thin faces (4.9 mm on
  the demo's 7 m x 1 cm arch fan triangles), every face that can be as close
  is then measured in float64 (:func:`closest_points_on_triangles`).

Coordinates: model vertices are local (campaign CRS minus a
:class:`~facade3d.crs.LocalOrigin`, float32 or float64); survey points and the
true mesh are absolute campaign coordinates (double). The origin is subtracted
in float64 first; open3d's float32 sees coordinates further centred on the
model's centroid, and the distances are taken in float64.

The facade's survey points: those within ``survey_plane_distance_m`` of the
model's plane (least-squares plane of its wall vertices, or of every vertex)
whose projection onto that plane lies inside the model's extent on it grown by
``survey_margin_m``; optionally only some survey codes. Points of a
neighbouring wall beyond the corner are thereby left out.

Baseline (the paper's "previous workflow", its Figures 17/18 b): a surface
interpolated from the survey points alone. Each model vertex keeps its
coordinates (s, t) on the model's plane (the rectified facade grid); its
offset d from the plane is interpolated from the survey points' offsets
(``scipy.interpolate.griddata``, linear inside their convex hull on the plane,
the nearest survey point's offset outside it). It is evaluated the same way as
the model.
"""

from __future__ import annotations

import numpy as np

from ..crs import LocalOrigin
from ..plane import fit_plane

DEGENERATE_AREA_M2 = 1e-12  # faces below this area have no normal and are left out
TIE_M = 1e-9  # faces this much further than the closest one are equally close (an edge, a corner)
FEW_FACES = 64  # a size class of faces this small is paired with the points box by box, not by kd-trees
LEVEL_M = 1e-5  # a vertex this close to the closest face's plane counts as in front (float32 models)


def as_points(points, name: str) -> np.ndarray:
    """``points`` as (n, 3) float64; a ValueError naming them when the shape is wrong or a coordinate is not finite."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (n, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError(f"{name} contain non-finite coordinates")
    return points


def facade_survey_mask(
    vertices: np.ndarray,
    survey: np.ndarray,
    origin: LocalOrigin,
    plane_distance_m: float = 1.0,
    margin_m: float = 0.5,
    wall: np.ndarray | None = None,
) -> np.ndarray:
    """Which survey points (m,) bool belong to the facade the model shows (see the module notes).

    vertices : (n, 3) float, local metres; survey : (m, 3) float, campaign metres;
    wall : (n,) bool, the vertices the plane is fitted to (default every vertex).
    """
    vertices = as_points(vertices, "model vertices")
    local = origin.to_local(as_points(survey, "survey points"))
    centre, axes = fit_plane(vertices if wall is None else vertices[np.asarray(wall, dtype=bool)])
    flat = (vertices - centre) @ axes[:2].T
    survey_flat = (local - centre) @ axes.T
    low, high = flat.min(axis=0) - margin_m, flat.max(axis=0) + margin_m
    inside = ((survey_flat[:, :2] >= low) & (survey_flat[:, :2] <= high)).all(axis=1)
    return inside & (np.abs(survey_flat[:, 2]) <= plane_distance_m)


def distance_to_survey(vertices: np.ndarray, survey: np.ndarray, origin: LocalOrigin) -> np.ndarray:
    """Distance (n,) float64, metres, of each vertex to its nearest survey point (the paper's measure).

    vertices : (n, 3) float, local metres; survey : (m, 3) float, campaign metres (m >= 1).
    """
    from scipy.spatial import cKDTree

    vertices = as_points(vertices, "model vertices")
    local = origin.to_local(as_points(survey, "survey points"))
    if not len(local):
        raise ValueError("no survey points to measure the model against")
    return cKDTree(local).query(vertices)[0]


def signed_distance_to_mesh(vertices: np.ndarray, mesh_vertices: np.ndarray, triangles: np.ndarray, origin: LocalOrigin) -> np.ndarray:
    """Signed distance (n,) float64, metres, of each vertex to a triangle mesh (sign: module notes).

    vertices : (n, 3) float, local metres; mesh_vertices : (k, 3) float, campaign metres;
    triangles : (t, 3) int indices into mesh_vertices, wound with normals pointing out of the building.
    """
    import open3d as o3d

    vertices = as_points(vertices, "model vertices")
    mesh_local = origin.to_local(as_points(mesh_vertices, "mesh vertices"))
    triangles = np.asarray(triangles, dtype=np.int64)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or not len(triangles):
        raise ValueError(f"triangles must be (t, 3) with t > 0, got {triangles.shape}")
    if triangles.min() < 0 or triangles.max() >= len(mesh_local):
        raise ValueError(f"triangle indices must lie in 0..{len(mesh_local) - 1}")
    faces = mesh_local[triangles]
    normals = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    area2 = np.linalg.norm(normals, axis=1)
    keep = area2 > 2 * DEGENERATE_AREA_M2
    if not keep.any():
        raise ValueError("every triangle of the mesh is degenerate (zero area)")
    faces, normals = faces[keep], normals[keep] / area2[keep, None]
    # 1. open3d's closest face (float32 on coordinates centred on the model): its exact distance
    #    bounds the closest one from above.
    centre = vertices.mean(axis=0)
    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor((faces.reshape(-1, 3) - centre).astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(np.arange(3 * len(faces), dtype=np.int32).reshape(-1, 3))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    first = scene.compute_closest_points(o3d.core.Tensor((vertices - centre).astype(np.float32)))["primitive_ids"].numpy()
    bound = np.linalg.norm(vertices - closest_points_on_triangles(faces[first.astype(np.int64)], vertices), axis=1)
    # 2. Every face that can come as close, measured in float64; the closest wins, and among
    #    equally close faces (an edge or a corner) the one the vertex is most in front of.
    point_id, face_id = _faces_within(vertices, faces, bound + TIE_M)
    offset = vertices[point_id] - closest_points_on_triangles(faces[face_id], vertices[point_id])
    distance = np.linalg.norm(offset, axis=1)
    closest = np.full(len(vertices), np.inf)
    np.minimum.at(closest, point_id, distance)
    tied = distance <= closest[point_id] + TIE_M
    side = np.full(len(vertices), -np.inf)
    np.maximum.at(side, point_id[tied], np.einsum("ij,ij->i", offset[tied], normals[face_id[tied]]))
    return np.where(side >= -LEVEL_M, closest, -closest)


def closest_points_on_triangles(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The closest point (n, 3) float64 on each triangle (n, 3, 3) to its point (n, 3): Ericson's
    ClosestPtPointTriangle (Real-Time Collision Detection, 5.1.5) on every pair at once."""
    triangles = np.asarray(triangles, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    if triangles.shape[1:] != (3, 3) or points.shape != (len(triangles), 3):
        raise ValueError(f"triangles must be (n, 3, 3) and points (n, 3), got {triangles.shape} and {points.shape}")
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac = b - a, c - a
    d1, d2 = np.einsum("ij,ij->i", ab, points - a), np.einsum("ij,ij->i", ac, points - a)
    d3, d4 = np.einsum("ij,ij->i", ab, points - b), np.einsum("ij,ij->i", ac, points - b)
    d5, d6 = np.einsum("ij,ij->i", ab, points - c), np.einsum("ij,ij->i", ac, points - c)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        on_ab, on_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        on_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        inside = 1.0 / (va + vb + vc)
    # Voronoi regions in the book's order, the first that holds wins: vertex a, b, edge ab, vertex c, edge ac, edge bc.
    regions = [
        (d1 <= 0) & (d2 <= 0),
        (d3 >= 0) & (d4 <= d3),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),
        (d6 >= 0) & (d5 <= d6),
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
    ]
    v = np.select(regions, [0.0, 1.0, on_ab, 0.0, 0.0, 1.0 - on_bc], vb * inside)
    w = np.select(regions, [0.0, 0.0, 0.0, 1.0, on_ac, on_bc], vc * inside)
    return a + v[:, None] * ab + w[:, None] * ac


def _faces_within(points: np.ndarray, faces: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point index, face index) pairs (int64) of every face (t, 3, 3) whose bounding box lies
    within ``radius`` (n,) of the point (n, 3). Points grouped by radius and faces by size (within
    4x each) pair up through kd-trees of the points and of the boxes' centres; a size class of at
    most ``FEW_FACES`` faces (a survey mesh's few large wall and ground faces, which a kd-tree would
    pair with nearly every point) is tested box by box instead."""
    from scipy.spatial import cKDTree

    low, high = faces.min(axis=1), faces.max(axis=1)
    centres, half = (low + high) / 2, np.linalg.norm(high - low, axis=1) / 2
    face_class = np.ceil(np.log(np.maximum(half, 1e-2)) / np.log(4.0)).astype(np.int64)
    point_class = np.ceil(np.log(np.maximum(radius, 1e-2)) / np.log(4.0)).astype(np.int64)
    face_groups = [np.flatnonzero(face_class == c) for c in np.unique(face_class)]
    many = [(members, cKDTree(centres[members]), half[members].max()) for members in face_groups if len(members) > FEW_FACES]
    few = np.concatenate([members for members in face_groups if len(members) <= FEW_FACES] + [np.empty(0, np.int64)])
    point_ids, face_ids = [], []
    for c in np.unique(point_class):
        members = np.flatnonzero(point_class == c)
        mine = points[members]
        tree, reach = cKDTree(mine), radius[members].max()
        for face_members, face_tree, face_half in many:
            pairs = tree.sparse_distance_matrix(face_tree, reach + face_half, output_type="ndarray")
            point_id, face_id = members[pairs["i"]], face_members[pairs["j"]]
            # a box within r of a point has its centre within r + its half diagonal (1 nm spare for rounding)
            close = pairs["v"] <= radius[point_id] + half[face_id] + 1e-9
            point_ids.append(point_id[close])
            face_ids.append(face_id[close])
        for face in few:
            inside = np.all((mine >= low[face] - reach) & (mine <= high[face] + reach), axis=1)
            point_ids.append(members[inside])
            face_ids.append(np.full(int(inside.sum()), face, dtype=np.int64))
    point_id, face_id = np.concatenate(point_ids), np.concatenate(face_ids)
    point = points[point_id]
    gap = np.maximum(np.maximum(low[face_id] - point, point - high[face_id]), 0.0)
    near = (gap**2).sum(axis=1) <= radius[point_id] ** 2
    return point_id[near], face_id[near]


def baseline_vertices(vertices: np.ndarray, survey: np.ndarray, origin: LocalOrigin, wall: np.ndarray | None = None) -> np.ndarray:
    """The survey-only surface (the paper's previous workflow) at the model's grid, (n, 3) local metres.

    vertices : (n, 3) float, local metres (their plane coordinates are kept); survey : (m, 3) float,
    campaign metres, m >= 3 not on one line; wall : (n,) bool, the vertices the plane is fitted to.
    """
    from scipy.interpolate import griddata
    from scipy.spatial import QhullError

    vertices = as_points(vertices, "model vertices")
    local = origin.to_local(as_points(survey, "survey points"))
    if len(local) < 3:
        raise ValueError(f"{len(local)} survey point(s): the baseline surface needs 3")
    centre, axes = fit_plane(vertices if wall is None else vertices[np.asarray(wall, dtype=bool)])
    flat = (vertices - centre) @ axes.T
    survey_flat = (local - centre) @ axes.T
    try:
        offset = griddata(survey_flat[:, :2], survey_flat[:, 2], flat[:, :2], method="linear")
    except QhullError:
        raise ValueError("the survey points lie on one line on the facade plane: no surface to interpolate") from None
    outside = ~np.isfinite(offset)
    if outside.any():
        offset[outside] = griddata(survey_flat[:, :2], survey_flat[:, 2], flat[outside, :2], method="nearest")
    return centre + flat[:, :2] @ axes[:2] + offset[:, None] * axes[2]
