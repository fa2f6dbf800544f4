"""The facade mesh as files Unity, Blender, MeshLab, CloudCompare and web viewers open.

- ``mesh.obj`` + ``mesh.mtl``: vertices, texture coordinates (origin bottom-left),
  vertex normals; the material names ``diffuse.png`` (``map_Kd``) and ``normal.png``
  (``map_Bump -bm 1``, which Blender's importers read as a tangent-space normal map of
  strength 1, and ``norm``, the PBR extension's normal map), by paths relative to the MTL.
- ``mesh.glb``: glTF 2.0 binary; POSITION (float32), NORMAL, TANGENT (from the
  texture coordinates, so every viewer bends the normal map the same way),
  TEXCOORD_0 (origin top-left, as glTF defines), uint32 indices; one PBR material
  (baseColorTexture = diffuse, normalTexture = normal map in the OpenGL convention
  glTF expects, metallic 0, roughness 1, double-sided: a facade is an open surface
  seen from both sides); both PNGs embedded.
- ``mesh.ply``: binary little-endian; per vertex x, y, z (float32), normal, colour
  sampled from the diffuse texture, ``scalar_class`` (ETRIMS index), ``scalar_instance``,
  the grid pixel ``scalar_u``/``scalar_v`` (``scalar_*``: CloudCompare keeps them as scalar
  fields; :func:`facade3d.exchange.read_ply` reads them back as ``class``, ``instance``, ``u``,
  ``v``) and ``texture_u``/``texture_v`` (origin bottom-left; MeshLab shows the texture from
  the ``TextureFile`` comment).
- ``georef.json``: CRS, local origin, axes and units of each file.

Axes. OBJ and glTF are read Y-up (glTF by definition, OBJ by the convention of
Blender's, MeshLab's and most viewers' importers), so both hold (X, Y, Z) =
(E, H, -N) minus the local origin (:data:`GLTF_FROM_LOCAL`, a rotation, no mirror):
Blender (importer defaults *Forward = -Z, Up = Y*), MeshLab, Unity and three.js
stand the facade upright, and Blender's scene axes come out as x = E, y = N, z = H.
The PLY keeps the local frame of ``cloud_registered.ply``: x = E, y = N, z = H
(Z up) minus the local origin, so CloudCompare overlays it on the cloud and the
survey. Each file states its axes in its header comments; the georeference is in
the GLB's ``asset.extras`` and ``scenes[0].extras`` too.

:func:`export_mesh` encodes everything first, writes each file to a temporary
beside its target and renames them all only when every one is written: a failure
leaves no finished-looking file and no temporary.
"""

from __future__ import annotations

import io
import logging
import os
from contextlib import ExitStack
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np

from .. import __version__
from ..crs import LocalOrigin, crs_label, geographic_position, parse_crs
from ..exchange import PNG_COMPRESSION, atomic_path, ply_bytes, with_ply_names
from .texture import TextureSettings, diffuse_texture, normal_map, texture_coordinates, vertex_colours
from .triangulate import FacadeMesh

log = logging.getLogger(__name__)

#: glTF and OBJ (X, Y, Z) = GLTF_FROM_LOCAL @ local (E, N, H): X = E, Y = H, Z = -N.
GLTF_FROM_LOCAL = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
LOCAL_AXES = "x = E, y = N, z = H (Z up), metres minus local_origin"
Y_UP_AXES = "X = E, Y = H, Z = -N (Y up, as glTF), metres minus local_origin"
MATERIAL = "facade"


@dataclass(frozen=True)
class MeshFiles:
    """Where :func:`export_mesh` writes; the texture paths are written relative to the OBJ/MTL and PLY."""

    obj: Path
    mtl: Path
    glb: Path
    ply: Path
    diffuse: Path
    normal: Path
    georef: Path

    @classmethod
    def in_directory(cls, directory: str | PathLike[str]) -> MeshFiles:
        """mesh.obj, mesh.mtl, mesh.glb, mesh.ply, diffuse.png, normal.png, georef.json in ``directory``."""
        d = Path(directory)
        return cls(d / "mesh.obj", d / "mesh.mtl", d / "mesh.glb", d / "mesh.ply", d / "diffuse.png", d / "normal.png", d / "georef.json")

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            object.__setattr__(self, name, Path(getattr(self, name)))


def georeference(origin: LocalOrigin, crs: str) -> dict:
    """The georeference record of the exported files (``georef.json``, the GLB extras)."""
    parsed = parse_crs(crs)
    lon, lat = geographic_position(parsed, origin.offset[0], origin.offset[1]) if parsed.is_projected else (None, None)
    return {
        "crs": crs_label(parsed),
        "local_origin": origin.as_dict(),
        "units": "metre",
        "axes": {"obj": Y_UP_AXES, "ply": LOCAL_AXES, "glb": Y_UP_AXES},
        "gltf_from_local": GLTF_FROM_LOCAL.tolist(),
        "to_campaign": "PLY: E = x + E0, N = y + N0, H = z + H0; OBJ and glTF: E = X + E0, N = -Z + N0, H = Y + H0 "
        "(E0, N0, H0 = local_origin)",
        "local_origin_wgs84_lon_lat": None if lon is None else [round(lon, 8), round(lat, 8)],
        "texture_coordinates": {"obj": "origin bottom-left", "ply": "origin bottom-left", "glb": "origin top-left (glTF)"},
        "normal_map": "tangent space, OpenGL convention (+Y up), (n + 1) / 2 * 255",
    }


def export_mesh(
    mesh: FacadeMesh, rectified: np.ndarray, origin: LocalOrigin, crs: str, files: MeshFiles, settings: TextureSettings = TextureSettings()
) -> dict:
    """Write the mesh, its textures and georeference (all or nothing); returns a summary.

    mesh : from :func:`facade3d.mesh.build_mesh` (local metres around ``origin``);
    rectified : (h, w, 3) uint8 rectified photo of the facade (``rectified.png``);
    origin : the registration's local origin; crs : the campaign CRS (``EPSG:2100``, PROJ, WKT).
    """
    from PIL import Image

    if not len(mesh.faces):
        raise ValueError("the mesh has no face to export")
    georef = georeference(origin, crs)
    diffuse = diffuse_texture(rectified, settings.max_size)
    normals_image = normal_map(diffuse, settings.normal_strength, settings.normal_blur_px)
    pngs = {}
    for key, image in (("diffuse", diffuse), ("normal", normals_image)):
        buffer = io.BytesIO()
        Image.fromarray(image).save(buffer, format="PNG", compress_level=PNG_COMPRESSION)
        pngs[key] = buffer.getvalue()
    normals = vertex_normals(mesh.vertices, mesh.faces, mesh.outward)
    st_top = texture_coordinates(mesh.grid_uv, mesh.grid_shape, "top-left")
    st_bottom = texture_coordinates(mesh.grid_uv, mesh.grid_shape, "bottom-left")
    colours = vertex_colours(rectified, mesh.grid_uv, mesh.grid_shape)

    def relative(target: Path, beside: Path) -> str:
        return Path(os.path.relpath(target, beside.parent)).as_posix()

    header = [f"facade3d {__version__} facade mesh", f"crs {georef['crs']}", "local_origin {:.3f} {:.3f} {:.3f}".format(*origin.offset)]
    obj_header = header + [f"axes {Y_UP_AXES}", "Blender: import with Forward = -Z, Up = Y (the defaults); MeshLab: as it opens"]
    contents = {
        files.diffuse: pngs["diffuse"],
        files.normal: pngs["normal"],
        files.mtl: _mtl(relative(files.diffuse, files.mtl), relative(files.normal, files.mtl)),
        files.obj: _obj(
            mesh.vertices @ GLTF_FROM_LOCAL.T,
            mesh.faces,
            st_bottom,
            normals @ GLTF_FROM_LOCAL.T,
            relative(files.mtl, files.obj),
            obj_header,
        ),
        files.ply: _ply(
            mesh, normals, colours, st_bottom, header + [f"axes {LOCAL_AXES}", f"TextureFile {relative(files.diffuse, files.ply)}"]
        ),
        files.glb: _glb(mesh, normals, st_top, _tangents(mesh.vertices, mesh.faces, normals, st_bottom), pngs, georef),
        files.georef: _json(
            {**georef, "files": {k: relative(getattr(files, k), files.georef) for k in ("obj", "mtl", "glb", "ply", "diffuse", "normal")}}
        ),
    }
    if len(contents) != 7:
        raise ValueError(f"two of the mesh files share a path: {files}")
    with ExitStack() as stack:
        for path, data in contents.items():
            temporary = stack.enter_context(atomic_path(path))
            temporary.write_bytes(data)
    summary = {
        "vertices": int(len(mesh.vertices)),
        "faces": int(len(mesh.faces)),
        "texture_size": [int(diffuse.shape[1]), int(diffuse.shape[0])],
        "bytes": {Path(p).name: len(d) for p, d in contents.items()},
    }
    log.info("exported %d vertices, %d faces: %s", summary["vertices"], summary["faces"], ", ".join(str(p) for p in contents))
    return summary


def _json(data: dict) -> bytes:
    import json

    return (json.dumps(data, indent=2, sort_keys=True) + "\n").encode("utf-8")


def _mtl(diffuse: str, normal: str) -> bytes:
    """The MTL of the one material: the rectified photo as colour, the normal map as a normal map.

    MTL has no colour-space option, so the normal map is marked as data by the statements its
    readers take as a normal map: ``map_Bump -bm 1`` is what Blender reads (both the legacy Python
    importer and the C++ one of 3.3+ feed it through a Normal Map node, ``-bm`` setting its
    strength; the legacy one also sets the image to Non-Color, the C++ one leaves the image's
    colour space at Blender's default, which the user switches to Non-Color), ``norm`` is the PBR
    extension's normal map (three.js' MTLLoader, tinyobjloader); Blender ignores ``norm``.
    """
    return "\n".join(
        [
            "# facade3d material: diffuse = rectified photo (sRGB), normal = tangent-space normal map (OpenGL, +Y up)",
            "# normal.png is non-colour data (linear, not sRGB): in Blender set its image node's Color Space to Non-Color",
            f"newmtl {MATERIAL}",
            "Ka 1.000 1.000 1.000",
            "Kd 1.000 1.000 1.000",
            "Ks 0.000 0.000 0.000",
            "Ns 1.0",
            "d 1.0",
            "illum 1",
            f"map_Kd {diffuse}",
            f"norm {normal}",
            f"map_Bump -bm 1 {normal}",
            "",
        ]
    ).encode("utf-8")


def _obj(vertices: np.ndarray, faces: np.ndarray, st: np.ndarray, normals: np.ndarray, mtl: str, header: list[str]) -> bytes:
    """OBJ text: the header as comments, the material library, then v, vt, vn and f blocks (one index triple per corner)."""

    def rows(template: str, array: np.ndarray) -> str:  # one formatting call per block (np.savetxt is 20x slower)
        return (template * len(array)) % tuple(array.ravel().tolist())

    one = faces + 1
    return "".join(
        [
            "".join(f"# {line}\n" for line in header),
            f"mtllib {mtl}\no facade\n",
            rows("v %.6f %.6f %.6f\n", vertices),
            rows("vt %.7f %.7f\n", st),
            rows("vn %.5f %.5f %.5f\n", normals),
            f"usemtl {MATERIAL}\n",
            rows("f %d/%d/%d %d/%d/%d %d/%d/%d\n", np.repeat(one, 3, axis=1)),
        ]
    ).encode("utf-8")


def _ply(mesh: FacadeMesh, normals: np.ndarray, colours: np.ndarray, st: np.ndarray, comments: list[str]) -> bytes:
    from plyfile import PlyData, PlyElement

    fields = [
        ("x", "f4"),
        ("y", "f4"),
        ("z", "f4"),
        ("nx", "f4"),
        ("ny", "f4"),
        ("nz", "f4"),
        ("red", "u1"),
        ("green", "u1"),
        ("blue", "u1"),
        ("class", "u1"),
        ("instance", "i4"),
        ("texture_u", "f4"),
        ("texture_v", "f4"),
        ("u", "f4"),
        ("v", "f4"),
    ]
    vertex = np.empty(len(mesh.vertices), dtype=[(name, "<" + kind) for name, kind in fields])
    vertex["x"], vertex["y"], vertex["z"] = mesh.vertices.T
    vertex["nx"], vertex["ny"], vertex["nz"] = normals.T
    vertex["red"], vertex["green"], vertex["blue"] = colours.T
    vertex["class"], vertex["instance"] = mesh.vertex_class, mesh.vertex_instance
    vertex["texture_u"], vertex["texture_v"] = st.T
    vertex["u"], vertex["v"] = np.asarray(mesh.grid_uv, dtype=np.float64).T
    face = np.empty(len(mesh.faces), dtype=[("vertex_indices", "<i4", (3,))])
    face["vertex_indices"] = mesh.faces
    data = PlyData(
        [
            PlyElement.describe(with_ply_names(vertex), "vertex"),
            PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}, val_types={"vertex_indices": "i4"}),
        ],
        text=False,
        byte_order="<",
        comments=comments
        + [
            "scalar_class: ETRIMS index (facade3d.classes.ETRIMS); scalar_instance: elements.csv instance, 0 = none; "
            "scalar_u, scalar_v: grid pixel"
        ],
    )
    return ply_bytes(data)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """Unit normal (n, 3) of each vertex: the unit normals of its faces weighted by their angle at
    the vertex (Thürrner and Wüthrich 1998, as trimesh computes them), ``outward`` (3,) where no
    face gives one. Faces without area, or with an angle below 1e-8 rad, do not count."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    face_normals = _unit(np.cross(b - a, c - a))
    u, v, w = _unit(b - a), _unit(c - a), _unit(c - b)
    angles = np.zeros((len(faces), 3))
    angles[:, 0] = np.arccos(np.clip(np.einsum("ij,ij->i", u, v), -1, 1))
    angles[:, 1] = np.arccos(np.clip(np.einsum("ij,ij->i", -u, w), -1, 1))
    angles[:, 2] = np.pi - angles[:, 0] - angles[:, 1]
    angles[(angles < 1e-8).any(axis=1)] = 0.0
    summed = np.zeros_like(vertices)
    np.add.at(summed, faces.ravel(), (angles[:, :, None] * face_normals[:, None, :]).reshape(-1, 3))
    length = np.linalg.norm(summed, axis=1)
    summed[length < 1e-12] = outward
    return summed / np.linalg.norm(summed, axis=1, keepdims=True)


def _tangents(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, st_up: np.ndarray) -> np.ndarray:
    """glTF tangents (n, 4): xyz along increasing s, orthogonal to the vertex normal, w = +-1 so that
    cross(normal, xyz) * w runs along increasing t of ``st_up`` (texture up: the normal map's +Y).

    Per face from the texture-coordinate derivatives, area-weighted onto the vertices; a vertex whose
    faces carry no texture gradient (degenerate mapping) gets any tangent orthogonal to its normal.
    """
    p0, p1, p2 = (vertices[faces[:, k]] for k in range(3))
    q0, q1, q2 = (st_up[faces[:, k]] for k in range(3))
    e1, e2, d1, d2 = p1 - p0, p2 - p0, q1 - q0, q2 - q0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    sign = np.sign(det)[:, None]
    along_s = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * sign  # = det * dP/ds, made to point along +s
    along_t = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * sign
    area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1, keepdims=True)
    tangent, bitangent = np.zeros_like(vertices), np.zeros_like(vertices)
    for k in range(3):
        np.add.at(tangent, faces[:, k], _unit(along_s) * area)
        np.add.at(bitangent, faces[:, k], _unit(along_t) * area)
    tangent -= normals * np.einsum("ij,ij->i", tangent, normals)[:, None]
    weak = np.linalg.norm(tangent, axis=1) < 1e-9
    helper = np.where(np.abs(normals[weak, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    tangent[weak] = np.cross(normals[weak], helper)
    tangent = _unit(tangent)
    w = np.where(np.einsum("ij,ij->i", np.cross(normals, tangent), bitangent) < 0, -1.0, 1.0)
    return np.column_stack([tangent, w])


def _unit(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.divide(vectors, length, out=np.zeros_like(vectors), where=length > 0)


def _glb(mesh: FacadeMesh, normals: np.ndarray, st: np.ndarray, tangents: np.ndarray, pngs: dict[str, bytes], georef: dict) -> bytes:
    import pygltflib as g

    positions = (mesh.vertices @ GLTF_FROM_LOCAL.T).astype(np.float32)
    gltf_normals = _unit(normals @ GLTF_FROM_LOCAL.T).astype(np.float32)
    gltf_tangents = np.column_stack([_unit(tangents[:, :3] @ GLTF_FROM_LOCAL.T), tangents[:, 3]]).astype(np.float32)
    blob, views, accessors = bytearray(), [], []

    def view(data: bytes, target: int | None) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(data)
        return len(views) - 1

    def accessor(array: np.ndarray, kind: str, target: int, component: int, bounds: bool = False) -> int:
        index = view(array.tobytes(), target)
        extra = {"min": array.min(axis=0).tolist(), "max": array.max(axis=0).tolist()} if bounds else {}
        accessors.append(g.Accessor(bufferView=index, componentType=component, count=len(array), type=kind, **extra))
        return len(accessors) - 1

    indices = accessor(mesh.faces.astype(np.uint32).reshape(-1), g.SCALAR, g.ELEMENT_ARRAY_BUFFER, g.UNSIGNED_INT)
    position = accessor(positions, g.VEC3, g.ARRAY_BUFFER, g.FLOAT, bounds=True)
    normal = accessor(gltf_normals, g.VEC3, g.ARRAY_BUFFER, g.FLOAT)
    tangent = accessor(gltf_tangents, g.VEC4, g.ARRAY_BUFFER, g.FLOAT)
    texcoord = accessor(st.astype(np.float32), g.VEC2, g.ARRAY_BUFFER, g.FLOAT)
    images = [g.Image(bufferView=view(pngs[k], None), mimeType="image/png", name=k) for k in ("diffuse", "normal")]
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator=f"facade3d {__version__}", extras=georef),
        scene=0,
        scenes=[g.Scene(nodes=[0], name="facade", extras=georef)],
        nodes=[g.Node(mesh=0, name="facade")],
        meshes=[
            g.Mesh(
                name="facade",
                primitives=[
                    g.Primitive(
                        attributes=g.Attributes(POSITION=position, NORMAL=normal, TANGENT=tangent, TEXCOORD_0=texcoord),
                        indices=indices,
                        material=0,
                        mode=g.TRIANGLES,
                    )
                ],
            )
        ],
        materials=[
            g.Material(
                name=MATERIAL,
                doubleSided=True,
                pbrMetallicRoughness=g.PbrMetallicRoughness(
                    baseColorTexture=g.TextureInfo(index=0), metallicFactor=0.0, roughnessFactor=1.0
                ),
                normalTexture=g.NormalMaterialTexture(index=1),
            )
        ],
        samplers=[g.Sampler(magFilter=g.LINEAR, minFilter=g.LINEAR_MIPMAP_LINEAR, wrapS=g.CLAMP_TO_EDGE, wrapT=g.CLAMP_TO_EDGE)],
        textures=[g.Texture(sampler=0, source=0), g.Texture(sampler=0, source=1)],
        images=images,
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    gltf.set_binary_blob(bytes(blob))
    return b"".join(gltf.save_to_bytes())
