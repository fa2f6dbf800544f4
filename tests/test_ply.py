"""PLY files: the packed writer against plyfile's own, and the reader's triangles and refusals."""

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from facade3d.errors import InputError
from facade3d.exchange import ply_bytes, read_ply, read_plydata, write_ply

RNG = np.random.default_rng(5)


def mesh_data(byte_order="<", len_types=None, val_types=None):
    """Vertices of several types and faces with a class, as the project's writers describe them."""
    vertex = np.empty(7, dtype=[("x", "f8"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("scalar_instance", "i4")])
    for name in vertex.dtype.names:
        vertex[name] = RNG.uniform(-1e6, 1e6, 7).astype(vertex.dtype[name]) if vertex.dtype[name].kind == "f" else RNG.integers(0, 200, 7)
    face = np.empty(5, dtype=[("vertex_indices", "i4", (3,)), ("class", "u1")])
    face["vertex_indices"] = RNG.integers(0, 7, (5, 3))
    face["class"] = RNG.integers(0, 9, 5)
    extra = {} if len_types is None else {"len_types": len_types, "val_types": val_types}
    elements = [PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face", **extra)]
    return PlyData(elements, text=False, byte_order=byte_order, comments=["crs EPSG:2100", "local_origin 1.000 2.000 3.000"])


@pytest.mark.parametrize("byte_order", ["<", ">", "="])
@pytest.mark.parametrize("types", [(None, None), ({"vertex_indices": "u4"}, {"vertex_indices": "i8"})])
def test_packed_ply_is_plyfiles_own_byte_for_byte(tmp_path, byte_order, types):
    data = mesh_data(byte_order, *types)
    data.write(str(tmp_path / "plyfile.ply"))
    assert ply_bytes(data) == (tmp_path / "plyfile.ply").read_bytes()
    vertices_only = PlyData([data["vertex"]], text=False, byte_order=byte_order)
    vertices_only.write(str(tmp_path / "vertices.ply"))
    assert ply_bytes(vertices_only) == (tmp_path / "vertices.ply").read_bytes()


def test_written_ply_reads_back_with_its_triangles_and_comments(tmp_path):
    data = mesh_data()
    write_ply(tmp_path / "m.ply", data)
    model = read_ply(tmp_path / "m.ply")
    np.testing.assert_array_equal(model.triangles, data["face"].data["vertex_indices"])
    assert model.triangles.dtype == np.int64 and model.crs == "EPSG:2100" and model.origin.offset == (1.0, 2.0, 3.0)
    np.testing.assert_array_equal(model.vertices[:, 0], data["vertex"].data["x"])
    np.testing.assert_array_equal(model.fields["instance"], data["vertex"].data["scalar_instance"])
    assert [p.name for p in tmp_path.iterdir()] == ["m.ply"]


def test_text_ply_triangles_read_as_binary_ones(tmp_path):
    data = mesh_data()
    PlyData(data.elements, text=True, comments=data.comments).write(str(tmp_path / "text.ply"))
    write_ply(tmp_path / "binary.ply", data)
    np.testing.assert_array_equal(read_ply(tmp_path / "text.ply").triangles, read_ply(tmp_path / "binary.ply").triangles)


def quads(tmp_path, text):
    face = np.empty(3, dtype=[("vertex_indices", "O")])
    face["vertex_indices"] = [np.array([0, 1, 2]), np.array([0, 1, 2, 3]), np.array([1, 2, 3])]
    vertex = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")], text=text).write(str(tmp_path / "quads.ply"))
    return tmp_path / "quads.ply"


def test_faces_that_are_not_all_triangles_are_refused_naming_the_file(tmp_path):
    with pytest.raises(InputError, match=r"quads\.ply: faces are not all triangles \(face index 1 is not\)$"):
        read_plydata(quads(tmp_path, text=False))
    with pytest.raises(InputError, match=r"quads\.ply: faces are not all triangles$"):
        read_ply(quads(tmp_path, text=True))


def test_a_truncated_ply_is_not_readable(tmp_path):
    body = ply_bytes(mesh_data())
    (tmp_path / "cut.ply").write_bytes(body[:-10])
    with pytest.raises(InputError, match=r"cut\.ply: not a readable PLY"):
        read_ply(tmp_path / "cut.ply")


def test_only_binary_plys_with_fixed_length_lists_are_packed(tmp_path):
    with pytest.raises(ValueError, match="binary PLY only"):
        ply_bytes(PlyData(mesh_data().elements, text=True))
    with pytest.raises(ValueError, match=r"list property face\.vertex_indices must be a fixed-length subarray field"):
        ply_bytes(PlyData.read(str(quads(tmp_path, text=False))))


@pytest.mark.parametrize("text", [False, True])
def test_faces_listed_as_vertex_index_are_read_too_and_faces_without_a_list_are_refused(tmp_path, text):
    vertex = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    for name, refused in (("vertex_index", False), ("corners", True)):
        face = np.empty(2, dtype=[(name, "i4", (3,))])
        face[name] = [[0, 1, 2], [1, 2, 3]]
        ply = PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")], text=text)
        ply.write(str(tmp_path / "m.ply"))
        if refused:
            with pytest.raises(
                InputError, match=r"m\.ply: faces have no list of vertex indices \(a property named vertex_indices or vertex_index\)$"
            ):
                read_ply(tmp_path / "m.ply")
        else:
            assert read_ply(tmp_path / "m.ply").triangles.tolist() == [[0, 1, 2], [1, 2, 3]]


def test_faces_with_another_list_beside_their_indices_are_read(tmp_path):
    # MeshLab writes per-face texture coordinates as a second list: plyfile then reads the faces row by row
    vertex = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    face = np.empty(2, dtype=[("vertex_indices", "i4", (3,)), ("texcoord", "f4", (6,))])
    face["vertex_indices"], face["texcoord"] = [[0, 1, 2], [1, 2, 3]], 0.5
    PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")]).write(str(tmp_path / "m.ply"))
    assert read_ply(tmp_path / "m.ply").triangles.tolist() == [[0, 1, 2], [1, 2, 3]]
