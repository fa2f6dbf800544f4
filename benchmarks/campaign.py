"""Campaign cost: per-stage time and peak memory, scaling with façades and cores, DAG construction.

Usage (after ``make demo``, which trains the depth model this reuses):

    .venv/bin/python benchmarks/campaign.py stages   [--max-size 1024]
    .venv/bin/python benchmarks/campaign.py scaling  [--facades 1 4 16] [--cores 1 2] [--worker on]
    .venv/bin/python benchmarks/campaign.py dryrun   [--facades 1000]
    .venv/bin/python benchmarks/campaign.py worker   [--facades 4] [--max-size 1024] [--cores 1] [--rounds 2]
    .venv/bin/python benchmarks/campaign.py jobfloor [--jobs 40] [--rounds 3]
    .venv/bin/python benchmarks/campaign.py oracle   [--size 1024 768] [--keep DIR]

Each mode copies the workflow (not its results) into a temporary folder, together
with the demo's generated campaign and trained depth model, so only the per-façade
stages run. ``stages`` reads the Snakemake ``benchmark:`` files every rule writes
(``logs/benchmark/<rule>/<facade>.tsv``: wall seconds, peak RSS) and prints the
median per façade at the paper's network sizes (304x228 depth input, 256x256
grid) for the given rectified size, each job's time (wall and CPU) split into its
top-level imports (timed in the job's process, Snakemake's script preamble included)
and the rest (compute and writing), with the heavy packages it loaded; it runs without the worker
(config ``worker: false``), each job in its own interpreter. ``scaling`` runs N façades (the demo's rows
repeated under new ids) with each core count and prints wall time and speed-up.
``dryrun`` times ``snakemake -n`` on a sheet of N façades, with and without Table 1's compared
depth sources, and a generated workflow of as many empty rules per façade (Snakemake's floor).
``worker`` runs N façades with the job worker off (every job its own interpreter) and on
(:mod:`facade3d.worker`), off then on in each round, and prints each run's wall and CPU seconds and
which of the façades' JSON, CSV and PLY files the two runs did not write byte for byte alike.
``jobfloor`` runs a chain of N trivial ``script:`` jobs (each hands over as the workflow's do, imports
numpy and writes its output) with the worker off and on, and prints each run's median job seconds
(the ``benchmark:`` files: the job process's start to its exit) and wall seconds per job: the cost
of a job to Snakemake and to the job itself, without its work.
``oracle`` renders the demo campaign afresh at ``--size`` (needs no ``make demo``) and runs it in
oracle mode (exact depth and labels) to every façade's heritage outputs, then prints the feature
clearing (features.json), the mesh accuracy of both methods (``benchmarks/mesh.py`` on the run)
and the heritage outputs' accuracy (:mod:`facade3d.heritage.accuracy`): the DXF's opening outlines
against the true ones, and the orthophoto's scale from the photo's control points marked in the
model's texture and found again in its orthophoto.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "open3d", "pymeshlab", "trimesh", "matplotlib", "ezdxf", "laspy", "shapely", "cv2", "scipy", "pandas", "pyproj")
#: Loaded into every job process (PYTHONPATH): times each top-level import (wall and CPU) and writes,
#: as a workflow script's process ends, ``importtime/<script>.<pid>.json``.
SITECUSTOMIZE = """\
import atexit, importlib._bootstrap as bootstrap, json, os, sys, time

if ".snakemake/scripts/" in sys.argv[0]:
    start = (time.perf_counter(), time.process_time())
    spent, nested, find_and_load = [0.0, 0.0], [0], bootstrap._find_and_load

    def timed(name, import_):
        if nested[0]:
            return find_and_load(name, import_)
        nested[0] += 1
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            return find_and_load(name, import_)
        finally:
            spent[0] += time.perf_counter() - wall
            spent[1] += time.process_time() - cpu
            nested[0] -= 1

    def report():
        script = os.path.basename(sys.argv[0]).split(".", 1)[1].removesuffix(".py")
        record = {
            "imports_s": spent[0],
            "imports_cpu_s": spent[1],
            "wall_s": time.perf_counter() - start[0],
            "cpu_s": time.process_time() - start[1],
            "packages": sorted({name.split(".")[0] for name in sys.modules}),
        }
        with open(os.path.join(os.environ["FACADE3D_IMPORTTIME"], f"{script}.{os.getpid()}.json"), "w") as out:
            json.dump(record, out)

    bootstrap._find_and_load = timed
    atexit.register(report)
"""
PER_FACADE_TARGETS = ["results/{facade}/" + name for name in ("deviation.json", "orthophoto.png", "elevation.dxf", "facade.city.json")]


def workdir(root: Path, facades: int, extra: dict | None = None) -> Path:
    """A copy of the workflow with the demo campaign and model, and a sheet of ``facades`` rows."""
    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml", "src"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, root / name)
    for made in ("results/campaign", "results/models", "results/training"):
        if not (REPO / made).exists():
            raise SystemExit(f"{REPO / made} is missing: run `make demo` first")
        shutil.copytree(REPO / made, root / made, copy_function=shutil.copy2)
    demo = pd.read_csv(REPO / "config" / "samples.tsv", sep="\t", dtype=str, keep_default_na=False)
    rows = [demo.iloc[i % len(demo)].copy() for i in range(facades)]
    for i, row in enumerate(rows):
        row["facade"] = f"{row['facade']}_{i:04d}"
    pd.DataFrame(rows).to_csv(root / "config" / "bench.tsv", sep="\t", index=False)
    config = {"samples": "config/bench.tsv", **(extra or {})}
    (root / "config" / "bench.yaml").write_text(yaml.safe_dump(config))
    return root


def snakemake(root: Path, cores: int, *args: str, env: dict | None = None) -> tuple[float, float]:
    """Wall and CPU seconds of one Snakemake run of the benchmark sheet in ``root``."""
    elapsed, _, cpu = run_snakemake(
        root, [*args, "--cores", str(cores), "--rerun-triggers", "mtime", "--configfile", "config/bench.yaml"], env
    )
    return elapsed, cpu


def run_snakemake(root: Path, args: list[str], env: dict | None = None) -> tuple[float, str, float]:
    """Wall seconds, output and CPU seconds (user + system: what a machine shared with other jobs
    does not inflate) of ``snakemake ARGS`` in ``root``; stops on failure with its log tail."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "snakemake", *args], cwd=root, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode:
        raise SystemExit(f"snakemake failed in {root}:\n{result.stderr[-3000:]}")
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return elapsed, result.stdout + result.stderr, cpu


def facade_ids(root: Path) -> list[str]:
    """The façade ids of the benchmark sheet in ``root``."""
    return list(pd.read_csv(root / "config" / "bench.tsv", sep="\t", dtype=str)["facade"])


def targets(root: Path) -> list[str]:
    return [t.format(facade=f) for f in facade_ids(root) for t in PER_FACADE_TARGETS]


def stages(args) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = workdir(Path(tmp), 4, {"rectify": {"max_size": args.max_size}, "worker": False})  # each job's own process
        snakemake(root, 1, *targets(root), env=importtime_env(root))
        scripts = rule_scripts(root)
        rows = []
        for folder in sorted((root / "logs" / "benchmark").iterdir()):
            runs = [pd.read_csv(f, sep="\t").iloc[0] for f in folder.glob("*.tsv")]
            if folder.name in ("synth_campaign", "synth_training_set", "train_depth") or not runs:
                continue
            jobs = [json.loads(f.read_text()) for f in (root / "importtime").glob(f"{scripts[folder.name]}.*.json")]
            rows.append(
                {
                    "stage": folder.name,
                    "facades": len(runs),
                    "time per façade (s, median)": round(statistics.median(r["s"] for r in runs), 2),
                    "imports (s)": round(statistics.median(j["imports_s"] for j in jobs), 2),
                    "compute (s)": round(statistics.median(j["wall_s"] - j["imports_s"] for j in jobs), 2),
                    "CPU time (s, median)": round(statistics.median(r["cpu_time"] for r in runs), 2),
                    "imports (CPU s)": round(statistics.median(j["imports_cpu_s"] for j in jobs), 2),
                    "compute (CPU s)": round(statistics.median(j["cpu_s"] - j["imports_cpu_s"] for j in jobs), 2),
                    "peak RSS (MB, max)": round(max(r["max_rss"] for r in runs)),
                    "heavy imports": " ".join(h for h in HEAVY if all(h in j["packages"] for j in jobs)),
                }
            )
        table = pd.DataFrame(rows)
        total = table["time per façade (s, median)"].sum()
        cpu, imports = table["CPU time (s, median)"].sum(), table["imports (CPU s)"].sum()
        print(
            f"rectified size {args.max_size} px, grid 256x256, depth network 304x228; sum per façade {total:.1f} s, "
            f"CPU {cpu:.1f} s of which imports {imports:.1f} s\n"
        )
        print(table.to_markdown(index=False))


def worker(args) -> None:
    """N façades with the worker off (a process per job) and on, ``--rounds`` times side by side."""
    rows, differ, compared = [], set(), 0
    for round_ in range(1, args.rounds + 1):
        with tempfile.TemporaryDirectory() as tmp:
            written = {}
            for on in (False, True):
                (Path(tmp) / str(on)).mkdir()
                root = workdir(Path(tmp) / str(on), args.facades, {"rectify": {"max_size": args.max_size}, "worker": on})
                elapsed, cpu = snakemake(root, args.cores, *targets(root))
                rows.append(
                    {
                        "round": round_,
                        "worker": "on" if on else "off",
                        "wall (s)": round(elapsed, 1),
                        "per façade (s)": round(elapsed / args.facades, 1),
                        "CPU (s)": round(cpu, 1),
                    }
                )
                written[on] = {
                    p.relative_to(root): p.read_bytes()
                    for f in facade_ids(root)
                    for p in (root / "results" / f).iterdir()
                    if p.suffix in (".json", ".csv", ".ply")
                }
            compared += len(written[False])
            differ |= {path.name for path, data in written[False].items() if written[True].get(path) != data}
    table = pd.DataFrame(rows)
    medians = table.groupby("worker")["wall (s)"].median()
    print(
        f"{args.facades} façades at {args.max_size} px on {args.cores} core(s), all their jobs; worker off against on, "
        f"median wall ×{medians['off'] / medians['on']:.2f}; of {compared} JSON, CSV and PLY files the two wrote, those that "
        f"differ: {', '.join(sorted(differ)) or 'none'}\n"
    )
    print(table.to_markdown(index=False))


#: Seconds the chain's first job sleeps while the worker imports (left out of the wall per job).
FLOOR_HEAD_START_S = 8
FLOOR_SNAKEFILE = """\
import os, sys
sys.path.insert(0, {src!r})
from facade3d import worker
onstart:
    if config["worker"]:
        worker.start(os.path.join(workflow.basedir, "scripts"))
onsuccess:
    worker.stop()
rule all:
    input: "out/{jobs}.txt"
rule first:
    output: "out/0.txt"
    shell: "sleep {head_start}; touch {{output}}"  # the worker's imports, before the chain starts
rule step:
    input: lambda w: f"out/{{int(w.i) - 1}}.txt"
    output: "out/{{i}}.txt"
    wildcard_constraints: i=r"[1-9][0-9]*"
    benchmark: "bench/{{i}}.tsv"
    script: "scripts/step.py"
"""
FLOOR_SCRIPT = """\
from facade3d.handover import hand_over

hand_over()

import numpy as np

open(snakemake.output[0], "w").write(str(np.int64(1)))
"""


def jobfloor(args) -> None:
    """A chain of ``--jobs`` trivial script jobs, worker off then on, ``--rounds`` times."""
    rows = []
    for round_ in range(1, args.rounds + 1):
        for on in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                root = Path(tmp)
                (root / "scripts").mkdir()
                (root / "scripts" / "step.py").write_text(FLOOR_SCRIPT)
                (root / "Snakefile").write_text(
                    FLOOR_SNAKEFILE.format(src=str(REPO / "src"), jobs=args.jobs, head_start=FLOOR_HEAD_START_S)
                )
                elapsed, _, _ = run_snakemake(root, ["--cores", "1", "--quiet", "--config", f"worker={on}"])
                seconds = [pd.read_csv(path, sep="\t")["s"].iloc[0] for path in (root / "bench").glob("*.tsv")]
                rows.append(
                    {
                        "round": round_,
                        "worker": "on" if on else "off",
                        "median job (s)": round(statistics.median(seconds), 3),
                        "wall per job (s)": round((elapsed - FLOOR_HEAD_START_S) / args.jobs, 3),
                    }
                )
    print(f"a chain of {args.jobs} trivial script jobs on 1 core; wall per job leaves out the first job's {FLOOR_HEAD_START_S} s\n")
    print(pd.DataFrame(rows).to_markdown(index=False))


def importtime_env(root: Path) -> dict:
    """The environment of a run whose job processes report their imports (:data:`SITECUSTOMIZE`)."""
    (root / "importtime").mkdir()
    (root / "sitecustomize").mkdir()
    (root / "sitecustomize" / "sitecustomize.py").write_text(SITECUSTOMIZE)
    path = os.pathsep.join(p for p in (str(root / "sitecustomize"), os.environ.get("PYTHONPATH", "")) if p)
    return {**os.environ, "PYTHONPATH": path, "FACADE3D_IMPORTTIME": str(root / "importtime")}


def rule_scripts(root: Path) -> dict[str, str]:
    """Rule name -> the name of its script (workflow/rules/*.smk)."""
    text = "\n".join(p.read_text() for p in (root / "workflow" / "rules").glob("*.smk"))
    return {rule: script for rule, script in re.findall(r'^rule (\w+):.*?"\.\./scripts/(\w+)\.py"', text, flags=re.M | re.S)}


def scaling(args) -> None:
    rows = []
    for facades in args.facades:
        times = {}
        for cores in args.cores:
            with tempfile.TemporaryDirectory() as tmp:
                root = workdir(Path(tmp), facades, {"worker": args.worker == "on"})
                times[cores] = snakemake(root, cores, *targets(root))[0]
        base = times[args.cores[0]]
        for cores, seconds in times.items():
            rows.append(
                {
                    "façades": facades,
                    "cores": cores,
                    "wall (s)": round(seconds, 1),
                    "per façade (s)": round(seconds / facades, 1),
                    "speed-up": round(base / seconds, 2),
                }
            )
    print(pd.DataFrame(rows).to_markdown(index=False))


def dryrun(args) -> None:
    """``snakemake -n`` on N façades: the demo's rows (with Table 1's compared depth sources),
    a campaign without them (a real survey has no exact depth), and Snakemake's own floor."""
    rows = []
    for facades in args.facades:
        with tempfile.TemporaryDirectory() as tmp:
            root = workdir(Path(tmp), facades)
            (root / "config" / "no_compare.yaml").write_text(yaml.safe_dump({"table1": {"compare_sources": []}}))
            for variant, extra in (("demo rows, Table 1 comparisons", ()), ("no Table 1 comparisons", ("config/no_compare.yaml",))):
                runs = [dry_run(root, ["--configfile", "config/bench.yaml", *extra]) for _ in range(args.repeat)]
                rows.append(dry_run_row(facades, variant, runs))
            rules_per_facade = rows[-1]["jobs"] // facades  # the few campaign-wide jobs drop out
            floor = floor_workflow(root / "floor", facades, rules_per_facade)
            runs = [dry_run(floor, []) for _ in range(args.repeat)]
            rows.append(dry_run_row(facades, f"floor: {rules_per_facade} empty shell rules per façade", runs))
    print(pd.DataFrame(rows).to_markdown(index=False))


def dry_run(root: Path, config_args: list[str]) -> tuple[float, float, int]:
    """Wall seconds, CPU seconds and job count of ``snakemake all -n`` in ``root``."""
    elapsed, output, cpu = run_snakemake(root, ["all", "-n", "--quiet", "rules", "--cores", "1", "--rerun-triggers", "mtime", *config_args])
    return elapsed, cpu, int([line.split()[1] for line in output.splitlines() if line.startswith("total ")][-1])


def dry_run_row(facades: int, variant: str, runs: list[tuple[float, float, int]]) -> dict:
    seconds, cpu, jobs = statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs), runs[0][2]
    return {
        "façades": facades,
        "workflow": variant,
        "jobs": jobs,
        "dry run (s, median)": round(seconds, 2),
        "CPU (s, median)": round(cpu, 2),
        "CPU ms per job": round(1000 * cpu / jobs, 2),
    }


def floor_workflow(root: Path, facades: int, rules: int) -> Path:
    """A Snakefile with ``rules`` chained per-façade rules, one file each, ``shell: "true"``:
    what Snakemake needs for the DAG alone, whatever the rules do."""
    root.mkdir()
    lines = [
        f'FACADES = [f"f{{i:05d}}" for i in range({facades})]',
        "",
        "rule all:",
        f'    input: expand("r/{{facade}}/s{rules - 1}.txt", facade=FACADES)',
        "",
    ]
    for k in range(rules):
        lines += [
            f"rule s{k}:",
            *([f'    input: "r/{{facade}}/s{k - 1}.txt"'] if k else []),
            f'    output: "r/{{facade}}/s{k}.txt"',
            '    shell: "true"',
            "",
        ]
    (root / "Snakefile").write_text("\n".join(lines))
    return root


DEMO_RECIPE = "resources/demo_campaign.v1.yaml"


def oracle_workdir(root: Path, size: tuple[int, int], max_size: int) -> list[str]:
    """A copy of the workflow in ``root`` that renders the demo campaign at ``size`` and runs it in
    oracle mode; returns the façade ids."""
    from facade3d.synth.campaign import CampaignSettings, load_recipe, sample_sheet

    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml", "src"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, root / name)
    seed = yaml.safe_load((REPO / "config" / "config.yaml").read_text())["seed"]
    recipe = load_recipe(root / DEMO_RECIPE, seed, size)
    sheet = sample_sheet(recipe, "results/campaign", CampaignSettings(width=size[0], height=size[1], seed=seed))
    sheet.to_csv(root / "config" / "bench.tsv", sep="\t", index=False)
    config = {
        "samples": "config/bench.tsv",
        "synthetic_campaign": {"enabled": True, "recipe": DEMO_RECIPE, "width": size[0], "height": size[1]},
        "rectify": {"max_size": max_size},
        "depth": {"source": "ground_truth"},
        "segmentation": {"source": "ground_truth"},
        "training_set": {"enabled": False},
        "table1": {"compare_sources": []},
    }
    (root / "config" / "bench.yaml").write_text(yaml.safe_dump(config))
    return list(sheet["facade"])


def oracle(args) -> None:
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=False)
        run_oracle(args.keep.resolve(), args)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            run_oracle(Path(tmp), args)


def run_oracle(root: Path, args) -> None:
    sys.path.insert(0, str(REPO / "benchmarks"))
    import mesh as mesh_benchmark

    facades = oracle_workdir(root, tuple(args.size), args.max_size)
    seconds = snakemake(root, args.cores, *targets(root))[0]
    print(f"demo campaign {args.size[0]}x{args.size[1]}, rectified at most {args.max_size} px, oracle mode; {seconds:.0f} s\n")
    features = []
    for facade in facades:
        summary = json.loads((root / "results" / facade / "features.json").read_text())
        features.append(
            {
                "façade": facade,
                "candidates": summary["candidates"],
                "behind the wall": summary["behind_wall"],
                "regions": summary["regions"],
                "features": summary["features"],
                "areas (m²)": ", ".join(f"{a:.2f}" for a in summary["feature_areas_m2"]) or "-",
            }
        )
    print("Feature clearing (features.json)\n")
    print(pd.DataFrame(features).to_markdown(index=False))
    print("\nMesh (benchmarks/mesh.py on the run)\n")
    mesh_benchmark.main(["--results", str(root / "results"), "--repeat", "1"])
    print("\nHeritage outputs against the truth\n")
    print(heritage_table(root, facades).to_markdown(index=False))


OUTLINE_COLUMNS = ["class", "true_opening", "true_class", "mean_boundary_distance_m"]


def heritage_table(root: Path, facades: list[str]) -> pd.DataFrame:
    """Per façade of a finished oracle run: the DXF's openings against the true outlines and the
    orthophoto's scale from the control points of its photo (:mod:`facade3d.heritage.accuracy`)."""
    import numpy as np

    from facade3d.exchange import read_ply, read_rgb
    from facade3d.gcp import read_gcp_list
    from facade3d.heritage import load_frame
    from facade3d.heritage.accuracy import control_point_scale, dxf_opening_rings, outline_errors, true_opening_rings
    from facade3d.rectify import Rectification

    config = yaml.safe_load((root / "config" / "config.yaml").read_text())
    width, height = config["grid"]
    sheet = pd.read_csv(root / "config" / "bench.tsv", sep="\t", dtype=str).set_index("facade")
    rows = []
    for facade in facades:
        results = root / "results" / facade
        scene_name, wall = facade.rsplit("_", 1)
        scene = json.loads((root / "results" / "campaign" / scene_name / "scene.json").read_text())
        frame, origin, _ = load_frame(
            results / "cloud_registered.ply", results / "registration.json", results / "rectify.json", (height, width)
        )
        truth = true_opening_rings(scene, wall, frame)
        errors = pd.DataFrame(outline_errors(dxf_opening_rings(results / "elevation.dxf"), truth), columns=OUTLINE_COLUMNS)
        matched = errors.dropna(subset=["true_opening"])
        # the photo's control and check points on this wall (a photo can show two walls)
        photo = sheet.loc[facade, "image"]
        points = read_gcp_list(root / sheet.loc[facade, "gcp"]).for_image(Path(photo).name)
        surveyed = np.array([p.geo for p in points], dtype=np.float64).reshape(-1, 3)
        stn = frame.to_frame(surveyed)
        on_wall = (
            (np.abs(stn[:, 2]) < 0.25) & (stn[:, 0] >= 0) & (stn[:, 0] <= frame.width_m) & (stn[:, 1] >= 0) & (stn[:, 1] <= frame.height_m)
        )
        rectification = Rectification.load(results / "rectify.json")
        pixels = np.array([p.pixel for p in points], dtype=np.float64).reshape(-1, 2)[on_wall]
        rectified = (
            rectification.photo_to_rectified(Path(photo).name, pixels) if rectification.sources else rectification.to_rectified(pixels)
        )
        texture = read_rgb(results / "diffuse.png")
        factor = np.array([texture.shape[1] / rectification.width, texture.shape[0] / rectification.height])
        model = read_ply(results / "mesh.ply")
        uv = np.column_stack([model.fields["texture_u"], 1.0 - model.fields["texture_v"]])
        scale = control_point_scale(
            model.vertices,
            model.triangles,
            uv,
            texture,
            origin,
            frame,
            config["heritage"]["gsd_m"],
            (rectified + 0.5) * factor - 0.5,
            surveyed[on_wall],
        )
        rows.append(
            {
                "façade": facade,
                "openings drawn": len(errors),
                "on a true one": len(matched),
                "true openings": len(truth),
                "outline distance (mm, mean per opening)": ", ".join(f"{1000 * d:.1f}" for d in matched["mean_boundary_distance_m"]) or "-",
                "control points found": f"{scale['found']} of {scale['marks']}",
                "orthophoto scale": round(scale["scale"], 5),
                "worst pair off (%)": round(100 * scale["max_ratio_off"], 3),
                "worst position (mm)": round(1000 * scale["max_error_m"], 1),
            }
        )
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    modes = parser.add_subparsers(dest="mode", required=True)
    one = modes.add_parser("stages")
    one.add_argument("--max-size", type=int, default=1024, help="rectify.max_size of the run")
    one.set_defaults(run=stages)
    many = modes.add_parser("scaling")
    many.add_argument("--facades", type=int, nargs="+", default=[1, 4, 16])
    many.add_argument("--cores", type=int, nargs="+", default=[1, 2])
    many.add_argument("--worker", choices=("on", "off"), default="on", help="config worker of the runs")
    many.set_defaults(run=scaling)
    dag = modes.add_parser("dryrun")
    dag.add_argument("--facades", type=int, nargs="+", default=[1000])
    dag.add_argument("--repeat", type=int, default=3)
    dag.set_defaults(run=dryrun)
    forked = modes.add_parser("worker")
    forked.add_argument("--facades", type=int, default=4)
    forked.add_argument("--max-size", type=int, default=1024, help="rectify.max_size of the run")
    forked.add_argument("--cores", type=int, default=1)
    forked.add_argument("--rounds", type=int, default=2, help="off-then-on pairs")
    forked.set_defaults(run=worker)
    floor = modes.add_parser("jobfloor")
    floor.add_argument("--jobs", type=int, default=40)
    floor.add_argument("--rounds", type=int, default=3, help="off-then-on pairs")
    floor.set_defaults(run=jobfloor)
    orc = modes.add_parser("oracle")
    orc.add_argument("--size", type=int, nargs=2, default=[1024, 768], metavar=("WIDTH", "HEIGHT"), help="photo size")
    orc.add_argument("--max-size", type=int, default=1024, help="rectify.max_size of the run")
    orc.add_argument("--cores", type=int, default=1)
    orc.add_argument("--keep", type=Path, help="run in this new folder and keep it (default: a temporary one)")
    orc.set_defaults(run=oracle)
    args = parser.parse_args(argv)
    args.run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
