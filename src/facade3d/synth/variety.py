"""Campaign recipes drawn from a seed: façades of styles, cameras and surveys the demo does not fix.

A *generator* recipe (``resources/generalization_campaign.v2.yaml``) holds ranges instead
of scenes (its ``draw`` section); :func:`draw_recipe` turns it and a seed into a concrete
recipe of :mod:`facade3d.synth.campaign` (one building and one photo of its front per
façade). Each façade draws its material and tint, storeys, opening grid, shapes
(rectangular, arched, shop windows, garage and entrance doors), recesses, string
courses and pilasters, sun, and a camera with yaw, pitch and focal length from the
ranges. Same recipe and seed, same campaign.
"""

from __future__ import annotations

import numpy as np

from ..camera import PinholeCamera
from .geometry import Facade

#: Base tints of each material family (linear RGB); each façade varies its tint by +-15 %.
TINTS = {
    "brick": (0.58, 0.27, 0.18),
    "render": (0.82, 0.78, 0.68),
    "stone": (0.62, 0.55, 0.44),
    "timber": (0.50, 0.36, 0.22),
    "painted": (0.45, 0.55, 0.62),
}
#: The texture function of each material family (:mod:`facade3d.synth.texture`).
TEXTURE = {"brick": "brick", "render": "plaster", "stone": "stone", "timber": "timber", "painted": "plaster"}


def is_generator(recipe: dict) -> bool:
    """Whether a recipe draws its scenes from the seed (it has a ``draw`` section)."""
    return "draw" in (recipe or {})


def _uniform(rng: np.random.Generator, bounds) -> float:
    low, high = (float(v) for v in bounds)
    return float(rng.uniform(low, high))


def _openings(rng: np.random.Generator, draw: dict, width: float, storeys: int, storey_h: float) -> tuple[list[dict], list[dict]]:
    """Openings and ledges of one façade wall."""
    low, high = (int(v) for v in draw["openings"])
    wanted = int(rng.integers(low, high + 1))
    columns = int(np.clip(round(wanted / storeys), 1, max(1, int(width // 1.6))))
    cell = width / columns
    deep_share = float(draw.get("deep_share", 0.2))
    recess_low, recess_high = (float(v) for v in draw["recess_m"])

    def recess(kind: str) -> float:
        if rng.random() < deep_share:
            return float(rng.uniform(max(recess_low, 0.9), recess_high))
        return float(rng.uniform(recess_low, min(recess_high, 0.6 if kind == "window" else 1.0)))

    window_w = float(rng.uniform(0.35, 0.6) * cell)
    window_h = float(rng.uniform(0.4, 0.62) * storey_h)
    arch = rng.random() < float(draw.get("arch_share", 0.3)) and window_h >= window_w / 2 + 0.1
    openings, ledges = [], []
    ground = rng.choice(["doors", "shop", "garage"], p=draw.get("ground_floor", [0.5, 0.3, 0.2]))
    door_column = int(rng.integers(0, columns))
    for storey in range(storeys):
        for column in range(columns):
            centre = (column + 0.5) * cell
            if storey == 0 and (ground != "doors" or column == door_column):
                if ground == "shop" and column != door_column:
                    w, h = min(float(rng.uniform(0.6, 0.85)) * cell, 4.5), min(float(rng.uniform(0.55, 0.75)) * storey_h, 2.8)
                    openings.append(
                        {
                            "name": f"shop_{column}",
                            "kind": "window",
                            "s0": centre - w / 2,
                            "t0": 0.35,
                            "width": w,
                            "height": h,
                            "depth": float(rng.uniform(0.1, 0.4)),
                        }
                    )
                    continue
                if ground == "garage" and column != door_column:
                    w, h = min(float(rng.uniform(2.3, 3.0)), 0.85 * cell), min(float(rng.uniform(2.1, 2.5)), 0.85 * storey_h)
                    openings.append(
                        {
                            "name": f"garage_{column}",
                            "kind": "door",
                            "s0": centre - w / 2,
                            "t0": 0.0,
                            "width": w,
                            "height": h,
                            "depth": float(rng.uniform(0.1, 0.3)),
                        }
                    )
                    continue
                w = min(float(rng.uniform(1.0, 2.2)), 0.8 * cell)
                h = min(float(rng.uniform(2.1, 3.2)), 0.92 * storey_h)
                openings.append(
                    {
                        "name": f"door_{column}",
                        "kind": "door",
                        "s0": centre - w / 2,
                        "t0": 0.0,
                        "width": w,
                        "height": h,
                        "depth": recess("door"),
                        "arch": bool(rng.random() < 0.4 and h >= w / 2 + 0.1),
                    }
                )
                continue
            t0 = storey * storey_h + (storey_h - window_h) * 0.55
            openings.append(
                {
                    "name": f"window_{storey}_{column}",
                    "kind": "window",
                    "s0": centre - window_w / 2,
                    "t0": t0,
                    "width": window_w,
                    "height": window_h,
                    "depth": recess("window"),
                    "arch": bool(arch),
                }
            )
    if storeys > 1 and rng.random() < float(draw.get("string_course_share", 0.5)):
        height = float(rng.uniform(0.15, 0.3))
        depth = float(rng.uniform(0.04, 0.12))
        for storey in range(1, storeys):
            t0 = storey * storey_h - height - 0.05
            if not any(o["t0"] < t0 + height + 0.05 and o["t0"] + o["height"] > t0 - 0.05 for o in openings):
                ledges.append(
                    {"name": f"string_course_{storey}", "s0": 0.1, "t0": t0, "width": width - 0.2, "height": height, "depth": depth}
                )
    if rng.random() < float(draw.get("pilaster_share", 0.3)) and columns > 1:
        for column in range(1, columns):
            s0 = column * cell - 0.2
            if not any(o["s0"] < s0 + 0.45 and o["s0"] + o["width"] > s0 - 0.05 for o in openings):
                ledges.append(
                    {
                        "name": f"pilaster_{column}",
                        "s0": s0,
                        "t0": 0.0,
                        "width": 0.4,
                        "height": min(storey_h * storeys - 0.2, 3.0),
                        "depth": float(rng.uniform(0.05, 0.12)),
                    }
                )
    return openings, ledges


def _view(rng: np.random.Generator, draw: dict, width_m: float, height_m: float, photo: tuple[int, int]) -> dict:
    """A camera in front of the wall (wall coordinates) that sees all of it: yaw, pitch and focal drawn."""
    focal_per_1600 = _uniform(rng, draw["focal_px_per_1600"])
    focal = focal_per_1600 * photo[0] / 1600.0
    hfov = float(np.degrees(2 * np.arctan(photo[0] / 2 / focal)))
    yaw = np.radians(_uniform(rng, [-draw["yaw_deg"], draw["yaw_deg"]]))
    pitch = np.radians(_uniform(rng, draw["pitch_deg"]))
    eye_height = _uniform(rng, [1.4, 1.8])
    wall = Facade("w", np.zeros(3), np.array([1.0, 0.0, 0.0]), width_m, height_m, "plaster")
    centre = np.array([width_m / 2, height_m / 2])
    distance = 0.8 * max(width_m, height_m * photo[0] / photo[1]) / (2 * np.tan(np.radians(hfov) / 2))
    for _ in range(60):  # step back until the whole wall is in the photo with a 4 % margin
        eye = [centre[0] + distance * np.sin(yaw), eye_height, distance * np.cos(yaw)]
        target_t = eye_height + distance * np.tan(pitch)
        target = [centre[0], float(np.clip(target_t, 0.3 * height_m, 0.8 * height_m)), 0.0]
        camera = PinholeCamera.look_at(wall.point(*eye), wall.point(*target), photo[0], photo[1], focal)
        pixels, depth = camera.project(wall.corners())
        margin = 0.04 * np.array(photo)
        if (depth > 0).all() and (pixels >= margin).all() and (pixels <= np.array(photo) - 1 - margin).all():
            break
        distance *= 1.08
    return {"wall": "front", "eye": [float(v) for v in eye], "target": [float(v) for v in target], "hfov_deg": hfov, "facades": ["front"]}


def draw_recipe(generator: dict, seed: int, photo: tuple[int, int]) -> dict:
    """A concrete campaign recipe (the demo's format) from a generator recipe, a seed and the photo size."""
    draw = generator["draw"]
    recipe = {key: value for key, value in generator.items() if key != "draw"}
    rng = np.random.default_rng([seed, 20])
    scenes = {}
    for index in range(int(draw["facades"])):
        family = str(rng.choice(draw["materials"]))
        tint = np.clip(np.asarray(TINTS[family]) * rng.uniform(0.85, 1.15, 3), 0.05, 0.95)
        storeys = int(rng.integers(int(draw["storeys"][0]), int(draw["storeys"][1]) + 1))
        storey_h = _uniform(rng, draw["storey_height_m"])
        width = _uniform(rng, draw["width_m"])
        height = storeys * storey_h + _uniform(rng, [0.3, 0.9])
        openings, ledges = _openings(rng, draw, width, storeys, storey_h)
        east, north = 480000.0 + 800.0 * index + _uniform(rng, [0, 100]), 4200000.0 + _uniform(rng, [0, 100])
        scene = {
            "corner": [round(east, 3), round(north, 3), round(_uniform(rng, [2.0, 40.0]), 3)],
            "bearing_deg": _uniform(rng, [-180.0, 180.0]),
            "size": [width, _uniform(rng, [6.0, 12.0]), height],
            "material": f"{TEXTURE[family]}:" + ",".join(f"{v:.3f}" for v in tint),
            "wall_thickness": 0.3,
            "lighting": {"sun_azimuth_deg": _uniform(rng, [120.0, 300.0]), "sun_elevation_deg": _uniform(rng, [20.0, 60.0])},
            "walls": {"front": {"index": 0, "openings": openings, "ledges": ledges}},
            "props": [],
            "views": {"photo": _view(rng, draw, width, height, photo)},
            "style": family,
        }
        if rng.random() < float(draw.get("tree_share", 0.3)):
            scene["props"].append(
                {
                    "kind": "tree",
                    "wall": "front",
                    "s": _uniform(rng, [-2.0, width + 2.0]),
                    "d": _uniform(rng, [2.5, 5.0]),
                    "height": _uniform(rng, [3.0, 7.0]),
                    "crown": _uniform(rng, [0.8, 1.6]),
                }
            )
        scenes[f"facade{index + 1:02d}"] = scene
    recipe["scenes"] = scenes
    return recipe
