"""Deviation distances checked against independent implementations on the demo, printed as tables.

Usage: .venv/bin/python benchmarks/deviation.py [--results results]   (after `make demo`)

Per demo facade the model is results/<facade>/cloud_registered.ply (local coordinates, its
local_origin in the PLY comments, checked against registration.json), the survey
results/campaign/<scene>/survey.csv (the facade's points, chosen by
facade3d.deviation.distances.facade_survey_mask) and the true mesh results/campaign/<scene>/mesh_true.ply.
facade3d.deviation.distances is compared with

- nearest survey point (ours: scipy cKDTree): brute force in float64 numpy over every survey point;
- point to mesh (ours: open3d's closest face, then float64 on every face as close): MeshLab's
  "distance from reference mesh" (VCG through pymeshlab; unsigned), and trimesh.triangles.closest_point
  (float64) on every face whose bounding box can hold the closest point (bounded by the nearest of
  the mesh's vertices and 200 000 seeded surface samples), signed by trimesh's normal of the
  closest face (of equally close ones, the one the vertex is most in front of).

The first table gives max |ours - independent| (must stay below 1 mm, with no sign differing;
the exit status is 1 otherwise) and the times; the second the statistics deviation.json gets
with the default settings (model; its wall, i.e. building-class, vertices; the survey-only
baseline), and a "true surface" row (the model's closest points on the true mesh against the
survey): the floor the survey's spacing sets for the nearest-survey-point measure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import trimesh

from facade3d.classes import ETRIMS
from facade3d.crs import LocalOrigin
from facade3d.deviation.distances import distance_to_survey, facade_survey_mask, signed_distance_to_mesh
from facade3d.deviation.evaluation import evaluate_facade
from facade3d.deviation.stats import deviation_stats
from facade3d.exchange import read_ply
from facade3d.survey import read_survey

FACADES = {"historic_front": "historic", "historic_side": "historic", "modern_front": "modern", "modern_side": "modern"}
TOLERANCE_M = 1e-3
CHUNK = 1024
SAMPLES = 200_000
COLUMNS = ("mean_m", "rms_m", "p95_m", "max_m")


def nearest_brute_force(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Distance of each point (n, 3) to its nearest reference point (m, 3), float64, no tree."""
    out = np.empty(len(points))
    for start in range(0, len(points), CHUNK):
        block = points[start : start + CHUNK]
        out[start : start + CHUNK] = np.sqrt(((block[:, None, :] - reference[None, :, :]) ** 2).sum(axis=2).min(axis=1))
    return out


def closest_on_mesh(points: np.ndarray, mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (n,) and closest points (n, 3) on ``mesh``, float64: trimesh's closest point
    on every face whose bounding box can hold it; of equally close faces the one most in front."""
    from scipy.spatial import cKDTree

    triangles = mesh.triangles
    low, high = triangles.min(axis=1), triangles.max(axis=1)
    # Any point on the mesh bounds the closest distance: its vertices and a dense seeded sample.
    surface = np.vstack([mesh.vertices, trimesh.sample.sample_surface(mesh, SAMPLES, seed=0)[0]])
    bound = cKDTree(surface).query(points)[0]
    signed, closest = np.empty(len(points)), np.empty((len(points), 3))
    for start in range(0, len(points), CHUNK):
        block = points[start : start + CHUNK]
        gap = np.maximum(np.maximum(low[None] - block[:, None], block[:, None] - high[None]), 0.0)
        point_id, face_id = np.nonzero(np.sqrt((gap**2).sum(axis=2)) <= bound[start : start + CHUNK, None] + 1e-9)
        candidates = trimesh.triangles.closest_point(triangles[face_id], block[point_id])
        distance = np.linalg.norm(candidates - block[point_id], axis=1)
        side = np.einsum("ij,ij->i", block[point_id] - candidates, mesh.face_normals[face_id])
        best = np.full(len(block), np.inf)
        np.minimum.at(best, point_id, distance)
        tied = distance <= best[point_id] + 1e-9
        order = np.lexsort((-side[tied], point_id[tied]))  # per point, the most-in-front tied face first
        first = np.flatnonzero(tied)[order][np.r_[True, np.diff(point_id[tied][order]) != 0]]
        signed[start + point_id[first]] = np.where(side[first] >= -1e-5, distance[first], -distance[first])
        closest[start + point_id[first]] = candidates[first]
    return signed, closest


def meshlab_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Unsigned distance (n,) to ``mesh`` by MeshLab's "distance from reference mesh" (VCG, float32,
    coordinates centred on the points)."""
    import pymeshlab

    centre = points.mean(axis=0)
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(points - centre)))
    meshes.add_mesh(
        pymeshlab.Mesh(
            vertex_matrix=np.ascontiguousarray(mesh.vertices - centre), face_matrix=np.ascontiguousarray(mesh.faces, dtype=np.int32)
        )
    )
    reach = float(np.linalg.norm(np.ptp(np.vstack([points, mesh.vertices]), axis=0))) + 1.0
    meshes.compute_scalar_by_distance_from_another_mesh_per_vertex(
        measuremesh=0, refmesh=1, signeddist=False, maxdist=pymeshlab.PureValue(reach)
    )
    return meshes.mesh(0).vertex_scalar_array()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    args = parser.parse_args(argv)
    agreement, statistics = [], []
    for facade, scene in FACADES.items():
        model = read_ply(args.results / facade / "cloud_registered.ply")
        recorded = json.loads((args.results / facade / "registration.json").read_text())["local_origin"]
        if model.origin != LocalOrigin(tuple(recorded[k] for k in "ENH")):
            raise SystemExit(f"{facade}: the PLY's local_origin {model.origin} differs from registration.json's {recorded}")
        origin, vertices = model.origin, model.vertices
        wall = model.fields["class"] == ETRIMS.index("building")
        survey_table = read_survey(args.results / "campaign" / scene / "survey.csv")
        survey = survey_table[["E", "N", "H"]].to_numpy()
        survey = survey[facade_survey_mask(vertices, survey, origin, wall=wall)]
        truth = read_ply(args.results / "campaign" / scene / "mesh_true.ply")

        start = time.perf_counter()
        ours_survey = distance_to_survey(vertices, survey, origin)
        ours_mesh = signed_distance_to_mesh(vertices, truth.vertices, truth.triangles, origin)
        ours_time = time.perf_counter() - start
        start = time.perf_counter()
        theirs_survey = nearest_brute_force(vertices, origin.to_local(survey))
        mesh = trimesh.Trimesh(origin.to_local(truth.vertices), truth.triangles, process=False)
        theirs_mesh, on_truth = closest_on_mesh(vertices, mesh)
        their_time = time.perf_counter() - start
        meshlab = meshlab_distance(vertices, mesh)

        sign_differs = (np.sign(ours_mesh) != np.sign(theirs_mesh)) & (np.abs(theirs_mesh) > TOLERANCE_M)
        agreement.append(
            {
                "facade": facade,
                "vertices": len(vertices),
                "survey points": len(survey),
                "mesh triangles": len(truth.triangles),
                "nearest survey: max |Δ| (mm)": 1000 * np.abs(ours_survey - theirs_survey).max(),
                "to mesh vs MeshLab, unsigned: max |Δ| (mm)": 1000 * np.abs(np.abs(ours_mesh) - meshlab).max(),
                "to mesh vs trimesh, signed: max |Δ| (mm)": 1000 * np.abs(ours_mesh - theirs_mesh).max(),
                "signs differing (|d| > 1 mm)": int(sign_differs.sum()),
                "ours (s)": round(ours_time, 3),
                "brute force (s)": round(their_time, 2),
            }
        )
        # The statistics deviation.json gets (default settings), and the measure's floor.
        record = evaluate_facade(vertices, origin, survey_table, truth=(truth.vertices, truth.triangles), wall=wall).record
        floor = {"to_survey": deviation_stats(distance_to_survey(on_truth, survey, origin))}
        for name, stats in (
            ("model", record["model"]),
            ("model, wall only", {k[5:]: v for k, v in record["model"].items() if k.startswith("wall_")}),
            ("baseline", record["baseline"]),
            ("true surface", floor),
        ):
            row = {"facade": facade, "surface": name, **{f"to survey {k[:-2]}": stats["to_survey"][k] for k in COLUMNS}}
            if "to_truth" in stats:
                row.update({f"to truth {k[:-2]}": stats["to_truth"][k] for k in ("signed_mean_m", *COLUMNS)})
            statistics.append(row)
    agreement = pd.DataFrame(agreement)
    print(agreement.to_markdown(index=False, floatfmt=".4f"))
    print()
    print(pd.DataFrame(statistics).to_markdown(index=False, floatfmt=".3f"))
    worst = agreement[[c for c in agreement.columns if "max |Δ|" in c]].to_numpy().max()
    print(f"\nlargest difference {worst:.4f} mm (tolerance {1000 * TOLERANCE_M:g} mm)")
    return 0 if worst < 1000 * TOLERANCE_M and not agreement["signs differing (|d| > 1 mm)"].any() else 1


if __name__ == "__main__":
    sys.exit(main())
