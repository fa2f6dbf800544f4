"""Mesh, textures and exports of one facade (rule mesh)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json

import pandas as pd

from facade3d.cloud import read_cloud_ply
from facade3d.crs import LocalOrigin
from facade3d.exchange import read_rgb, write_json
from facade3d.logs import log_to
from facade3d.mesh import MeshFiles, MeshSettings, TextureSettings, build_mesh, export_mesh

log_to(snakemake.log[0])

options = dict(snakemake.params.options)
texture = TextureSettings(**options.pop("texture"))
settings = MeshSettings(**{**options, "drop_classes": tuple(options["drop_classes"])})
registration = json.loads(open(snakemake.input.registration).read())
elements = pd.read_csv(snakemake.input.elements)
hollow = set(elements.loc[elements["hollow"].astype(bool), "instance"].astype(int))
width, height = snakemake.params.grid
mesh = build_mesh(read_cloud_ply(snakemake.input.cloud), (height, width), hollow, settings)
out = snakemake.output
summary = export_mesh(
    mesh,
    read_rgb(snakemake.input.rectified),
    LocalOrigin(tuple(registration["local_origin"][k] for k in "ENH")),
    registration["crs"],
    MeshFiles(out.obj, out.mtl, out.glb, out.ply, out.diffuse, out.normal, out.georef),
    texture,
)
write_json(out.stats, {"method": settings.method, "hollow_instances": sorted(hollow), **mesh.stats, **summary})
