"""Rectified metric views with exact relief: the training data of relief networks.

A relief view is a façade's wall rectangle seen from an oblique camera and resampled onto the
wall plane at a fixed ``metres_per_pixel``: pixel (i, j) shows what the camera's ray through the
wall point at its centre hits (s from the left edge, t down from the top edge), and its relief is
that surface point's signed offset from the wall plane in metres, recess positive (into the
wall), proud negative; NaN where the ray meets no façade surface (sky, ground, a tree or a car in
front). It is what the workflow's rectified photo resampled to the same resolution shows.

Two kinds of façade:

- synthetic scenes (:mod:`.scene`) of the demo's recipe and of the generalization recipe's styles;
- real labelled photos (CMP, LabelMeFacade) made 3D by :func:`photo_facade`: windows, doors and
  shops recessed by a drawn depth, sills, cornices, mouldings and pillars proud, balconies out,
  textured with the photo itself and lit by a drawn sun with cast shadows.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy import ndimage

from ..classes import ETRIMS, ClassScheme
from ..exchange import atomic_path, write_npy, write_png
from .render import SKY_HORIZON, Lighting, sunlit, to_srgb

log = logging.getLogger(__name__)

#: The resolution relief networks see (and the workflow resamples rectified façades to).
METRES_PER_PIXEL = 0.04

#: Relief ranges (metres, recess positive) of each class of a real label scheme: drawn once per façade
#: (a building's one window construction), or per opening on a share of the façades (:func:`photo_facade`).
CLASS_RELIEF_M = {
    "window": (0.10, 0.60),
    "door": (0.10, 0.60),
    "shop": (0.10, 0.50),
    "blind": (-0.05, -0.02),
    "sill": (-0.12, -0.04),
    "molding": (-0.08, -0.02),
    "deco": (-0.08, -0.02),
    "cornice": (-0.40, -0.12),
    "pillar": (-0.25, -0.05),
    "balcony": (-1.40, -0.80),
}
#: Classes with no façade surface: rays pass through (sky, the background beyond the façade).
NO_SURFACE = {"sky", "background"}
#: Classes in front of the wall or beside it whose relief is not the façade's: on the wall plane, no target.
NOT_FACADE = {"car", "vegetation", "pavement", "road", "various", "void"}
#: The façade classes of the synthetic scenes (ETRIMS): only their hits carry a relief target.
FACADE_CLASSES = tuple(ETRIMS.index(name) for name in ("building", "door", "window"))
#: Classes whose elements draw their own depth on the façades that draw one per opening.
PER_OPENING_CLASSES = ("window", "door", "shop")
#: Recess beyond which a target is clipped (a hollow window's room is "deep", not a measured relief).
MAX_RELIEF_M = 2.5


@dataclass(frozen=True)
class ReliefView:
    """image : (h, w, 3) uint8 sRGB; relief : (h, w) float32 metres (NaN = no target)."""

    image: np.ndarray
    relief: np.ndarray


def _pixel_centres(shape: tuple[int, int], size_m: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Façade coordinates of a (h, w) = ``shape`` view's pixel centres over a ``size_m`` (width, height)
    wall rectangle: s (w,) from the left, t (h,) up from the bottom."""
    rows, columns = shape
    s = (np.arange(columns) + 0.5) * (size_m[0] / columns)
    t = size_m[1] - (np.arange(rows) + 0.5) * (size_m[1] / rows)
    return s, t


def wall_points(width_m: float, height_m: float, metres_per_pixel: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre façade coordinates (s, t) (h, w) of a view: s from the left, t up from the bottom."""
    shape = (max(1, round(height_m / metres_per_pixel)), max(1, round(width_m / metres_per_pixel)))
    return np.meshgrid(*_pixel_centres(shape, (width_m, height_m)))


def view_slopes(shape: tuple[int, int], size_m: tuple[float, float], eye_std: np.ndarray) -> np.ndarray:
    """How obliquely the camera at ``eye_std`` (façade s, t up, d) sees each pixel of a (h, w) = ``shape``
    view of a ``size_m`` (width, height) wall rectangle: (h, w, 2) float32, the ray's offset along the wall
    (right, down) per metre of distance from it. A recess d deep shows d times these of its reveal, which is
    what makes its depth readable from the image."""
    s, t = _pixel_centres(shape, size_m)
    eye_s, eye_t, distance = (float(v) for v in eye_std)
    if not distance > 0:
        raise ValueError(f"the camera must be in front of the wall (distance {distance} m)")
    right = np.broadcast_to((s - eye_s) / distance, shape)
    down = np.broadcast_to(((eye_t - t) / distance)[:, None], shape)
    return np.stack([right, down], axis=-1).astype(np.float32)


def draw_eye(rng: np.random.Generator, width_m: float, height_m: float) -> np.ndarray:
    """A camera centre in façade coordinates (s, t, d): street level or an upper floor across the
    street, yawed up to 40 degrees, far enough for a 60-degree lens to take in the façade."""
    yaw = np.radians(rng.uniform(-40.0, 40.0))
    distance = max(width_m, height_m * 4 / 3) / (2 * np.tan(np.radians(30.0))) * rng.uniform(0.8, 1.4)
    eye_t = rng.uniform(1.4, 2.0) if rng.random() < 0.7 else rng.uniform(0.3, 0.8) * height_m
    return np.array([width_m / 2 + distance * np.sin(yaw), eye_t, distance * np.cos(yaw)])


def draw_lighting(rng: np.random.Generator) -> Lighting:
    """A sun in front of a façade whose outward normal is -y (azimuth 200-340 degrees)."""
    return Lighting(
        sun_azimuth_deg=float(rng.uniform(200.0, 340.0)),
        sun_elevation_deg=float(rng.uniform(15.0, 65.0)),
        ambient=float(rng.uniform(0.3, 0.6)),
    )


def scene_view(scene, eye_std: np.ndarray, metres_per_pixel: float, rng: np.random.Generator) -> ReliefView:
    """The relief view of a synthetic scene's front wall from ``eye_std`` (façade s, t, d)."""
    from .render import Renderer

    wall = scene.walls["front"]
    s, t = wall_points(wall.width, wall.height, metres_per_pixel)
    renderer = Renderer(scene.mesh, scene.lighting, seed=int(rng.integers(1 << 30)))
    eye = wall.point(*eye_std)
    directions = wall.point(s, t).reshape(-1, 3) - eye
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hit_t, ids, normals = renderer.cast(eye, directions)
    radiance = renderer.radiance(eye, directions, hit_t, ids, normals)
    hits = np.isfinite(hit_t)
    relief = np.full(len(hit_t), np.nan)
    points = eye + hit_t[hits, None] * directions[hits]
    relief[hits] = -wall.to_facade(points)[:, 2]
    relief[hits & ~np.isin(scene.mesh.classes[np.where(hits, ids, 0)], FACADE_CLASSES)] = np.nan
    image = to_srgb(radiance.reshape(s.shape + (3,)) * scene.lighting.exposure, rng)
    return ReliefView(image, np.clip(relief, -MAX_RELIEF_M, MAX_RELIEF_M).reshape(s.shape).astype(np.float32))


@dataclass(frozen=True)
class PhotoFacade:
    """A labelled photo made 3D: relief (h, w) metres per photo pixel (NaN = no surface), which
    pixels carry a target, and the photo's size on the wall."""

    photo: np.ndarray
    relief: np.ndarray
    target: np.ndarray
    width_m: float
    height_m: float


def photo_facade(
    photo: np.ndarray,
    labels: np.ndarray,
    scheme: ClassScheme,
    rng: np.random.Generator,
    max_size_m: tuple[float, float] = (16.0, 12.0),
    recess_m: dict | None = None,
    per_opening_share: float = 0.0,
) -> PhotoFacade:
    """Relief drawn from a labelled photo's classes (:data:`CLASS_RELIEF_M`): one depth per class and
    façade with a few centimetres per element, or on ``per_opening_share`` of the façades a depth per
    opening (so that telling one window's depth from its neighbour's pays); ``recess_m`` replaces
    classes' ranges (e.g. deeper doors). The photo's size from its windows (0.9-1.5 m wide).
    A façade larger than ``max_size_m`` (width, height) is cut to a part of it that size at a random place."""
    names = np.array(scheme.names)[labels]
    relief = np.zeros(labels.shape, dtype=np.float32)
    per_opening = per_opening_share > 0 and rng.random() < per_opening_share  # no draw at 0: the shipped v1's stream
    ranges = {**CLASS_RELIEF_M, **{name: tuple(pair) for name, pair in (recess_m or {}).items()}}
    for name, (low, high) in ranges.items():
        mine = names == name
        if not mine.any():
            continue
        components, count = ndimage.label(mine)
        if per_opening and name in PER_OPENING_CLASSES:
            depths = rng.uniform(low, high, count)
        else:
            depths = np.clip(rng.uniform(low, high) + rng.normal(0.0, 0.02, count), min(low, high) - 0.02, max(low, high) + 0.02)
        relief[mine] = np.concatenate([[0.0], depths])[components[mine]]
    relief[np.isin(names, list(NO_SURFACE))] = np.nan
    target = np.isfinite(relief) & ~np.isin(names, list(NOT_FACADE))
    windows, count = ndimage.label(names == "window")
    widths = [s[1].stop - s[1].start for s in ndimage.find_objects(windows)] if count else []
    if widths:
        metres_per_pixel = rng.uniform(0.9, 1.5) / float(np.median(widths))
    else:
        metres_per_pixel = rng.uniform(8.0, 25.0) / labels.shape[1]
    metres_per_pixel = float(np.clip(metres_per_pixel, 5.0 / labels.shape[1], 40.0 / labels.shape[1]))
    rows, columns = (min(n, max(1, round(size / metres_per_pixel))) for n, size in zip(labels.shape, max_size_m[::-1]))
    top, left = int(rng.integers(0, labels.shape[0] - rows + 1)), int(rng.integers(0, labels.shape[1] - columns + 1))
    part = np.s_[top : top + rows, left : left + columns]
    return PhotoFacade(photo[part], relief[part], target[part], columns * metres_per_pixel, rows * metres_per_pixel)


def _heightfield(facade: PhotoFacade, mesh_mpp: float):
    """Triangles of the photo façade's relief on a grid of ``mesh_mpp`` (world x = s, z = t, y = -d = relief)."""
    s, t = wall_points(facade.width_m, facade.height_m, mesh_mpp)
    rows, columns = s.shape
    relief = cv2.resize(facade.relief, (columns, rows), interpolation=cv2.INTER_NEAREST)
    vertices = np.column_stack([s.ravel(), np.nan_to_num(relief).ravel(), t.ravel()])
    index = np.arange(rows * columns).reshape(rows, columns)
    a, b, c, d = index[:-1, :-1], index[:-1, 1:], index[1:, :-1], index[1:, 1:]
    solid = np.isfinite(relief)
    keep = (solid[:-1, :-1] & solid[:-1, 1:] & solid[1:, :-1] & solid[1:, 1:]).ravel()
    triangles = np.concatenate(
        [np.column_stack([a.ravel(), c.ravel(), b.ravel()])[keep], np.column_stack([b.ravel(), c.ravel(), d.ravel()])[keep]]
    )
    return vertices, triangles


def photo_view(
    facade: PhotoFacade, eye_std: np.ndarray, metres_per_pixel: float, lighting: Lighting, rng: np.random.Generator
) -> ReliefView:
    """The relief view of a photo façade from ``eye_std``: the photo as albedo, shaded by the sun with
    cast shadows and sky light so that the sunlit wall keeps the photo's own colour."""
    import open3d as o3d

    vertices, triangles = _heightfield(facade, metres_per_pixel)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(triangles.astype(np.uint32)))
    s, t = wall_points(facade.width_m, facade.height_m, metres_per_pixel)
    eye = np.array([eye_std[0], -eye_std[2], eye_std[1]])  # façade (s, t, d) -> world (x, y = -d, z = t)
    directions = np.column_stack([s.ravel(), np.zeros(s.size), t.ravel()]) - eye
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hit_t, normals = np.full(len(directions), np.inf), np.zeros_like(directions)
    for jitter in (0.0, 1e-4):  # rays that slip between two triangles' shared edge are cast again, nudged
        again = ~np.isfinite(hit_t)
        nudged = directions[again] + jitter * np.array([0.577, 0.0, 0.577])
        rays = np.hstack([np.broadcast_to(eye, nudged.shape), nudged]).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))
        hit_t[again] = hit["t_hit"].numpy() * np.linalg.norm(nudged, axis=1)
        normals[again] = hit["primitive_normals"].numpy()
    hits = np.isfinite(hit_t)
    points = eye + np.where(hits, hit_t, 0.0)[:, None] * directions
    height, width = facade.relief.shape
    column = points[:, 0] / facade.width_m * width - 0.5
    row = (facade.height_m - points[:, 2]) / facade.height_m * height - 0.5
    maps = (column.reshape(s.shape).astype(np.float32), row.reshape(s.shape).astype(np.float32))
    albedo = (cv2.remap(facade.photo, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1, 3) / 255.0) ** 2.2
    target = cv2.remap(facade.target.astype(np.uint8), *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT).ravel() > 0
    normals[np.einsum("ij,ij->i", normals, directions) > 0] *= -1
    sun = lighting.direction
    lambert = np.clip(normals @ sun, 0.0, None)
    lit = sunlit(scene, points, normals, sun, hits & (lambert > 0))
    wall_lambert = max(float(np.array([0.0, -1.0, 0.0]) @ sun), 0.05)
    shade = lighting.ambient + (1 - lighting.ambient) * lambert * lit / wall_lambert
    linear = np.where(hits[:, None], albedo * shade[:, None], SKY_HORIZON)
    relief = np.where(hits & target, points[:, 1], np.nan)  # world y = -d = relief
    image = to_srgb(linear.reshape(s.shape + (3,)) * (lighting.exposure / 1.25), rng)
    return ReliefView(image, np.clip(relief, -MAX_RELIEF_M, MAX_RELIEF_M).reshape(s.shape).astype(np.float32))


def write_view(outdir: Path, name: str, view: ReliefView) -> dict:
    """Write a view as ``images/<name>.png`` and ``relief/<name>.npy`` (float16); its index row."""
    write_png(outdir / "images" / f"{name}.png", view.image)
    write_npy(outdir / "relief" / f"{name}.npy", view.relief.astype(np.float16))
    return {
        "id": name,
        "image": f"images/{name}.png",
        "relief": f"relief/{name}.npy",
        "width_px": view.image.shape[1],
        "height_px": view.image.shape[0],
    }


def write_index(outdir: Path, rows: list[dict]) -> pd.DataFrame:
    """The set's ``index.csv`` (one row per view), written atomically."""
    index = pd.DataFrame(rows)
    with atomic_path(outdir / "index.csv") as tmp:
        index.to_csv(tmp, index=False, lineterminator="\n")
    return index


def synthetic_relief_views(outdir: str | PathLike[str], items: range, seed: int, generator: dict | None = None) -> list[dict]:
    """Relief views of random synthetic façades ``items`` (:func:`.training.random_spec`, or drawn from
    ``generator`` as :func:`.training.generator_spec`), one oblique view each; their index rows."""
    from .scene import build_scene
    from .training import GENERATOR_SEED_STRIDE, generator_spec, random_spec

    outdir = Path(outdir)
    source = "synthetic" if generator is None else "synthetic_variety"
    rows = []
    for i in items:
        rng = np.random.default_rng([seed, i, 31])
        if generator is None:
            spec, _ = random_spec(np.random.default_rng([seed, i]))
        else:
            spec, _ = generator_spec(generator, seed * GENERATOR_SEED_STRIDE + i, (640, 480))
        scene = build_scene(f"relief{i:05d}", spec)
        wall = scene.walls["front"]
        eye = draw_eye(rng, wall.width, wall.height)
        view = scene_view(scene, eye, METRES_PER_PIXEL, rng)
        name = f"{source}_{i:05d}"
        rows.append(
            {
                **write_view(outdir, name, view),
                "source": source,
                "item": name,
                "width_m": wall.width,
                "height_m": wall.height,
                "eye_std": ",".join(f"{v:.3f}" for v in eye),
            }
        )
    return rows


def photo_relief_views(
    outdir: str | PathLike[str],
    layout: str,
    data_root: str | PathLike[str],
    views: dict[str, int],
    seed: int,
    shard: tuple[int, int] = (0, 1),
    relief: dict | None = None,
) -> list[dict]:
    """Relief views of a real labelled dataset (``layout`` of :func:`facade3d.segment.datasets.load_split`):
    ``views[part]`` views of every photo of each split part (train, val, test), each with its own drawn
    relief, camera and sun; their index rows (with the part). ``shard`` (k, n): every n-th photo from the k-th.
    ``relief``: :func:`photo_facade`'s ``recess_m`` and ``per_opening_share``."""
    from ..segment.datasets import DATA_FOLDERS, load_split, read_sample

    outdir = Path(outdir)
    rows = []
    parts = load_split(layout, Path(data_root) / DATA_FOLDERS[layout], seed)
    for part, count in views.items():
        for record in parts[part][shard[0] :: shard[1]]:
            photo, labels = read_sample(record)
            for k in range(count):
                rng = np.random.default_rng([seed, k, *record.name.encode()])
                facade = photo_facade(photo, labels, record.scheme, rng, **(relief or {}))
                eye = draw_eye(rng, facade.width_m, facade.height_m)
                view = photo_view(facade, eye, METRES_PER_PIXEL, draw_lighting(rng), rng)
                name = f"{layout}_{record.name}_{k}"
                rows.append(
                    {
                        **write_view(outdir, name, view),
                        "source": layout,
                        "item": record.name,
                        "part": part,
                        "width_m": facade.width_m,
                        "height_m": facade.height_m,
                        "eye_std": ",".join(f"{v:.3f}" for v in eye),
                    }
                )
        log.info("relief views of %s %s, shard %d/%d: done", layout, part, shard[0] + 1, shard[1])
    return rows


def _run(task: tuple) -> list[dict]:
    function, args = task
    return function(*args)


def generate_relief_set(
    outdir: str | PathLike[str],
    data_root: str | PathLike[str] | None,
    seed: int,
    synthetic: int,
    variety: int,
    generator: dict | None,
    photo_views: dict[str, int],
    real: tuple[str, ...] = ("cmp", "labelmefacade"),
    processes: int = 2,
    photo_relief: dict | None = None,
) -> pd.DataFrame:
    """Render a relief training set into ``outdir`` (``images/``, ``relief/``, ``index.csv`` with each
    view's source, item and split part); returns the index.

    synthetic, variety : façades of the demo's recipe and of ``generator`` (cut 80/10/10 by name);
    photo_views : views per photo of each split part of the ``real`` datasets under ``data_root``;
    photo_relief : how their relief is drawn (:func:`photo_facade`'s ``recess_m``, ``per_opening_share``).
    Same arguments, same files; ``processes`` workers render side by side.
    """
    import multiprocessing

    from ..splits import split

    outdir = Path(outdir)
    for sub in ("images", "relief"):
        (outdir / sub).mkdir(parents=True, exist_ok=True)
    tasks = []
    for count, recipe in ((synthetic, None), (variety, generator)):
        for chunk in np.array_split(np.arange(count), max(1, processes * 4)):
            if len(chunk):
                tasks.append((synthetic_relief_views, (outdir, range(int(chunk[0]), int(chunk[-1]) + 1), seed, recipe)))
    for layout in real if data_root is not None else ():
        for part, views in photo_views.items():
            shards = max(1, processes * 4)
            tasks += [
                (photo_relief_views, (outdir, layout, data_root, {part: views}, seed, (k, shards), photo_relief)) for k in range(shards)
            ]
    with multiprocessing.get_context("fork").Pool(processes) as pool:  # spawn would re-run a Snakemake script
        rows = [row for rows in pool.imap_unordered(_run, tasks) for row in rows]
    synthetic_rows = [r for r in rows if "part" not in r]
    parts = split([r["id"] for r in synthetic_rows], seed)
    part_of = {name: part for part, names in parts.items() for name in names}
    for row in synthetic_rows:
        row["part"] = part_of[row["id"]]
    return write_index(outdir, sorted(rows, key=lambda r: r["id"]))
