"""Rectification accuracy on the demo campaign, printed as a table.

Usage: .venv/bin/python benchmarks/rectification.py [--campaign results/campaign]
(after `make demo`, or any campaign made by facade3d.synth.campaign), or
       .venv/bin/python benchmarks/rectification.py --seeds 7001 7002 [--photo 2048 1536]
(unseen façades of the generalization recipe: per façade the automatic corners' largest
error against the true ones, their confidence, or the refusal and its reason; then how
many were accepted within 10 px, accepted more than 20 px off (the outcome to avoid), refused).

Per sample row, for the true corners and for automatic rectification (vanishing
points; the extent from line segments alone, or from the exact building labels
standing in for a segmentation):
- grid: largest error (px) of the rectified facade grid against where its metres put it;
- edges: largest angle of the wall's true vertical/horizontal lines from vertical/horizontal
  after rectification;
- lines: straightness error, the length-weighted mean angle of detected line segments
  from vertical/horizontal in the rectified photo (texture lines count too, so even a
  perfect rectification scores a few degrees on rough stone);
- corners: mean distance of the automatic corners from the true ones; confidence; time
  (median of --repeat runs). A refusal says why.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.exchange import read_rgb
from facade3d.rectify import rectify_from_corners
from facade3d.rectify.auto import AutoRectificationError, auto_rectify, straightness_error_deg
from facade3d.samples import parse_corners
from facade3d.synth.campaign import load_recipe
from facade3d.synth.scene import build_scene

REPO = Path(__file__).resolve().parents[1]


def timed(function, repeat):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return result, statistics.median(times)


def edge_angle_error_deg(rect, camera: PinholeCamera, wall) -> float:
    """Largest angle (deg) from vertical/horizontal of the wall's true vertical and horizontal
    lines (every metre) after rectification."""
    errors = []
    for s in np.arange(0.5, wall.width, 1.0):
        a, b = rect.to_rectified(camera.project(wall.point([s, s], [0.0, wall.height]))[0])
        errors.append(np.degrees(np.arctan2(abs(b[0] - a[0]), abs(b[1] - a[1]))))
    for t in np.arange(0.5, wall.height, 1.0):
        a, b = rect.to_rectified(camera.project(wall.point([0.0, wall.width], [t, t]))[0])
        errors.append(np.degrees(np.arctan2(abs(b[1] - a[1]), abs(b[0] - a[0]))))
    return float(np.max(errors))


def _inner(image: np.ndarray, margin: float = 0.03) -> np.ndarray:
    """The image without a border of ``margin`` (the warp's black edges are not facade lines)."""
    h, w = image.shape[:2]
    return image[int(h * margin) : h - int(h * margin), int(w * margin) : w - int(w * margin)]


def unseen(args) -> int:
    """Automatic rectification on the generator recipe's façades of ``args.seeds``."""
    from facade3d.synth.campaign import read_generator
    from facade3d.synth.training import render_drawn_facades

    rows, outcome = [], {"within 10 px": 0, "accepted, 10-20 px": 0, "accepted, > 20 px": 0, "refused": 0}
    for seed in args.seeds:
        for name, spec, camera, rendering, wall in render_drawn_facades(read_generator(args.generator), seed, tuple(args.photo)):
            true_corners, _ = camera.project(wall.corners())
            extra = {}
            if args.checks:
                extra = {"size_m": (wall.width, wall.height), "intrinsics": camera.intrinsics}
            try:
                found = auto_rectify(rendering.photo, seed=0, **extra)
            except AutoRectificationError as exc:
                outcome["refused"] += 1
                rows.append({"facade": f"{seed}/{name}", "style": spec["style"], "result": f"refused: {exc.reason}"})
                continue
            error = float(np.linalg.norm(found.corners - true_corners, axis=1).max())
            outcome["within 10 px" if error <= 10 else "accepted, 10-20 px" if error <= 20 else "accepted, > 20 px"] += 1
            checks = found.diagnostics.get("checks", {})
            rows.append(
                {
                    "facade": f"{seed}/{name}",
                    "style": spec["style"],
                    "result": f"largest corner error {error:.1f} px, confidence {found.confidence:.2f}",
                    "checks": ", ".join(f"{k} {v:.2f}" for k, v in checks.items()),
                }
            )
    print(pd.DataFrame(rows).fillna("").to_markdown(index=False))
    print()
    print(pd.DataFrame([outcome]).to_markdown(index=False))
    print(f"\nseeds {args.seeds}, photos {args.photo[0]}x{args.photo[1]}, plausibility checks {'on' if args.checks else 'off'}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default="results/campaign", type=Path)
    parser.add_argument("--recipe", default=REPO / "resources" / "demo_campaign.v1.yaml", type=Path)
    parser.add_argument("--repeat", default=3, type=int)
    parser.add_argument("--seeds", type=int, nargs="+", help="unseen façades of --generator instead of a campaign")
    parser.add_argument("--generator", default=REPO / "resources" / "generalization_campaign.v2.yaml", type=Path)
    parser.add_argument("--photo", type=int, nargs=2, default=[2048, 1536], metavar=("WIDTH", "HEIGHT"))
    parser.add_argument("--checks", action="store_true", help="give the plausibility checks the façade's size and the camera")
    args = parser.parse_args(argv)
    if args.seeds:
        return unseen(args)
    sheet_path = args.campaign / "samples.tsv"
    if not sheet_path.is_file():
        print(f"{sheet_path} not found: run `make demo` first (or pass --campaign)", file=sys.stderr)
        return 2
    recipe = load_recipe(args.recipe)
    sheet = pd.read_csv(sheet_path, sep="\t", dtype=str, keep_default_na=False)
    rows = []
    for _, row in sheet.iterrows():
        scene_name, wall_name = row["facade"].split("_", 1)
        view = Path(row["image"]).stem
        camera = PinholeCamera.from_dict(json.loads((args.campaign / scene_name / f"{view}_camera.json").read_text())["camera"])
        wall = build_scene(scene_name, recipe["scenes"][scene_name]).walls[wall_name]
        photo = read_rgb(args.campaign / scene_name / f"{view}.jpg")
        true_corners = parse_corners(row["corners"])
        size = (wall.width, wall.height)
        rect, t_true = timed(lambda: rectify_from_corners(true_corners, size, 2048), args.repeat)
        s, t = np.meshgrid(np.linspace(0, wall.width, 15), np.linspace(0, wall.height, 11))
        pixels, _ = camera.project(wall.point(s.ravel(), t.ravel()))
        expected = np.column_stack([s.ravel() / wall.width * rect.width - 0.5, (1 - t.ravel() / wall.height) * rect.height - 0.5])
        grid_error = np.abs(rect.to_rectified(pixels) - expected).max()
        warped, t_warp = timed(lambda: rect.warp(photo), args.repeat)
        record = {
            "facade": row["facade"],
            "photo": f"{photo.shape[1]}x{photo.shape[0]}",
            "true corners": f"grid {grid_error:.3f} px, edges {edge_angle_error_deg(rect, camera, wall):.3f} deg, "
            f"lines {straightness_error_deg(_inner(warped)):.2f} deg, warp {t_warp * 1000:.0f} ms",
        }
        labels = np.array(Image.open(args.campaign / scene_name / f"{view}_labels.png"))
        for extent, extra in (("segments", {}), ("labels", {"labels": labels, "building_class": ETRIMS.index("building")})):
            try:
                found, t_auto = timed(lambda: auto_rectify(photo, seed=0, **extra), args.repeat)
            except AutoRectificationError as exc:
                record[f"auto ({extent})"] = f"refused: {exc.reason}"
                continue
            auto_rect = rectify_from_corners(found.corners, size, 2048)
            record[f"auto ({extent})"] = (
                f"conf {found.confidence:.2f}, edges {edge_angle_error_deg(auto_rect, camera, wall):.2f} deg, "
                f"lines {straightness_error_deg(_inner(auto_rect.warp(photo))):.2f} deg, "
                f"corners {np.linalg.norm(found.corners - true_corners, axis=1).mean():.1f} px, {t_auto:.2f} s"
            )
        rows.append(record)
    table = pd.DataFrame(rows).fillna("")
    print(table.to_markdown(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
