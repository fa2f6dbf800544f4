"""Generalization: the workflow on façades it was never tuned on (the v2 generator recipe, unseen seeds).

Usage (network mode reuses the models `make demo` trained):

    .venv/bin/python benchmarks/generalization.py --seeds 7001 7002 [--modes oracle network] [--size 2048 1536]
        [--facades 6] [--method resection|similarity] [--survey full|no-back-points|wall-only] [--depth-weights PATH]
        [--segmentation-weights PATH] [--keep DIR]

For each seed a copy of the workflow renders the campaign of
``resources/generalization_campaign.v2.yaml`` (``--facades`` façades drawn from the seed) and
runs every façade to its deviation report and Table 1, in oracle mode (exact depth and
labels) and network mode (the demo's trained networks). ``--survey`` leaves out what a
lighter survey would not have (openings' back faces; their outlines too). Printed per façade and in total:
openings found / spurious / measured from the reveal (:mod:`facade3d.reveal`), protrusion error per class (and the depth source's own, before the
survey's back faces take precedence), the model's distance to the true surface (mean and p95;
all vertices, and those on the true wall by the exact labels), the share of the true visible
wall and opening surfaces within 5 cm of the model, converged, the check points' RMSE, and how far the
wall's surveyed outline projected by the resected camera falls from the true corners (px: the
corners a row without them gets); then the matched openings' errors by bins of their true
protrusion (bias and MAE) and each class's correlation of estimate with truth, and how far the
estimates tell openings apart (beside one constant depth, and the best one depth per façade).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from campaign import REPO, run_snakemake  # noqa: E402

RECIPE = "resources/generalization_campaign.v2.yaml"
#: Seeds that configure training (config seed, the training set's) are not measured on.
TRAINING_SEEDS = {2100}
WITHIN_M = 0.05
#: True surfaces seen further than this from their normal cover under a pixel per reveal; they are not counted.
GRAZING_DEG = 75.0


#: Bins of the true protrusion (m) the openings' errors are summarised in.
DEPTH_BINS = (-1.0, 0.2, 0.4, 0.6, 0.9, 3.0)


#: What the surveyor measured besides the wall grid, corners and control points (recipe keys).
SURVEYS = {
    "full": {},
    "no-back-points": {"survey_back_points": False},
    "wall-only": {"survey_back_points": False, "survey_outlines": False, "gcp_at_openings": False},
}


def prepare(
    root: Path,
    seed: int,
    size: tuple[int, int],
    facades: int,
    mode: str,
    method: str,
    survey: str = "full",
    depth_weights: str | None = None,
    segmentation_weights: str | None = None,
) -> list[str]:
    """A copy of the workflow in ``root`` configured for the seed's campaign (network mode: with
    ``depth_weights`` and ``segmentation_weights``, else the configured ones); returns the façade ids."""
    from facade3d.synth.campaign import CampaignSettings, load_recipe, sample_sheet

    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, root / name)
    generator = yaml.safe_load((root / RECIPE).read_text())
    generator["draw"]["facades"] = facades
    generator.update(SURVEYS[survey])
    (root / RECIPE).write_text(yaml.safe_dump(generator, sort_keys=False))
    if mode == "network":
        weights = depth_weights or yaml.safe_load((REPO / "config" / "config.yaml").read_text())["depth"]["weights"]
        if weights.startswith("results/") and not (REPO / weights).is_file():
            raise SystemExit(f"{REPO / weights} is missing: run `make demo` first (network mode reuses the models it trained)")
        for made in ("results/models", "results/training"):
            if (REPO / made).exists():
                shutil.copytree(REPO / made, root / made, copy_function=shutil.copy2)
    recipe = load_recipe(root / RECIPE, seed, size)
    sheet = sample_sheet(recipe, "results/campaign", CampaignSettings(width=size[0], height=size[1], seed=seed))
    sheet.to_csv(root / "config" / "bench.tsv", sep="\t", index=False)
    config = {
        "samples": "config/bench.tsv",
        "seed": seed,
        "synthetic_campaign": {"enabled": True, "recipe": RECIPE, "width": size[0], "height": size[1]},
        "ground_truth": "results/campaign/ground_truth.csv",
        "table1": {"compare_sources": []},
        "registration": {"method": method},
    }
    if mode == "oracle":
        config.update(depth={"source": "ground_truth"}, segmentation={"source": "ground_truth"}, training_set={"enabled": False})
    else:
        config.update({stage: {"weights": w} for stage, w in (("depth", depth_weights), ("segmentation", segmentation_weights)) if w})
    (root / "config" / "bench.yaml").write_text(yaml.safe_dump(config))
    return list(sheet["facade"])


def true_surface_within(root: Path, facade: str, within_m: float = WITHIN_M, samples: int = 40000) -> dict:
    """Share of the true visible wall and opening surfaces of a façade within ``within_m`` of its model.

    Visible: in the photo, not occluded, and seen within ``GRAZING_DEG`` of the surface's normal.
    """
    import open3d as o3d

    from facade3d.camera import PinholeCamera
    from facade3d.classes import ETRIMS
    from facade3d.exchange import read_ply

    scene_name = facade.rsplit("_", 1)[0]
    campaign = root / "results" / "campaign" / scene_name
    scene = json.loads((campaign / "scene.json").read_text())
    scene_origin = np.array([scene["local_origin"][k] for k in "ENH"])
    wall = scene["walls"]["front"]
    true = read_ply(campaign / "mesh_true.ply")
    vertices = true.vertices - scene_origin
    faces = true.triangles
    classes = _face_classes(campaign / "mesh_true.ply")
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    centroid = (a + b + c) / 3
    rel = centroid - np.array(wall["origin_local"])
    s, t, d = rel @ np.array(wall["axis"]), rel[:, 2], rel @ np.array(wall["normal"])
    wanted = np.isin(classes, [ETRIMS.index(n) for n in ("building", "window", "door")])
    on_facade = wanted & (s >= 0) & (s <= wall["width_m"]) & (t >= 0) & (t <= wall["height_m"]) & (d >= -2.0) & (d <= 0.3)
    normals = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(normals, axis=1) * on_facade
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    rng = np.random.default_rng(0)
    chosen = rng.choice(len(faces), samples, p=area / area.sum())
    u, v = rng.random(samples), rng.random(samples)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    points = a[chosen] + u[:, None] * (b[chosen] - a[chosen]) + v[:, None] * (c[chosen] - a[chosen])
    camera = PinholeCamera.from_dict(json.loads((campaign / "photo_camera.json").read_text())["camera"])
    truth_scene = o3d.t.geometry.RaycastingScene()
    truth_scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    direction = points - camera.center
    distance = np.linalg.norm(direction, axis=1)
    rays = np.hstack([np.tile(camera.center, (samples, 1)), direction / distance[:, None]]).astype(np.float32)
    hit = truth_scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
    pixels, depth = camera.project(points)
    in_photo = (depth > 0) & (pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.height)
    facing = np.abs(np.einsum("ij,ij->i", direction / distance[:, None], normals[chosen])) >= np.cos(np.radians(GRAZING_DEG))
    visible = in_photo & facing & (hit >= distance - 0.01)
    model = read_ply(root / "results" / facade / "mesh.ply")
    model_origin = np.asarray(model.origin.offset)
    model_scene = o3d.t.geometry.RaycastingScene()
    model_scene.add_triangles(
        o3d.core.Tensor((model.vertices + model_origin - scene_origin).astype(np.float32)),
        o3d.core.Tensor(model.triangles.astype(np.uint32)),
    )
    gap = model_scene.compute_distance(o3d.core.Tensor(points[visible].astype(np.float32))).numpy()
    kind = classes[chosen][visible]
    is_wall = kind == ETRIMS.index("building")
    return {
        "wall_within": float((gap[is_wall] <= within_m).mean()) if is_wall.any() else float("nan"),
        "openings_within": float((gap[~is_wall] <= within_m).mean()) if (~is_wall).any() else float("nan"),
    }


def model_to_truth(root: Path, facade: str, photo: str) -> dict:
    """Distance of the model's vertices to the true surface: all of them, and those whose pixel the
    exact labels call wall (so a wall the segmentation missed still counts, and an opening it took
    for wall does not: that error lives inside the opening)."""
    import open3d as o3d
    from PIL import Image

    from facade3d.classes import ETRIMS
    from facade3d.exchange import read_ply
    from facade3d.grid import FacadeGrid
    from facade3d.samples import oracle_labels_path

    results = root / "results" / facade
    model = read_ply(results / "mesh.ply")
    truth = read_ply(root / photo.rsplit("/", 1)[0] / "mesh_true.ply")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor((truth.vertices - model.origin.offset).astype(np.float32)), o3d.core.Tensor(truth.triangles.astype(np.uint32))
    )
    gap = scene.compute_distance(o3d.core.Tensor(model.vertices.astype(np.float32))).numpy()
    grid = FacadeGrid.load(results / "rectify.json", results / "depth.json")
    labels = grid.resample(np.array(Image.open(root / oracle_labels_path(photo))), fill=0).astype(np.uint8)
    wall = labels[model.fields["v"].astype(int), model.fields["u"].astype(int)] == ETRIMS.index("building")
    return {
        "wall_mean_m": float(gap[wall].mean()),
        "wall_p95_m": float(np.percentile(gap[wall], 95)),
        "all_mean_m": float(gap.mean()),
        "all_p95_m": float(np.percentile(gap, 95)),
    }


def _face_classes(path: Path) -> np.ndarray:
    from plyfile import PlyData

    return np.asarray(PlyData.read(str(path))["face"]["class"])


def measure(root: Path, facades: list[str]) -> pd.DataFrame:
    """One row per façade of a finished run."""
    table1 = pd.read_csv(root / "results" / "table1.csv")
    photos = pd.read_csv(root / "config" / "bench.tsv", sep="\t").set_index("facade")["image"]
    rows = []
    for facade in facades:
        registration = json.loads((root / "results" / facade / "registration.json").read_text())
        elements = pd.read_csv(root / "results" / facade / "elements.csv")
        mine = table1[(table1["facade"] == facade) & table1["status"].isin(["matched", "not found"])]
        matched = mine[mine["status"] == "matched"]
        used = set(table1.loc[table1["facade"] == facade, "estimate_element"].dropna())
        spurious = int((~elements["element"].isin(used)).sum())
        coverage = true_surface_within(root, facade)
        distances = model_to_truth(root, facade, photos[facade])
        check = registration.get("check_accuracy", {})
        resection = root / "results" / facade / "resection.json"
        outline = json.loads(resection.read_text()).get("wall_outline", {}) if resection.is_file() else {}
        rows.append(
            {
                "facade": facade,
                "openings": len(mine),
                "found": len(matched),
                "spurious": spurious,
                "from_reveal": int((matched.get("estimate_source", pd.Series(dtype=str)) == "reveal").sum()),
                "window_mae_m": matched.loc[matched["class"] == "window", "abs_error_m"].mean(),
                "door_mae_m": matched.loc[matched["class"] == "door", "abs_error_m"].mean(),
                "worst_m": matched["abs_error_m"].max(),
                "depth_window_mae_m": _depth_error(matched, elements, "window"),
                "depth_door_mae_m": _depth_error(matched, elements, "door"),
                **distances,
                "wall_within_5cm": coverage["wall_within"],
                "openings_within_5cm": coverage["openings_within"],
                "converged": bool(registration["converged"]),
                "check_rmse_m": check.get("rms_3d_m"),
                "survey_corner_px": max(outline["given_corners_off_px"]) if "given_corners_off_px" in outline else np.nan,
                "unused_gcps_named": len(registration.get("unused_control_points", [])),
            }
        )
    return pd.DataFrame(rows)


def matched_openings(root: Path) -> pd.DataFrame:
    """The openings of a finished run that Table 1 matched, with the estimate's signed error."""
    table1 = pd.read_csv(root / "results" / "table1.csv")
    matched = table1[table1["status"] == "matched"]
    return matched.assign(error_m=matched["estimate_m"] - matched["truth_m"])


def by_true_depth(matched: pd.DataFrame) -> pd.DataFrame:
    """Per mode, class and bin of the true protrusion: openings, mean truth and estimate, the mean
    signed error (bias), MAE, and the class's correlation of estimate with truth."""
    binned = matched.assign(true_depth_m=pd.cut(matched["truth_m"], DEPTH_BINS))
    table = binned.groupby(["mode", "class", "true_depth_m"], observed=True).agg(
        openings=("error_m", "size"),
        truth_m=("truth_m", "mean"),
        estimate_m=("estimate_m", "mean"),
        bias_m=("error_m", "mean"),
        mae_m=("abs_error_m", "mean"),
    )
    correlation = matched.groupby(["mode", "class"]).apply(lambda g: g["estimate_m"].corr(g["truth_m"]), include_groups=False)
    return table.join(correlation.rename("class_correlation"), on=["mode", "class"]).reset_index()


def discrimination(matched: pd.DataFrame) -> pd.DataFrame:
    """Per mode and class, how far the estimates tell openings apart: their MAE beside that of one
    constant (the median estimate) for every opening and that of the best one depth per façade (its
    openings' true median), and the median over façades of the slope of estimate on truth."""
    rows = []
    for (mode, cls), group in matched.groupby(["mode", "class"]):
        per_facade = group.groupby(["seed", "facade"])
        slopes = [np.polyfit(g["truth_m"], g["estimate_m"], 1)[0] for _, g in per_facade if len(g) >= 3 and g["truth_m"].std() > 0.05]
        rows.append(
            {
                "mode": mode,
                "class": cls,
                "openings": len(group),
                "mae_m": group["abs_error_m"].mean(),
                "constant_mae_m": (group["truth_m"] - group["estimate_m"].median()).abs().mean(),
                "one_per_facade_mae_m": (group["truth_m"] - per_facade["truth_m"].transform("median")).abs().mean(),
                "facades_with_slope": len(slopes),
                "median_slope": float(np.median(slopes)) if slopes else float("nan"),
            }
        )
    return pd.DataFrame(rows)


def _depth_error(matched: pd.DataFrame, elements: pd.DataFrame, cls: str) -> float:
    """Mean absolute error of the depth source's own protrusions (before the survey's back faces took precedence)."""
    mine = matched[matched["class"] == cls].merge(
        elements[["element", "depth_protrusion_m"]], left_on="estimate_element", right_on="element"
    )
    return float((mine["depth_protrusion_m"] - mine["truth_m"]).abs().mean()) if len(mine) else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", required=True)
    parser.add_argument("--modes", nargs="+", default=["oracle", "network"], choices=["oracle", "network"])
    parser.add_argument("--size", type=int, nargs=2, default=[2048, 1536])
    parser.add_argument("--facades", type=int, default=6)
    parser.add_argument("--method", default="resection", choices=["resection", "similarity"])
    parser.add_argument(
        "--survey", default="full", choices=list(SURVEYS), help="what the survey measured besides the wall (default: everything)"
    )
    parser.add_argument("--depth-weights", help="network mode's depth checkpoint, relative to the checkout (default: the configured one)")
    parser.add_argument("--segmentation-weights", help="network mode's segmentation checkpoint (default: the configured one)")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--keep", type=Path, help="keep each run's folder under this directory")
    args = parser.parse_args()
    if TRAINING_SEEDS & set(args.seeds):
        raise SystemExit(f"seeds {sorted(TRAINING_SEEDS & set(args.seeds))} configure the training: choose unseen seeds")
    tables, openings = [], []
    for mode in args.modes:
        for seed in args.seeds:
            base = Path(tempfile.mkdtemp(prefix=f"facade3d-gen-{mode}-{seed}-"))
            facades = prepare(
                base, seed, tuple(args.size), args.facades, mode, args.method, args.survey, args.depth_weights, args.segmentation_weights
            )
            targets = [f"results/{f}/deviation.json" for f in facades] + ["results/table1.csv"]
            seconds, _, _ = run_snakemake(
                base,
                ["--cores", str(args.cores), "--rerun-triggers", "mtime", "--configfile", "config/bench.yaml", "--keep-going", *targets],
            )
            table = measure(base, facades).assign(mode=mode, seed=seed)
            tables.append(table)
            openings.append(matched_openings(base).assign(mode=mode, seed=seed))
            print(f"{mode} seed {seed}: {len(facades)} façades in {seconds:.0f} s", flush=True)
            if args.keep:
                shutil.copytree(base, args.keep / base.name, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".snakemake"))
            shutil.rmtree(base)
    results = pd.concat(tables, ignore_index=True)
    columns = [
        "mode",
        "seed",
        "facade",
        "openings",
        "found",
        "spurious",
        "from_reveal",
        "window_mae_m",
        "door_mae_m",
        "worst_m",
        "depth_window_mae_m",
        "depth_door_mae_m",
        "wall_mean_m",
        "wall_p95_m",
        "all_mean_m",
        "all_p95_m",
        "wall_within_5cm",
        "openings_within_5cm",
        "converged",
        "check_rmse_m",
        "survey_corner_px",
    ]
    print(f"\n## Per façade ({args.method}, survey {args.survey}, {args.size[0]}x{args.size[1]})\n")
    print(results[columns].to_markdown(index=False, floatfmt=".3f"))
    total = results.groupby("mode").agg(
        facades=("facade", "size"),
        openings=("openings", "sum"),
        found=("found", "sum"),
        spurious=("spurious", "sum"),
        from_reveal=("from_reveal", "sum"),
        window_mae_m=("window_mae_m", "mean"),
        door_mae_m=("door_mae_m", "mean"),
        worst_m=("worst_m", "max"),
        depth_window_mae_m=("depth_window_mae_m", "mean"),
        depth_door_mae_m=("depth_door_mae_m", "mean"),
        wall_p95_m=("wall_p95_m", "max"),
        all_p95_m=("all_p95_m", "max"),
        wall_within_5cm=("wall_within_5cm", "min"),
        openings_within_5cm=("openings_within_5cm", "min"),
        converged=("converged", "sum"),
        check_rmse_m=("check_rmse_m", "max"),
        survey_corner_px=("survey_corner_px", "max"),
    )
    print("\n## In total (p95 and check RMSE: the worst façade; within 5 cm: the lowest; MAE: the mean over façades)\n")
    print(total.reset_index().to_markdown(index=False, floatfmt=".3f"))
    print("\n## Protrusion by true depth (matched openings; bias = mean of estimate - truth)\n")
    matched = pd.concat(openings, ignore_index=True)
    print(by_true_depth(matched).to_markdown(index=False, floatfmt=".3f"))
    print("\n## Telling openings apart (constant: the median estimate for all; one per façade: its true median)\n")
    print(discrimination(matched).to_markdown(index=False, floatfmt=".3f"))


if __name__ == "__main__":
    main()
