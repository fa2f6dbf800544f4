"""The mesh stage: the facade surface from the registered cloud, its textures, and the
files Unity, Blender, MeshLab, CloudCompare and web viewers open.

- :mod:`facade3d.mesh.triangulate` the 2.5D grid triangulation (or Poisson), filters, cleaning
- :mod:`facade3d.mesh.texture`     diffuse and normal maps, texture coordinates (glTF vs OBJ/PLY origin)
- :mod:`facade3d.mesh.export`      mesh.obj/.mtl, mesh.glb, mesh.ply, georef.json, written all or nothing
"""

from .export import GLTF_FROM_LOCAL, MeshFiles, export_mesh, georeference
from .texture import TextureSettings, diffuse_texture, normal_map, texture_coordinates, vertex_colours
from .triangulate import FacadeMesh, MeshSettings, build_mesh, distance_to_reference

__all__ = [
    "GLTF_FROM_LOCAL",
    "FacadeMesh",
    "MeshFiles",
    "MeshSettings",
    "TextureSettings",
    "build_mesh",
    "diffuse_texture",
    "distance_to_reference",
    "export_mesh",
    "georeference",
    "normal_map",
    "texture_coordinates",
    "vertex_colours",
]
