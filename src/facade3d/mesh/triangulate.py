"""The facade surface from the registered cloud: a 2.5D triangulation of the grid, or Poisson.

``delaunay`` (the paper's method). The cloud has one point per grid pixel, and the
grid is the rectified facade: (u, v) is the facade plane seen from outside, one
pixel a fixed step in metres. The triangulation is made in that (u, v) domain
rather than in plane coordinates from :func:`facade3d.plane.fit_plane`: a Delaunay
triangulation of a square grid is any split of each cell into two triangles (the
four corners are co-circular, qhull's choice would be arbitrary), while points
projected onto a fitted plane fold over where the camera sees a reveal at an angle
(a recessed point can project outside its neighbours) and the plane triangulation
then crosses itself. Each full cell is split along its shorter 3D diagonal (the
better fit at creases), a cell with three points gives one triangle; Delaunay
edges across missing cells would be longer than any kept edge, so nothing is lost.
Then

- triangles with a 3D edge longer than ``max_edge_factor`` x the grid spacing
  (the median 3D length of a cell's shorter diagonal) are dropped: no sliver
  bridges a depth discontinuity (a recess, the edge of an opening);
- triangles with an interior angle below ``min_angle_deg`` are dropped (needles
  along a discontinuity shorter than the edge limit);
- triangles with a vertex of a hollow opening are dropped (the room seen through
  a hollow window is no part of the facade);
- pymeshlab removes duplicate and unreferenced vertices, zero-area faces and
  non-manifold edges; each vertex keeps its cloud index (in the vertex quality),
  through which its grid pixel, class and instance are mapped back.

``poisson`` (for comparison): open3d's screened Poisson reconstruction of the
points, normals estimated from neighbours and oriented towards the outside
(the facade normal), vertices of low density (below ``poisson_density_quantile``)
or farther from the cloud than the edge limit trimmed, then the same hollow removal
and cleaning. A Poisson vertex takes the class and instance of its nearest point
and the inverse-distance mean grid pixel of its 4 nearest.

Faces are counter-clockwise seen from outside (their normals point out of the
wall), vertices are local metres (campaign coordinates minus the local origin).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..classes import ETRIMS
from ..features import FeatureSettings
from ..plane import fit_plane

log = logging.getLogger(__name__)

METHODS = ("delaunay", "poisson")


@dataclass(frozen=True)
class MeshSettings:
    """Settings of :func:`build_mesh` (the ``mesh`` config section)."""

    method: str = "delaunay"
    drop_classes: tuple[str, ...] = FeatureSettings.drop_classes
    max_edge_factor: float = 3.0
    min_angle_deg: float = 2.0
    poisson_depth: int = 9
    poisson_density_quantile: float = 0.05
    normal_neighbours: int = 16

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"mesh method must be one of {', '.join(METHODS)}, got {self.method!r}")
        for name in self.drop_classes:
            ETRIMS.index(name)
        if self.max_edge_factor < 1.0:
            raise ValueError(f"max_edge_factor must be >= 1 (a cell's diagonal), got {self.max_edge_factor}")
        if not 0.0 <= self.min_angle_deg < 60.0:
            raise ValueError(f"min_angle_deg must be in [0, 60), got {self.min_angle_deg}")
        if not 5 <= self.poisson_depth <= 12:
            raise ValueError(f"poisson_depth must be in 5..12, got {self.poisson_depth}")
        if not 0.0 <= self.poisson_density_quantile < 1.0:
            raise ValueError(f"poisson_density_quantile must be in [0, 1), got {self.poisson_density_quantile}")
        if self.normal_neighbours < 3:
            raise ValueError(f"normal_neighbours must be >= 3, got {self.normal_neighbours}")


@dataclass(frozen=True)
class FacadeMesh:
    """A facade surface.

    vertices : (n, 3) float64, local metres (campaign CRS minus the local origin)
    faces : (m, 3) int64, counter-clockwise seen from outside
    grid_uv : (n, 2) float64, grid pixel of each vertex (u right, v down, pixel centres on integers)
    vertex_class : (n,) uint8 ETRIMS index; vertex_instance : (n,) int32 (0 = no element)
    grid_shape : (grid_h, grid_w); outward : (3,) unit facade normal pointing out of the wall
    stats : counts of what each step kept and removed, the spacing and the edge limit (metres)
    """

    vertices: np.ndarray
    faces: np.ndarray
    grid_uv: np.ndarray
    vertex_class: np.ndarray
    vertex_instance: np.ndarray
    grid_shape: tuple[int, int]
    outward: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def area_m2(self) -> float:
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def build_mesh(
    cloud: np.ndarray, grid_shape: tuple[int, int], hollow_instances=frozenset(), settings: MeshSettings = MeshSettings()
) -> FacadeMesh:
    """The facade mesh of a registered cloud.

    cloud : structured (n,) with x, y, z (local metres), class, instance, u, v (grid pixels), as
    :func:`facade3d.cloud.read_cloud_ply` reads ``cloud_registered.ply``; a ``hollow`` field, when
    present, marks hollow points too. grid_shape : (grid_h, grid_w) of the grid u, v index.
    hollow_instances : instance ids (elements.csv ``instance``) of hollow openings.
    """
    cloud = np.asarray(cloud)
    missing = [k for k in ("x", "y", "z", "class", "instance", "u", "v") if cloud.dtype.names is None or k not in cloud.dtype.names]
    if missing:
        raise ValueError(f"the cloud lacks field(s) {', '.join(missing)}")
    grid_h, grid_w = (int(s) for s in grid_shape)
    hollow_instances = {int(i) for i in hollow_instances}
    if 0 in hollow_instances:
        raise ValueError("instance 0 means 'no element' and cannot be hollow")
    if len(cloud) and (cloud["u"].max() >= grid_w or cloud["v"].max() >= grid_h):
        raise ValueError(f"grid pixels up to u={cloud['u'].max()}, v={cloud['v'].max()} lie outside the {grid_h} x {grid_w} grid")
    dropped = np.isin(cloud["class"], [ETRIMS.index(c) for c in settings.drop_classes])
    points = cloud[~dropped]
    if len(points) < 3:
        raise ValueError(f"{len(points)} point(s) left after dropping classes {', '.join(settings.drop_classes)}; a mesh needs 3")
    xyz = np.column_stack([points["x"], points["y"], points["z"]]).astype(np.float64)
    uv = np.column_stack([points["u"], points["v"]]).astype(np.float64)
    hollow = np.isin(points["instance"], sorted(hollow_instances))
    if "hollow" in points.dtype.names:
        hollow |= points["hollow"].astype(bool)
    outward = outward_normal(xyz, uv, points["class"] == ETRIMS.index("building"))
    stats = {
        "method": settings.method,
        "points_in": int(len(cloud)),
        "points_dropped_by_class": int(dropped.sum()),
        "points_used": int(len(points)),
        "hollow_points": int(hollow.sum()),
    }
    if settings.method == "delaunay":
        faces, more = _grid_surface(xyz, points["u"].astype(np.int64), points["v"].astype(np.int64), (grid_h, grid_w), hollow, settings)
        vertices, grid_uv = xyz, uv
        vertex_class, vertex_instance = points["class"], points["instance"]
    else:
        vertices, faces, grid_uv, nearest, more = _poisson_surface(xyz, uv, hollow, outward, (grid_h, grid_w), settings)
        vertex_class, vertex_instance = points["class"][nearest], points["instance"][nearest]
    vertices, faces, kept, cleaned = clean(vertices, faces)
    mesh = FacadeMesh(
        vertices,
        faces,
        grid_uv[kept],
        np.asarray(vertex_class)[kept].astype(np.uint8),
        np.asarray(vertex_instance)[kept].astype(np.int32),
        (grid_h, grid_w),
        outward,
        stats,
    )
    stats.update({**more, **cleaned, "vertices": int(len(vertices)), "faces": int(len(faces)), "area_m2": round(mesh.area_m2, 4)})
    log.info("%s mesh: %d vertices, %d faces, %.2f m^2", settings.method, len(vertices), len(faces), stats["area_m2"])
    return mesh


def outward_normal(xyz: np.ndarray, uv: np.ndarray, wall: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the wall plane (fit_plane of the ``wall`` points, all points when fewer
    than 3) pointing out of the wall: the grid is the facade seen from outside, u to the right and
    v down, so outside is the side of (direction of +v) x (direction of +u)."""
    use = wall if wall.sum() >= 3 else np.ones(len(xyz), dtype=bool)
    _, axes = fit_plane(xyz[use])
    design = np.column_stack([uv[use] - uv[use].mean(axis=0), np.ones(int(use.sum()))])
    (along_u, along_v, _), *_ = np.linalg.lstsq(design, xyz[use], rcond=None)
    outside = np.cross(along_v, along_u)
    if np.linalg.norm(outside) == 0:
        raise ValueError("the grid pixels of the wall points are collinear: the outside of the facade is undefined")
    normal = axes[2]
    return normal if normal @ outside > 0 else -normal


def _cells(xyz, u, v, shape):
    """The grid cells' corner indices a = (u, v), b = (u + 1, v), c = (u, v + 1), d = (u + 1, v + 1)
    (-1 = no point), which cells are full, their 3D diagonals |ad|, |bc| and the grid spacing."""
    index = np.full(shape, -1, dtype=np.int64)
    index[v, u] = np.arange(len(xyz))
    if (index >= 0).sum() != len(xyz):
        raise ValueError("two cloud points share a grid pixel: the cloud is not one point per grid pixel")
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, :-1].ravel(), index[1:, 1:].ravel()
    full = (a >= 0) & (b >= 0) & (c >= 0) & (d >= 0)
    if not full.any():
        raise ValueError("no grid cell has all four corners: the cloud is too sparse to triangulate")
    diagonal_ad = _length(xyz, a, d, full)
    diagonal_bc = _length(xyz, b, c, full)
    spacing = float(np.median(np.minimum(diagonal_ad, diagonal_bc)[full]))
    return (a, b, c, d), full, diagonal_ad <= diagonal_bc, spacing


def _grid_surface(xyz, u, v, shape, hollow, settings):
    """Triangles (m, 3) over the grid cells after the filters, and the counts."""
    (a, b, c, d), full, split_ad, spacing = _cells(xyz, u, v, shape)
    # the four triangles a cell can hold, each counter-clockwise seen from outside
    candidates = [((a, c, d), split_ad), ((a, d, b), split_ad), ((a, c, b), ~split_ad), ((b, c, d), ~split_ad)]
    triangles = []
    for (p, q, r), chosen in candidates:
        present = (p >= 0) & (q >= 0) & (r >= 0)
        keep = present & (~full | chosen)
        triangles.append(np.column_stack([p[keep], q[keep], r[keep]]))
    faces = np.vstack(triangles)
    candidate_faces = len(faces)
    edges = np.stack([np.linalg.norm(xyz[faces[:, k]] - xyz[faces[:, (k + 1) % 3]], axis=1) for k in range(3)], axis=1)
    max_edge = settings.max_edge_factor * spacing
    long_edge = edges.max(axis=1) > max_edge
    thin = _min_angle_deg(edges) < settings.min_angle_deg
    holed = hollow[faces].any(axis=1)
    faces = faces[~(long_edge | thin | holed)]
    return faces, {
        "spacing_m": round(spacing, 5),
        "max_edge_m": round(max_edge, 5),
        "faces_candidate": int(candidate_faces),
        "faces_long_edge": int(long_edge.sum()),
        "faces_thin": int((thin & ~long_edge).sum()),
        "faces_hollow": int((holed & ~(long_edge | thin)).sum()),
    }


def _length(xyz, i, j, valid):
    out = np.full(len(i), np.inf)
    out[valid] = np.linalg.norm(xyz[i[valid]] - xyz[j[valid]], axis=1)
    return out


def _min_angle_deg(edges: np.ndarray) -> np.ndarray:
    """Smallest interior angle (degrees) of triangles with side lengths (m, 3) (law of cosines)."""
    sides = np.sort(edges, axis=1)
    shortest, x, y = sides[:, 0], sides[:, 1], sides[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        cosine = (x**2 + y**2 - shortest**2) / (2 * x * y)
    return np.degrees(np.arccos(np.clip(np.nan_to_num(cosine, nan=1.0), -1.0, 1.0)))


def _poisson_surface(xyz, uv, hollow, outward, shape, settings):
    import open3d as o3d
    from scipy.spatial import cKDTree

    spacing = _cells(xyz, uv[:, 0].astype(np.int64), uv[:, 1].astype(np.int64), shape)[3]
    tree = cKDTree(xyz)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(settings.normal_neighbours))
    cloud.orient_normals_to_align_with_direction(outward)
    surface, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=settings.poisson_depth, n_threads=1)
    vertices = np.asarray(surface.vertices, dtype=np.float64)
    faces = np.asarray(surface.triangles, dtype=np.int64)
    density = np.asarray(density)
    distance, neighbours = tree.query(vertices, k=4)
    max_edge = settings.max_edge_factor * spacing
    sparse = density < np.quantile(density, settings.poisson_density_quantile)
    far = distance[:, 0] > max_edge
    nearest = neighbours[:, 0]
    weights = 1.0 / np.maximum(distance, 1e-9)
    grid_uv = (uv[neighbours] * weights[..., None]).sum(axis=1) / weights.sum(axis=1, keepdims=True)
    drop = sparse | far
    trimmed = drop[faces].any(axis=1)
    holed = hollow[nearest][faces].any(axis=1) & ~trimmed
    faces = faces[~(trimmed | holed)]
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    if len(faces) and normals.sum(axis=0) @ outward < 0:
        faces = faces[:, ::-1]
    return (
        vertices,
        faces,
        grid_uv,
        nearest,
        {
            "spacing_m": round(spacing, 5),
            "max_edge_m": round(max_edge, 5),
            "poisson_vertices": int(len(vertices)),
            "faces_candidate": int(len(trimmed)),
            "faces_trimmed": int(trimmed.sum()),
            "faces_hollow": int(holed.sum()),
        },
    )


def clean(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """pymeshlab cleaning: duplicate vertices (and the faces they collapse) and faces, zero-area
    faces, faces on non-manifold edges, unreferenced vertices. Returns vertices (k, 3), faces, the
    index (k,) of each kept vertex in the input (carried through pymeshlab in the vertex quality)
    and what each step removed."""
    import pymeshlab

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(faces):
        raise ValueError("no face is left to clean: every triangle was filtered out")
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(
        pymeshlab.Mesh(
            vertex_matrix=vertices, face_matrix=faces.astype(np.int32), v_scalar_array=np.arange(len(vertices), dtype=np.float64)
        )
    )
    counts = {"faces_before_cleaning": int(len(faces))}

    def size(element: str) -> int:
        current = meshes.current_mesh()
        return current.vertex_number() if element == "vertices" else current.face_number()

    for key, step in (
        ("duplicate_vertices", "meshing_remove_duplicate_vertices"),
        ("duplicate_faces", "meshing_remove_duplicate_faces"),
        ("null_faces", "meshing_remove_null_faces"),
        ("non_manifold_faces", "meshing_repair_non_manifold_edges"),
        ("unreferenced_vertices", "meshing_remove_unreferenced_vertices"),
    ):
        element = key.rsplit("_", 1)[1]
        before = size(element)
        meshes.apply_filter(step)
        counts[f"cleaning_{key}"] = int(before - size(element))
    result = meshes.current_mesh()
    kept = np.rint(result.vertex_scalar_array()).astype(np.int64)
    return result.vertex_matrix().astype(np.float64), result.face_matrix().astype(np.int64), kept, counts


def distance_to_reference(
    mesh: FacadeMesh, reference_vertices: np.ndarray, reference_faces: np.ndarray, samples: int = 20000, seed: int = 0
) -> np.ndarray:
    """Unsigned distances (metres) to a reference surface from the mesh's vertices and ``samples``
    points drawn uniformly over its faces (seeded).

    reference_vertices : (k, 3) float, in the mesh's local frame (subtract the local origin first:
    the distance query runs in float32) ; reference_faces : (j, 3) int.
    """
    import open3d as o3d
    import trimesh

    reference_vertices = np.asarray(reference_vertices, dtype=np.float64)
    if np.abs(reference_vertices).max() > 1e5:
        raise ValueError("reference vertices look like absolute campaign coordinates; subtract the local origin first")
    surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    drawn, _ = trimesh.sample.sample_surface(surface, samples, seed=seed)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(reference_vertices.astype(np.float32)), o3d.core.Tensor(np.asarray(reference_faces).astype(np.uint32))
    )
    query = np.vstack([mesh.vertices, drawn]).astype(np.float32)
    return scene.compute_distance(o3d.core.Tensor(query)).numpy().astype(np.float64)
