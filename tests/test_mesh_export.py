"""The mesh stage's files: OBJ/MTL, GLB, PLY, georef.json; reloaded in trimesh and open3d, glTF validated."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_mesh import grid_cloud

from facade3d.crs import LocalOrigin
from facade3d.mesh import GLTF_FROM_LOCAL, MeshFiles, build_mesh, export_mesh, georeference
from facade3d.mesh.export import vertex_normals

REPO = Path(__file__).resolve().parents[1]
ORIGIN = LocalOrigin((502000.0, 3931000.0, 0.0))
GLTF_VALIDATOR = "gltf-validator@2.0.0-dev.3.10"
QUADRANTS = {"top-left": (255, 0, 0), "top-right": (0, 255, 0), "bottom-left": (0, 0, 255), "bottom-right": (255, 255, 255)}


def quadrant_photo(height=160, width=240):
    """A 'rectified photo' whose four quadrants have the colours of QUADRANTS."""
    image = np.zeros((height, width, 3), np.uint8)
    h, w = height // 2, width // 2
    image[:h, :w], image[:h, w:] = QUADRANTS["top-left"], QUADRANTS["top-right"]
    image[h:, :w], image[h:, w:] = QUADRANTS["bottom-left"], QUADRANTS["bottom-right"]
    return image


def quadrant_of(mesh):
    """Expected colour (n, 3) of each vertex from its grid pixel (clear of the quadrant borders; None elsewhere)."""
    grid_h, grid_w = mesh.grid_shape
    u, v = mesh.grid_uv.T
    clear = (np.abs(u + 0.5 - grid_w / 2) > 2) & (np.abs(v + 0.5 - grid_h / 2) > 2)
    names = np.where(v < grid_h / 2, "top-", "bottom-").astype(object) + np.where(u < grid_w / 2, "left", "right").astype(object)
    return clear, np.array([QUADRANTS[n] for n in names])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    cloud = grid_cloud(recess=(20, 35, 10, 25, 0.5), hollow=(42, 52, 26, 34, 3.0))
    cloud["x"] += 80.0
    cloud["y"] += 40.0
    mesh = build_mesh(cloud, (40, 60), hollow_instances={2})
    outdir = tmp_path_factory.mktemp("mesh")
    files = MeshFiles.in_directory(outdir)
    summary = export_mesh(mesh, quadrant_photo(), ORIGIN, "EPSG:2100", files)
    return mesh, files, summary


def sample(image, uv_bottom_left):
    """Colours (n, 3) of a PIL image at texture coordinates with the origin bottom-left (trimesh's convention)."""
    array = np.asarray(image.convert("RGB"))
    height, width = array.shape[:2]
    cols = np.clip((uv_bottom_left[:, 0] * width).astype(int), 0, width - 1)
    rows = np.clip(((1.0 - uv_bottom_left[:, 1]) * height).astype(int), 0, height - 1)
    return array[rows, cols]


def test_vertex_normals_are_trimeshs_angle_weighted_ones():
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(4)
    vertices = rng.normal(0, 1, (400, 3))
    faces = rng.integers(0, 400, (900, 3))
    faces[:20, 2] = faces[:20, 1]  # no area
    expected = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
    ours = vertex_normals(vertices, faces, np.array([0.0, 0.0, 1.0]))
    used = np.isin(np.arange(400), faces[20:])
    assert np.abs(ours[used] - expected[used]).max() < 1e-12
    assert np.allclose(ours[~used], [0, 0, 1])


def test_every_file_is_written_and_no_temporary_is_left(exported):
    _, files, summary = exported
    names = sorted(p.name for p in files.obj.parent.iterdir())
    assert names == ["diffuse.png", "georef.json", "mesh.glb", "mesh.mtl", "mesh.obj", "mesh.ply", "normal.png"]
    assert all(summary["bytes"][n] > 0 for n in names)
    mtl = files.mtl.read_text()
    assert "map_Kd diffuse.png" in mtl and "norm normal.png" in mtl and "map_Bump -bm 1 normal.png" in mtl
    assert "mtllib mesh.mtl" in files.obj.read_text()


def test_obj_reloads_in_trimesh_with_its_textures_the_right_way_up(exported):
    import trimesh

    mesh, files, _ = exported
    loaded = trimesh.load(files.obj, force="mesh", process=False)
    assert loaded.vertices.shape == mesh.vertices.shape
    np.testing.assert_allclose(loaded.vertices, mesh.vertices @ GLTF_FROM_LOCAL.T, atol=2e-6)
    material = loaded.visual.material
    assert material.image.size == (240, 160) and material.kwargs["norm"] == ["normal.png"]
    clear, expected = quadrant_of(mesh)
    assert np.array_equal(sample(material.image, loaded.visual.uv)[clear], expected[clear])


def test_obj_stands_y_up_with_the_extents_and_normals_of_the_glb(exported):
    import trimesh

    mesh, files, _ = exported
    obj = trimesh.load(files.obj, force="mesh", process=False)
    glb = trimesh.load(files.glb, force="mesh", process=False)
    np.testing.assert_allclose(obj.bounds, glb.bounds, atol=1e-4)
    heights = mesh.vertices[:, 2]
    np.testing.assert_allclose(obj.bounds[:, 1], [heights.min(), heights.max()], atol=1e-5)  # Y = height
    np.testing.assert_allclose(obj.bounds[:, 2], [-mesh.vertices[:, 1].max(), -mesh.vertices[:, 1].min()], atol=1e-5)  # Z = -N
    wall = mesh.vertex_instance == 0
    assert (obj.vertex_normals[wall] @ (GLTF_FROM_LOCAL @ mesh.outward) > 0.99).all()
    np.testing.assert_allclose(obj.vertex_normals, glb.vertex_normals, atol=1e-4)
    header = [line for line in files.obj.read_text().splitlines() if line.startswith("#")]
    assert "# axes X = E, Y = H, Z = -N (Y up, as glTF), metres minus local_origin" in header


def test_glb_reloads_in_trimesh_y_up_with_both_textures_and_the_georeference(exported):
    import trimesh

    mesh, files, _ = exported
    loaded = trimesh.load(files.glb, force="mesh", process=False)
    np.testing.assert_allclose(loaded.vertices, mesh.vertices @ GLTF_FROM_LOCAL.T, atol=1e-4)
    assert loaded.vertices[:, 1].max() == pytest.approx(mesh.vertices[:, 2].max(), abs=1e-4)  # glTF Y = height
    material = loaded.visual.material
    assert material.baseColorTexture.size == (240, 160) and material.normalTexture.size == (240, 160)
    normal_pixels = np.asarray(material.normalTexture)
    assert (normal_pixels[..., 2] >= 128).all()
    clear, expected = quadrant_of(mesh)
    assert np.array_equal(sample(material.baseColorTexture, loaded.visual.uv)[clear], expected[clear])
    extras = trimesh.load(files.glb).metadata
    assert extras["crs"] == "EPSG:2100" and extras["local_origin"] == {"E": 502000.0, "N": 3931000.0, "H": 0.0}
    assert extras["gltf_from_local"] == GLTF_FROM_LOCAL.tolist()


def test_glb_tangents_run_along_the_texture(exported):
    import pygltflib

    mesh, files, _ = exported
    gltf = pygltflib.GLTF2.load(str(files.glb))
    blob, attributes = gltf.binary_blob(), gltf.meshes[0].primitives[0].attributes

    def read(index, width):
        accessor = gltf.accessors[index]
        offset = gltf.bufferViews[accessor.bufferView].byteOffset + (accessor.byteOffset or 0)
        return np.frombuffer(blob, np.float32, accessor.count * width, offset).reshape(-1, width)

    tangents, normals = read(attributes.TANGENT, 4), read(attributes.NORMAL, 3)
    wall = mesh.vertex_instance == 0
    # texture +s is grid +u (east here), texture up (the normal map's +Y) is height: glTF +X and +Y
    np.testing.assert_allclose(tangents[wall, :3], np.tile([1.0, 0.0, 0.0], (wall.sum(), 1)), atol=1e-3)
    bitangents = np.cross(normals, tangents[:, :3]) * tangents[:, 3:]
    np.testing.assert_allclose(bitangents[wall], np.tile([0.0, 1.0, 0.0], (wall.sum(), 1)), atol=1e-3)
    assert set(np.unique(tangents[:, 3])) <= {-1.0, 1.0}


def test_files_open_in_open3d_with_textures_and_colours(exported):
    import open3d as o3d

    mesh, files, _ = exported
    obj = o3d.io.read_triangle_mesh(str(files.obj), True)
    assert (
        len(obj.vertices) == len(mesh.vertices) and len(obj.triangles) == len(mesh.faces) and obj.has_textures() and obj.has_triangle_uvs()
    )
    glb = o3d.io.read_triangle_model(str(files.glb))
    assert glb.materials[0].albedo_img is not None and glb.materials[0].normal_img is not None
    assert np.asarray(glb.materials[0].normal_img).shape == (160, 240, 3)
    ply = o3d.io.read_triangle_mesh(str(files.ply))
    assert len(ply.vertices) == len(mesh.vertices) and len(ply.triangles) == len(mesh.faces)
    assert ply.has_vertex_colors() and ply.has_vertex_normals()
    np.testing.assert_allclose(np.asarray(ply.vertices), mesh.vertices, atol=1e-5)
    normals = np.asarray(ply.vertex_normals)
    assert (normals[mesh.vertex_instance == 0] @ mesh.outward > 0.99).all()
    clear, expected = quadrant_of(mesh)
    assert np.array_equal(np.rint(np.asarray(ply.vertex_colors) * 255)[clear], expected[clear])


def test_ply_keeps_class_instance_and_the_georeference(exported):
    from plyfile import PlyData

    from facade3d.exchange import read_ply

    mesh, files, _ = exported
    ply = PlyData.read(str(files.ply))
    properties = ply["vertex"].data.dtype.names  # as CloudCompare sees them: it keeps only scalar_* as scalar fields
    assert {"scalar_class", "scalar_instance", "scalar_u", "scalar_v"} <= set(properties) and not {"class", "instance", "u", "v"} & set(
        properties
    )
    assert np.array_equal(ply["vertex"]["scalar_class"], mesh.vertex_class) and np.array_equal(
        ply["vertex"]["scalar_instance"], mesh.vertex_instance
    )
    back = read_ply(files.ply).fields
    assert np.array_equal(back["class"], mesh.vertex_class) and np.array_equal(back["u"], mesh.grid_uv[:, 0].astype(np.float32))
    assert np.array_equal(np.vstack(ply["face"]["vertex_indices"]), mesh.faces)
    assert "crs EPSG:2100" in ply.comments and "local_origin 502000.000 3931000.000 0.000" in ply.comments
    assert "TextureFile diffuse.png" in ply.comments and "axes x = E, y = N, z = H (Z up), metres minus local_origin" in ply.comments
    np.testing.assert_allclose(ply["vertex"]["texture_v"], 1.0 - (mesh.grid_uv[:, 1] + 0.5) / 40, atol=1e-6)


def test_georef_sidecar(exported):
    _, files, _ = exported
    record = json.loads(files.georef.read_text())
    assert (
        record["crs"] == "EPSG:2100" and record["local_origin"] == {"E": 502000.0, "N": 3931000.0, "H": 0.0} and record["units"] == "metre"
    )
    assert record["axes"]["glb"].startswith("X = E, Y = H, Z = -N") and record["axes"]["obj"] == record["axes"]["glb"]
    assert record["axes"]["ply"].startswith("x = E, y = N, z = H")
    assert record["files"]["glb"] == "mesh.glb"
    lon, lat = record["local_origin_wgs84_lon_lat"]
    assert 23.9 < lon < 24.1 and 35.4 < lat < 35.6  # Chania
    with pytest.raises(ValueError, match="unknown CRS"):
        georeference(ORIGIN, "EPSG:0")


def test_a_failed_export_leaves_no_file(exported, tmp_path):
    mesh = exported[0]
    (tmp_path / "blocked").write_text("a file where a folder should be")
    files = MeshFiles(
        *(tmp_path / n for n in ("mesh.obj", "mesh.mtl")),
        tmp_path / "blocked" / "mesh.glb",
        *(tmp_path / n for n in ("mesh.ply", "diffuse.png", "normal.png", "georef.json")),
    )
    with pytest.raises(OSError):
        export_mesh(mesh, quadrant_photo(), ORIGIN, "EPSG:2100", files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocked"]


def _validator_prefix() -> Path:
    """The Khronos glTF validator's npm prefix, installed there on first use (outside the repository)."""
    prefix = Path(os.environ.get("FACADE3D_NODE_PREFIX", Path.home() / ".cache" / "facade3d-node"))
    if shutil.which("node") is None:
        pytest.skip("node is not installed: cannot run the Khronos glTF validator")
    if not (prefix / "node_modules" / "gltf-validator" / "package.json").exists():
        if shutil.which("npm") is None:
            pytest.skip("npm is not installed: cannot install the Khronos glTF validator")
        try:
            subprocess.run(
                ["npm", "install", "--prefix", str(prefix), "--no-audit", "--no-fund", GLTF_VALIDATOR],
                check=True,
                capture_output=True,
                timeout=120,
            )
        except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
            pytest.skip(f"could not install {GLTF_VALIDATOR} into {prefix} (no registry?): {exc}")
    return prefix


def test_glb_passes_the_khronos_validator(exported):
    prefix = _validator_prefix()
    _, files, _ = exported
    run = subprocess.run(
        ["node", str(REPO / "tools" / "gltf_validate.mjs"), str(files.glb)],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "FACADE3D_NODE_PREFIX": str(prefix)},
    )
    report = json.loads(run.stdout.splitlines()[-1])
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]
    assert run.returncode == 0
