"""Mesh stage on the demo: size, accuracy and time of the Delaunay and Poisson meshes per facade, printed as a table.

Usage: .venv/bin/python benchmarks/mesh.py [--results results] [--repeat 3] [--poisson-depth 8]

For every ``results/<facade>/cloud_registered.ply`` (after ``make demo``): the
vertices and faces of each method's mesh, the mean and 95th-percentile distance
of its vertices and 20 000 surface samples to the true mesh
(``results/campaign/<scene>/mesh_true.ply``, moved by the registration's local
origin), and the median time of ``--repeat`` runs of the triangulation and of the
export (OBJ/MTL, GLB, PLY, PNGs, georef.json into a temporary folder).

Hollow openings: the ``hollow`` column of ``elements.csv`` when it has one; otherwise
the openings deeper than 2 m (``protrusion_m > 2.0``) in the oracle comparison's
``compare/ground_truth/elements.csv`` when it exists (the network's depth does not see
the hollow windows' 4 m), else in ``elements.csv``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from plyfile import PlyData
from tabulate import tabulate

from facade3d.cloud import read_cloud_ply
from facade3d.crs import LocalOrigin
from facade3d.exchange import read_rgb
from facade3d.mesh import MeshFiles, MeshSettings, build_mesh, distance_to_reference, export_mesh

HOLLOW_DEPTH_M = 2.0


def hollow_instances(facade_dir: Path) -> set[int]:
    table = pd.read_csv(facade_dir / "elements.csv")
    if "hollow" in table:
        return set(table.loc[table["hollow"].astype(bool), "instance"].astype(int))
    oracle = facade_dir / "compare" / "ground_truth" / "elements.csv"
    if oracle.exists():
        table = pd.read_csv(oracle)
    return set(table.loc[table["protrusion_m"] > HOLLOW_DEPTH_M, "instance"].astype(int))


def true_mesh(results: Path, facade: str, origin: LocalOrigin) -> tuple[np.ndarray, np.ndarray] | None:
    for scene in sorted(p for p in (results / "campaign").glob("*") if p.is_dir()):
        if facade.startswith(scene.name + "_") and (scene / "mesh_true.ply").exists():
            ply = PlyData.read(str(scene / "mesh_true.ply"))
            vertices = origin.to_local(np.column_stack([ply["vertex"][k] for k in "xyz"]))
            return vertices, np.vstack(ply["face"]["vertex_indices"])
    return None


def timed(repeat: int, run):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = run()
        times.append(time.perf_counter() - start)
    return result, statistics.median(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--poisson-depth", type=int, default=MeshSettings.poisson_depth)
    args = parser.parse_args(argv)
    facades = sorted(p.parent for p in args.results.glob("*/cloud_registered.ply"))
    if not facades:
        print(f"no {args.results}/*/cloud_registered.ply: run `make demo` first", file=sys.stderr)
        return 1
    rows = []
    for facade_dir in facades:
        record = json.loads((facade_dir / "registration.json").read_text())
        origin = LocalOrigin(tuple(record["local_origin"][k] for k in "ENH"))
        cloud = read_cloud_ply(facade_dir / "cloud_registered.ply")
        rectified = read_rgb(facade_dir / "rectified.png")
        grid_shape = np.load(facade_dir / "depth.npy", mmap_mode="r").shape
        hollow = hollow_instances(facade_dir)
        truth = true_mesh(args.results, facade_dir.name, origin)
        for method in ("delaunay", "poisson"):
            settings = MeshSettings(method=method, poisson_depth=args.poisson_depth)
            mesh, mesh_time = timed(args.repeat, lambda: build_mesh(cloud, grid_shape, hollow, settings))
            with tempfile.TemporaryDirectory() as folder:
                _, export_time = timed(
                    args.repeat, lambda: export_mesh(mesh, rectified, origin, record["crs"], MeshFiles.in_directory(folder))
                )
            distance = distance_to_reference(mesh, *truth) if truth else np.full(1, np.nan)
            rows.append(
                {
                    "facade": facade_dir.name,
                    "method": method if method == "delaunay" else f"poisson (depth {args.poisson_depth})",
                    "hollow": ",".join(map(str, sorted(hollow))) or "-",
                    "vertices": len(mesh.vertices),
                    "faces": len(mesh.faces),
                    "area (m²)": round(mesh.area_m2, 1),
                    "mean to true (m)": round(float(distance.mean()), 3),
                    "p95 to true (m)": round(float(np.percentile(distance, 95)), 3),
                    "mesh (s)": round(mesh_time, 2),
                    "export (s)": round(export_time, 2),
                }
            )
    print(tabulate(rows, headers="keys", tablefmt="github"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
