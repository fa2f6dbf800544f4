"""Randomized facades with exact depth and labels, for training the networks.

Each sample is one wall of a box building with a random grid of windows
(rectangular or arched, recessed or hollow), an optional door and ledges,
a random material, camera pose and sun. Same seed, same files.

Layout under ``outdir``: ``images/NNNNN.png`` (RGB), ``depth/NNNNN.npy``
(float32 metres along the optical axis, NaN = sky), ``labels/NNNNN.png``
(ETRIMS index) and ``index.csv`` (one row per sample, with the wall rectangle's
corners in the image when all four are inside it, for training on rectified views).
"""

from __future__ import annotations

import logging
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd

from ..exchange import atomic_path, write_npy, write_png
from .campaign import view_camera
from .render import Renderer
from .scene import build_scene

log = logging.getLogger(__name__)


def random_spec(rng: np.random.Generator) -> tuple[dict, dict]:
    """A random one-wall scene recipe and a view of it (recipe format of :mod:`.campaign`)."""
    width = float(rng.uniform(8.0, 20.0))
    height = float(rng.uniform(6.0, 14.0))
    if rng.random() < 0.5:
        tint = rng.uniform([0.45, 0.38, 0.28], [0.75, 0.66, 0.55])
        material = "stone:" + ",".join(f"{v:.3f}" for v in tint)
    else:
        tint = rng.uniform(0.45, 0.9, 3)
        material = "plaster:" + ",".join(f"{v:.3f}" for v in tint)
    rows = int(rng.integers(1, 5))
    cols = int(rng.integers(1, 6))
    cell_w, cell_h = width / cols, (height - 0.6) / rows
    win_w = float(rng.uniform(0.35, 0.7) * cell_w)
    win_h = float(rng.uniform(0.4, 0.7) * cell_h)
    arch = bool(rng.random() < 0.3) and win_h >= win_w / 2
    hollow = bool(rng.random() < 0.15)
    recess = float(rng.uniform(0.15, 0.8))
    door_col = int(rng.integers(0, cols)) if rng.random() < 0.6 else -1
    openings, ledges = [], []
    for r in range(rows):
        for c in range(cols):
            s0 = c * cell_w + (cell_w - win_w) / 2
            if r == 0 and c == door_col:
                door_w = min(float(rng.uniform(1.0, 2.6)), 0.8 * cell_w)
                door_h = min(float(rng.uniform(2.1, 3.5)), 0.9 * cell_h)
                door_arch = bool(rng.random() < 0.5) and door_h >= door_w / 2
                ds0 = c * cell_w + (cell_w - door_w) / 2
                openings.append(
                    {
                        "name": f"door_{c}",
                        "kind": "door",
                        "s0": ds0,
                        "t0": 0.0,
                        "width": door_w,
                        "height": door_h,
                        "depth": float(rng.uniform(0.3, 1.8)),
                        "arch": door_arch,
                    }
                )
                if rng.random() < 0.3 and ds0 > 0.8:
                    ledges.append(
                        {
                            "name": f"ledge_{c}",
                            "s0": ds0 - 0.6,
                            "t0": 0.0,
                            "width": 0.45,
                            "height": door_h * 0.8,
                            "depth": float(rng.uniform(0.03, 0.12)),
                        }
                    )
                continue
            t0 = 0.6 + r * cell_h + (cell_h - win_h) / 2
            openings.append(
                {
                    "name": f"window_{r}_{c}",
                    "kind": "window",
                    "s0": s0,
                    "t0": t0,
                    "width": win_w,
                    "height": win_h,
                    "depth": 0.3 if hollow else recess,
                    "arch": arch,
                    "hollow": hollow,
                }
            )
    spec = {
        "corner": [0.0, 0.0, 0.0],
        "bearing_deg": 0.0,
        "size": [width, float(rng.uniform(6.0, 12.0)), height],
        "material": material,
        "wall_thickness": 0.3,
        "lighting": {"sun_azimuth_deg": float(rng.uniform(200.0, 340.0)), "sun_elevation_deg": float(rng.uniform(20.0, 65.0))},
        "walls": {"front": {"index": 0, "openings": openings, "ledges": ledges}},
        "props": [],
    }
    if rng.random() < 0.4:
        spec["props"].append(
            {
                "kind": "tree",
                "wall": "front",
                "s": float(rng.uniform(-3, width + 3)),
                "d": float(rng.uniform(2, 6)),
                "height": float(rng.uniform(3, 8)),
                "crown": float(rng.uniform(1.0, 2.2)),
            }
        )
    if rng.random() < 0.3:
        spec["props"].append(
            {"kind": "car", "wall": "front", "s": float(rng.uniform(0, width)), "d": float(rng.uniform(4, 7)), "heading_deg": 0.0}
        )
    hfov = float(rng.uniform(50.0, 70.0))
    fill = float(rng.uniform(0.7, 1.0))
    distance = max(width, height * 4 / 3) / fill / (2 * np.tan(np.radians(hfov) / 2))
    centre_s = width / 2 + float(rng.normal(0, 0.05 * width))
    eye = [centre_s + float(rng.uniform(-0.3, 0.3)) * distance, float(rng.uniform(1.4, 2.0)), distance]
    view = {"wall": "front", "eye": eye, "target": [centre_s, height / 2, 0.0], "hfov_deg": hfov}
    return spec, view


def generator_spec(generator: dict, seed: int, photo: tuple[int, int]) -> tuple[dict, dict]:
    """One façade drawn from a generator recipe (:mod:`.variety`) and the view of its photo, as :func:`random_spec`."""
    from .variety import draw_recipe

    recipe = draw_recipe({**generator, "draw": {**generator["draw"], "facades": 1}}, seed, photo)
    spec = next(iter(recipe["scenes"].values()))
    return spec, spec["views"]["photo"]


def render_drawn_facades(generator: dict, seed: int, photo: tuple[int, int]):
    """Each façade a generator recipe draws with ``seed``, photographed: yields (name, spec, camera,
    rendering, front wall) — the unseen façades the benchmarks measure on."""
    from .variety import draw_recipe

    for name, spec in draw_recipe(generator, seed, photo)["scenes"].items():
        scene = build_scene(name, spec)
        camera = view_camera(scene, spec["views"]["photo"], *photo)
        yield name, spec, camera, Renderer(scene.mesh, scene.lighting, seed=seed).render(camera, noise_seed=seed), scene.walls["front"]


#: Offset of the seeds a generator-recipe training set draws its façades with (seed * this + i), far
#: from the small seeds the generalization benchmark measures on.
GENERATOR_SEED_STRIDE = 100_000


def generate_training_set(
    outdir: str | PathLike[str], count: int, width: int, height: int, seed: int, generator: dict | None = None
) -> pd.DataFrame:
    """Render ``count`` random facades into ``outdir``; returns (and writes) the index.

    Façades come from :func:`random_spec`, or with ``generator`` (a generator recipe, e.g. the
    generalization recipe's styles) from :func:`generator_spec` with seeds
    ``seed * GENERATOR_SEED_STRIDE + i``.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    outdir = Path(outdir)
    for sub in ("images", "depth", "labels"):
        (outdir / sub).mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(count):
        if generator is None:
            spec, view = random_spec(np.random.default_rng([seed, i]))
        else:
            spec, view = generator_spec(generator, seed * GENERATOR_SEED_STRIDE + i, (width, height))
        scene = build_scene(f"train{i:05d}", spec)
        camera = view_camera(scene, view, width, height)
        rendering = Renderer(scene.mesh, scene.lighting, seed=seed + i).render(camera, noise_seed=i)
        name = f"{i:05d}"
        corners, _ = camera.project(scene.walls["front"].corners())
        inside = ((corners >= 0) & (corners <= [width - 1, height - 1])).all()
        write_png(outdir / "images" / f"{name}.png", rendering.photo)
        write_npy(outdir / "depth" / f"{name}.npy", rendering.depth)
        write_png(outdir / "labels" / f"{name}.png", rendering.labels)
        rows.append(
            {
                "id": name,
                "image": f"images/{name}.png",
                "depth": f"depth/{name}.npy",
                "labels": f"labels/{name}.png",
                "focal_px": round(camera.focal_px, 4),
                "wall_width_m": round(spec["size"][0], 4),
                "wall_height_m": round(spec["size"][2], 4),
                "openings": len(spec["walls"]["front"]["openings"]),
                "corners": ";".join(f"{x:.2f},{y:.2f}" for x, y in corners) if inside else "",
            }
        )
        if (i + 1) % 50 == 0:
            log.info("training set: %d/%d", i + 1, count)
    index = pd.DataFrame(rows)
    with atomic_path(outdir / "index.csv") as tmp:
        index.to_csv(tmp, index=False, lineterminator="\n")
    return index
