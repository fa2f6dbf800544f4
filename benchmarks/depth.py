"""Single-image depth: accuracy on held-out synthetic views and cost per architecture.

Usage:
    .venv/bin/python benchmarks/depth.py accuracy --weights results/models/fcrn_resnet18.pt [--count 40]
    .venv/bin/python benchmarks/depth.py relief [--weights resources/models/depth-relief-v1.pt] [--seeds 7001 7002]
        [--relief-set results/training/relief]
    .venv/bin/python benchmarks/depth.py speed [--repeat 5]

accuracy: renders ``--count`` random facades with a seed the training set never
used (held out), rectifies them with their true corners as the workflow does,
and scores the network against exact depth: AbsRel, RMSE, log10 and the delta
accuracies before and after fitting the scale (here the least-squares scale
against the truth: the best any control-point fit can do), beside two
baselines — a flat facade (constant depth) and the oracle — and the
protrusion-relevant error: mean |(opening depth - wall depth around it) - truth|
over all openings, in metres after the scale fit.

relief: a relief model on whole façade views at its metric resolution: the generalization
recipe's façades of ``--seeds`` (unseen: no training view was drawn with them) seen from their
campaign photo's camera centre, and the relief set's test views per source (real photos made
3D, synthetic); relief RMSE / MAE in recesses (truth > 5 cm: openings), off the wall either way
and everywhere, beside a flat wall's (zero relief).

speed: inference time per 304x228 image and peak memory for FCRN-18/34/50 on
this machine's cores (torch threads = cores), and training throughput
(images/s, batch 4, berHu + Adam).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from PIL import Image
from scipy import ndimage

from facade3d.classes import ETRIMS
from facade3d.depth.metrics import depth_metrics
from facade3d.depth.network import load_fcrn, predict_depth
from facade3d.rectify import rectify_from_corners
from facade3d.synth.training import generate_training_set

HELD_OUT_SEED = 990_001
BAND_PX = 6


def opening_differences(depth: np.ndarray, labels: np.ndarray) -> list[float]:
    """(mean depth of each opening) - (mean wall depth in a band around it), per opening."""
    out = []
    wall = labels == ETRIMS.index("building")
    for cls in ("window", "door"):
        components, count = ndimage.label(labels == ETRIMS.index(cls))
        for k in range(1, count + 1):
            inside = components == k
            if inside.sum() < 20:
                continue
            band = ndimage.binary_dilation(inside, iterations=BAND_PX) & ~inside & wall
            if band.sum() < 20:
                continue
            out.append(float(np.nanmean(depth[inside]) - np.nanmean(depth[band])))
    return out


def accuracy(args) -> None:
    model, checkpoint = load_fcrn(args.weights, device=torch.device("cpu"), relief=False)
    with tempfile.TemporaryDirectory() as folder:
        index = generate_training_set(folder, args.count, args.width, args.height, HELD_OUT_SEED)
        rows, protrusion = [], {"network": [], "flat": []}
        for _, item in index[index["corners"] != ""].iterrows():
            rect = rectify_from_corners(item["corners"], max_size=max(args.width, args.height))
            photo = rect.warp(np.array(Image.open(Path(folder) / item["image"])))
            truth = rect.warp(np.load(Path(folder) / item["depth"]), nearest=True, fill=np.nan)
            labels = rect.warp(np.array(Image.open(Path(folder) / item["labels"])), nearest=True)
            predicted = predict_depth(model, photo)
            valid = np.isfinite(truth)
            fitted = predicted * np.nanmedian(truth[valid] / predicted[valid])
            flat = np.full_like(truth, np.nanmedian(truth))
            for name, depth in (("network, raw", predicted), ("network, scale fitted", fitted), ("flat facade", flat)):
                rows.append({"model": name, **depth_metrics(depth, truth)})
            true_diff = opening_differences(truth, labels)
            for key, depth in (("network", fitted), ("flat", flat)):
                estimate = opening_differences(depth, labels)
                protrusion[key] += [abs(a - b) for a, b in zip(estimate, true_diff)]
    table = pd.DataFrame(rows).drop(columns="pixels").groupby("model", sort=False).median()
    print(f"Held-out synthetic facades: {args.count} rendered at {args.width}x{args.height} (seed {HELD_OUT_SEED}), medians per image")
    print(f"weights {args.weights} ({checkpoint['architecture']}, trained on {checkpoint['training'].get('data')})\n")
    print(table.round(4).to_markdown())
    print(f"\nopening depth-difference error (m, after scale fit), {len(protrusion['network'])} openings:")
    print(pd.DataFrame({k: [np.mean(v), np.median(v)] for k, v in protrusion.items()}, index=["mean", "median"]).round(4).to_markdown())


def _unseen_views(folder: Path, seeds: list[int], recipe: str) -> None:
    """Relief views of the generalization recipe's façades of ``seeds``, from their photos' camera centres."""
    import yaml

    from facade3d.synth.relief import METRES_PER_PIXEL, scene_view, write_index, write_view
    from facade3d.synth.scene import build_scene
    from facade3d.synth.variety import draw_recipe

    generator = yaml.safe_load(Path(recipe).read_text())
    rows = []
    for seed in seeds:
        for name, spec in draw_recipe(generator, seed, (2048, 1536))["scenes"].items():
            scene = build_scene(name, spec)
            eye = np.array(spec["views"]["photo"]["eye"], dtype=float)
            view = scene_view(scene, eye, METRES_PER_PIXEL, np.random.default_rng(seed))
            wall = scene.walls["front"]
            rows.append(
                {
                    **write_view(folder, f"{seed}_{name}", view),
                    "source": f"unseen seed {seed}",
                    "part": "test",
                    "width_m": wall.width,
                    "height_m": wall.height,
                    "eye_std": ",".join(f"{v:.3f}" for v in eye),
                }
            )
    write_index(folder, rows)


def relief(args) -> None:
    from facade3d.depth.relief import score_by_source

    model, checkpoint = load_fcrn(args.weights, device=torch.device("cpu"), relief=True)
    with tempfile.TemporaryDirectory() as folder:
        _unseen_views(Path(folder), args.seeds, args.recipe)
        sets = score_by_source(model, folder, "test")
    if Path(args.relief_set, "index.csv").is_file():
        sets.update({f"relief set test: {k}": v for k, v in score_by_source(model, args.relief_set, "test").items()})
    rows = []
    for name, r in sets.items():
        row = {"views": name, "n": r["views"]}
        for region in ("recess", "off_wall", "all"):
            row[f"{region} RMSE"] = r[f"rmse_{region}"]
            row[f"{region} RMSE, flat wall"] = r[f"rmse_{region}_zero"]
        row["recess MAE"], row["recess MAE, flat wall"] = r["mae_recess"], r["mae_recess_zero"]
        row["recess RMSE / flat"] = r["rmse_recess"] / max(r["rmse_recess_zero"], 1e-9)
        rows.append(row)
    print(f"weights {args.weights} (sha256 {checkpoint['sha256'][:12]}, {checkpoint['architecture']})\n")
    print(pd.DataFrame(rows).round(3).to_markdown(index=False))


def _speed_one(resnet_depth: int, repeat: int) -> dict:
    from facade3d.depth.fcrn import FCRN, berhu_loss, normalize_image

    torch.set_num_threads(torch.get_num_threads())
    model = FCRN(resnet_depth).eval()
    image = torch.rand(1, 3, 228, 304)
    times = []
    with torch.no_grad():
        model(normalize_image(image))
        for _ in range(repeat):
            start = time.perf_counter()
            model(normalize_image(image))
            times.append(time.perf_counter() - start)
    model.train()
    optimizer = torch.optim.Adam(model.parameters(), 1e-4)
    batch, target = torch.rand(4, 3, 228, 304), torch.rand(4, 1, 128, 160) + 1
    steps = []
    for _ in range(3):
        start = time.perf_counter()
        loss = berhu_loss(model(normalize_image(batch)), target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        steps.append(time.perf_counter() - start)
    return {
        "FCRN": f"ResNet-{resnet_depth}",
        "parameters (M)": round(sum(p.numel() for p in model.parameters()) / 1e6, 1),
        "inference 304x228 (ms, median)": round(1000 * statistics.median(times), 1),
        "training (images/s, batch 4)": round(4 / statistics.median(steps[1:]), 2),
        "peak RSS (MB)": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
    }


def speed(args) -> None:
    rows = []
    for depth in (18, 34, 50):  # one process each, so the peak memory is that model's
        result = subprocess.run(
            [sys.executable, __file__, "_speed_one", str(depth), str(args.repeat)], capture_output=True, text=True, check=True
        )
        rows.append(json.loads(result.stdout.strip().splitlines()[-1]))
    print(f"CPU threads: {torch.get_num_threads()}\n")
    print(pd.DataFrame(rows).to_markdown(index=False))


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "_speed_one":
        print(json.dumps(_speed_one(int(sys.argv[2]), int(sys.argv[3]))))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    acc = commands.add_parser("accuracy")
    acc.add_argument("--weights", default="results/models/fcrn_resnet18.pt")
    acc.add_argument("--count", type=int, default=40)
    acc.add_argument("--width", type=int, default=320)
    acc.add_argument("--height", type=int, default=240)
    acc.set_defaults(run=accuracy)
    rel = commands.add_parser("relief")
    rel.add_argument("--weights", default="resources/models/depth-relief-v1.pt")
    rel.add_argument("--seeds", type=int, nargs="+", default=[7001, 7002])
    rel.add_argument("--recipe", default="resources/generalization_campaign.v2.yaml")
    rel.add_argument("--relief-set", default="results/training/relief")
    rel.set_defaults(run=relief)
    spd = commands.add_parser("speed")
    spd.add_argument("--repeat", type=int, default=5)
    spd.set_defaults(run=speed)
    args = parser.parse_args(argv)
    args.run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
