"""The mesh stage's surface: grid triangulation, filters, hollow openings, Poisson, textures, oracle accuracy."""

import json

import numpy as np
import pytest
from numpy.lib import recfunctions

from facade3d.classes import ETRIMS
from facade3d.cloud import VERTEX
from facade3d.mesh import (
    FacadeMesh,
    MeshSettings,
    build_mesh,
    diffuse_texture,
    distance_to_reference,
    normal_map,
    texture_coordinates,
    vertex_colours,
)

STEP = 0.1  # metres per grid pixel of the hand-built clouds
WINDOW = ETRIMS.index("window")
BUILDING = ETRIMS.index("building")


def grid_cloud(shape=(40, 60), recess=None, hollow=None, sky_rows=0):
    """A wall in the E-H plane seen from -N (outside = -y), one point per grid pixel, STEP apart.

    recess / hollow : (u0, u1, v0, v1, depth) pixel boxes (inclusive) moved ``depth`` metres into the
    wall (+y), class window, instance 1 / 2; the top ``sky_rows`` rows are sky.
    """
    grid_h, grid_w = shape
    v, u = np.mgrid[0:grid_h, 0:grid_w]
    u, v = u.ravel(), v.ravel()
    cloud = np.zeros(len(u), dtype=VERTEX)
    cloud["u"], cloud["v"] = u, v
    cloud["x"], cloud["z"] = u * STEP, (grid_h - 1 - v) * STEP
    cloud["class"] = BUILDING
    for instance, box in ((1, recess), (2, hollow)):
        if box is None:
            continue
        u0, u1, v0, v1, depth = box
        inside = (u >= u0) & (u <= u1) & (v >= v0) & (v <= v1)
        cloud["y"][inside] = depth
        cloud["class"][inside] = WINDOW
        cloud["instance"][inside] = instance
    cloud["class"][v < sky_rows] = ETRIMS.index("sky")
    return cloud


def face_points(mesh: FacadeMesh) -> np.ndarray:
    return mesh.vertices[mesh.faces]  # (m, 3, 3)


def longest_edges(mesh: FacadeMesh) -> np.ndarray:
    p = face_points(mesh)
    return np.max([np.linalg.norm(p[:, k] - p[:, (k + 1) % 3], axis=1) for k in range(3)], axis=0)


def projected_area(mesh: FacadeMesh) -> float:
    """Area (m^2) of the faces projected on the wall plane (x, z)."""
    p = face_points(mesh)[:, :, [0, 2]]
    a, b = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return float(0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum())


def test_no_face_bridges_a_recess_and_the_recess_is_kept():
    cloud = grid_cloud(recess=(20, 35, 10, 25, 0.5))
    mesh = build_mesh(cloud, (40, 60))
    depth = face_points(mesh)[:, :, 1]
    assert not ((depth.min(axis=1) < 0.25) & (depth.max(axis=1) > 0.25)).any()  # no face with one foot on each level
    assert (depth.min(axis=1) > 0.25).sum() == 2 * 15 * 15  # the recess back: every cell inside it
    assert longest_edges(mesh).max() <= mesh.stats["max_edge_m"] and mesh.stats["max_edge_m"] == pytest.approx(
        3.0 * STEP * np.sqrt(2), rel=1e-4
    )
    # the ring of 17 x 17 - 15 x 15 cells round the recess loses both triangles, except its 4 corner
    # cells: split along the short diagonal, their triangle of three wall points stays
    assert mesh.stats["faces_long_edge"] == 2 * 60 + 4
    bridged = build_mesh(cloud, (40, 60), settings=MeshSettings(max_edge_factor=10.0))
    assert longest_edges(bridged).max() > 0.5 and bridged.stats["faces_long_edge"] == 0


def test_faces_face_outwards_and_vertices_keep_their_grid_pixel():
    cloud = grid_cloud(recess=(20, 35, 10, 25, 0.5))
    mesh = build_mesh(cloud, (40, 60))
    assert mesh.outward == pytest.approx([0.0, -1.0, 0.0])
    p = face_points(mesh)
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (normals @ mesh.outward > 0).all()
    pixel = mesh.grid_uv.astype(int)
    lookup = {(int(c["u"]), int(c["v"])): i for i, c in enumerate(cloud)}
    rows = np.array([lookup[(u, v)] for u, v in pixel])
    assert np.array_equal(mesh.vertices, np.column_stack([cloud[k][rows] for k in "xyz"]).astype(np.float64))
    assert np.array_equal(mesh.vertex_class, cloud["class"][rows]) and np.array_equal(mesh.vertex_instance, cloud["instance"][rows])


def test_a_hollow_opening_is_a_hole_of_the_expected_area():
    cloud = grid_cloud(hollow=(40, 50, 5, 15, 4.0))
    mesh = build_mesh(cloud, (40, 60), hollow_instances={2})
    assert not (mesh.vertex_instance == 2).any()
    centre = face_points(mesh).mean(axis=1)
    inside = (centre[:, 0] > 40 * STEP) & (centre[:, 0] < 50 * STEP) & (centre[:, 2] > 24 * STEP) & (centre[:, 2] < 34 * STEP)
    assert inside.sum() == 0
    full = 59 * 39 * STEP**2
    # every cell with a hollow corner goes, (11 + 1) x (11 + 1) cells round the 11 x 11 hollow pixels,
    # but for the wall triangle of the 4 corner cells (split along their short diagonal)
    assert full - projected_area(mesh) == pytest.approx((12 * 12 - 4 * 0.5) * STEP**2, abs=1e-5)
    kept = build_mesh(cloud, (40, 60))
    assert (kept.vertex_instance == 2).any()  # not hollow: the room behind is meshed
    flagged = recfunctions.append_fields(cloud, "hollow", (cloud["instance"] == 2).astype(np.uint8), usemask=False)
    by_field = build_mesh(flagged, (40, 60))
    assert np.array_equal(by_field.faces, mesh.faces)


def test_classes_outside_the_facade_are_dropped():
    cloud = grid_cloud(sky_rows=5)
    mesh = build_mesh(cloud, (40, 60))
    assert mesh.stats["points_dropped_by_class"] == 5 * 60 and not (mesh.vertex_class == ETRIMS.index("sky")).any()
    assert mesh.vertices[:, 2].max() == pytest.approx((40 - 1 - 5) * STEP, abs=1e-6)
    everything = build_mesh(cloud, (40, 60), settings=MeshSettings(drop_classes=()))
    assert len(everything.vertices) == 40 * 60


def test_needles_are_dropped_by_the_angle_filter():
    cloud = grid_cloud()
    row = (cloud["v"] == 20) & (cloud["u"] == 30)
    cloud["z"][row] = cloud["z"][cloud["v"] == 21][0] + 0.002  # one point pushed almost onto the row below
    thin = build_mesh(cloud, (40, 60), settings=MeshSettings(min_angle_deg=5.0))
    assert thin.stats["faces_thin"] > 0
    assert build_mesh(cloud, (40, 60), settings=MeshSettings(min_angle_deg=0.0)).stats["faces_thin"] == 0


def test_pymeshlab_cleaning_keeps_the_attributes_of_merged_vertices():
    cloud = grid_cloud()
    twin = (cloud["u"] == 10) & (cloud["v"] == 10)
    neighbour = (cloud["u"] == 11) & (cloud["v"] == 10)
    for k in "xyz":
        cloud[k][twin] = cloud[k][neighbour]  # two grid pixels, one position: pymeshlab merges them
    mesh = build_mesh(cloud, (40, 60), settings=MeshSettings(min_angle_deg=0.0))
    assert mesh.stats["cleaning_duplicate_vertices"] == 1 and mesh.stats["faces"] < mesh.stats["faces_before_cleaning"]
    lookup = {(int(c["u"]), int(c["v"])): np.array([c["x"], c["y"], c["z"]]) for c in cloud}
    expected = np.array([lookup[(int(u), int(v))] for u, v in mesh.grid_uv])
    assert np.array_equal(mesh.vertices, expected)
    assert mesh.faces.max() < len(mesh.vertices)


def test_poisson_follows_the_wall_and_cuts_hollow_openings():
    cloud = grid_cloud(shape=(30, 40), recess=(5, 15, 5, 15, 0.3), hollow=(25, 33, 8, 18, 3.0))
    mesh = build_mesh(cloud, (30, 40), hollow_instances={2}, settings=MeshSettings(method="poisson", poisson_depth=7))
    assert mesh.stats["method"] == "poisson" and len(mesh.faces) > 1000
    assert not (mesh.vertex_instance == 2).any()
    wall = mesh.vertex_instance == 0
    assert np.percentile(np.abs(mesh.vertices[wall, 1]), 90) < 0.02  # the wall is y = 0
    assert mesh.grid_uv.min() >= 0 and (mesh.grid_uv.max(axis=0) <= [39 + 1e-9, 29 + 1e-9]).all()
    p = face_points(mesh)
    assert (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) @ mesh.outward > 0).mean() > 0.9


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(hollow_instances={0}), "instance 0"),
        (dict(grid_shape=(40, 50)), "outside the 40 x 50 grid"),
        (dict(settings=MeshSettings(drop_classes=("building", "window"))), "0 point"),
    ],
)
def test_bad_input_is_refused(bad, message):
    arguments = {"cloud": grid_cloud(), "grid_shape": (40, 60), **bad}
    with pytest.raises(ValueError, match=message):
        build_mesh(**arguments)


def test_bad_settings_and_clouds_are_refused():
    with pytest.raises(ValueError, match="delaunay, poisson"):
        MeshSettings(method="ball-pivoting")
    with pytest.raises(ValueError, match="no class 'trees'"):
        MeshSettings(drop_classes=("trees",))
    with pytest.raises(ValueError, match="lacks field"):
        build_mesh(np.zeros(5, dtype=[("x", "f4")]), (4, 4))
    doubled = np.concatenate([grid_cloud(), grid_cloud()[:1]])
    with pytest.raises(ValueError, match="share a grid pixel"):
        build_mesh(doubled, (40, 60))


def test_texture_coordinates_put_the_origin_where_each_format_wants_it():
    corners = np.array([[0.0, 0.0], [255.0, 255.0]])
    np.testing.assert_allclose(texture_coordinates(corners, (256, 256), "top-left"), [[0.5 / 256, 0.5 / 256], [255.5 / 256, 255.5 / 256]])
    np.testing.assert_allclose(
        texture_coordinates(corners, (256, 256), "bottom-left"), [[0.5 / 256, 255.5 / 256], [255.5 / 256, 0.5 / 256]]
    )
    with pytest.raises(ValueError, match="top-left, bottom-left"):
        texture_coordinates(corners, (256, 256), "centre")


def test_vertex_colours_and_diffuse_cap():
    image = np.zeros((80, 120, 3), np.uint8)
    image[:40, :60] = (255, 0, 0)
    image[40:, 60:] = (0, 0, 255)
    colours = vertex_colours(image, np.array([[1.0, 1.0], [10.0, 6.0], [5.5, 2.0]]), (8, 12))
    assert colours.tolist() == [[255, 0, 0], [0, 0, 255], [128, 0, 0]]  # the last between a red and a black cell
    assert diffuse_texture(np.zeros((100, 5000, 3), np.uint8), 1000).shape == (20, 1000, 3)
    assert np.array_equal(diffuse_texture(image, 1000), image)


def test_normal_map_is_flat_blue_and_tilts_the_opengl_way():
    flat = normal_map(np.full((32, 32, 3), 90, np.uint8), 2.0, 1.0)
    assert (flat == [128, 128, 255]).all()
    ramp = np.tile(np.linspace(0, 255, 64).astype(np.uint8), (64, 1))
    right = normal_map(np.dstack([ramp] * 3), 20.0, 0.0)  # brighter (higher) to the right: faces left
    assert (right[8:-8, 8:-8, 0] < 120).all() and (np.abs(right[8:-8, 8:-8, 1].astype(int) - 128) <= 1).all()
    down = normal_map(np.dstack([ramp.T] * 3), 20.0, 0.0)  # higher towards the bottom rows: faces up, +Y (green) in OpenGL
    assert (down[8:-8, 8:-8, 1] > 136).all() and (right[..., 2] >= 128).all() and (down[..., 2] >= 128).all()


def _oracle_cloud(outdir, scene_name, view, wall_name, grid=256):
    """A registered-like cloud of one wall: each grid pixel's ray from the camera through the facade
    rectangle, hit on the true mesh (open3d ray casting); local metres of the scene's origin."""
    import open3d as o3d
    from plyfile import PlyData

    scene = json.loads((outdir / scene_name / "scene.json").read_text())
    camera = json.loads((outdir / scene_name / f"{view}_camera.json").read_text())["camera"]
    offset = np.array([scene["local_origin"][k] for k in "ENH"])
    ply = PlyData.read(str(outdir / scene_name / "mesh_true.ply"))
    vertices = np.column_stack([ply["vertex"][k] for k in "xyz"]) - offset
    faces = np.vstack(ply["face"]["vertex_indices"]).astype(np.int64)
    classes = np.asarray(ply["face"]["class"])
    wall = scene["walls"][wall_name]
    origin, axis = np.array(wall["origin_local"]), np.array(wall["axis"])
    v, u = np.mgrid[0:grid, 0:grid]
    s = (u.ravel() + 0.5) * wall["width_m"] / grid
    t = wall["height_m"] - (v.ravel() + 0.5) * wall["height_m"] / grid
    targets = origin + s[:, None] * axis + t[:, None] * np.array([0.0, 0.0, 1.0])
    centre = np.array(camera["center"])
    directions = (targets - centre) / np.linalg.norm(targets - centre, axis=1, keepdims=True)
    caster = o3d.t.geometry.RaycastingScene()
    caster.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    rays = np.hstack([np.tile(centre, (len(directions), 1)), directions]).astype(np.float32)
    hit = caster.cast_rays(o3d.core.Tensor(rays))
    distance, face = hit["t_hit"].numpy(), hit["primitive_ids"].numpy().astype(np.int64)
    ok = np.isfinite(distance)
    cloud = np.zeros(int(ok.sum()), dtype=VERTEX)
    points = centre + distance[ok, None] * directions[ok]
    cloud["x"], cloud["y"], cloud["z"] = points.T
    cloud["class"] = classes[face[ok]]
    cloud["u"], cloud["v"] = u.ravel()[ok], v.ravel()[ok]
    for number, opening in enumerate(wall["openings"], start=1):
        inside = (
            (s[ok] >= opening["s0"])
            & (s[ok] <= opening["s0"] + opening["width"])
            & (t[ok] >= opening["t0"])
            & (t[ok] <= opening["t0"] + opening["height"])
        )
        cloud["instance"][inside & np.isin(cloud["class"], [WINDOW, ETRIMS.index("door")])] = number
    hollow = {n for n, o in enumerate(wall["openings"], start=1) if o["hollow"]}
    return cloud, hollow, vertices, faces, wall


@pytest.mark.parametrize("scene, view, wall", [("historic", "front", "front"), ("modern", "oblique", "front")])
def test_oracle_mesh_lies_on_the_true_mesh(small_campaign, scene, view, wall):
    outdir, _ = small_campaign
    cloud, hollow, true_vertices, true_faces, record = _oracle_cloud(outdir, scene, view, wall)
    mesh = build_mesh(cloud, (256, 256), hollow)
    distance = distance_to_reference(mesh, true_vertices, true_faces, samples=20000, seed=0)
    assert distance.mean() <= 0.01 and np.percentile(distance, 95) <= 0.02
    wall_area = record["width_m"] * record["height_m"] - sum(o["width"] * o["height"] for o in record["openings"] if o["hollow"])
    assert 0.95 * wall_area < mesh.area_m2 < 1.15 * wall_area
    assert not np.isin(mesh.vertex_instance, sorted(hollow)).any()
