"""Relief networks on a façade: a fixed metric resolution, tiled prediction, relief turned into depth.

A relief model predicts each pixel's signed offset from the wall plane (metres, recess
positive) on the rectified façade resampled to :data:`~facade3d.synth.relief.METRES_PER_PIXEL`,
in the paper's 304x228 tiles, half-overlapping and blended with tent weights. The façade's size
comes from the sample sheet (``width_m``/``height_m``) or from the control points on it.

The wall plane in the reference camera's frame follows from the rectification: the grid is the
façade rectangle in metres, and the homography from those metres to the photo's normalised
coordinates is, up to scale, ``[e1 e2 O]`` (the plane's axes and a point of it; Zhang 2000).
Each grid pixel's depth is where its ray meets the plane moved by its relief along the normal
(into the wall): the depth stage's usual output, metric, with no scale fit needed. The same plane
places the camera in front of the façade (:func:`camera_on_wall`), which gives a model that reads
depth from reveals its view slopes (:func:`facade3d.synth.relief.view_slopes`).
"""

from __future__ import annotations

from os import PathLike

import cv2
import numpy as np
import torch

from ..grid import FacadeGrid
from ..synth.relief import METRES_PER_PIXEL, view_slopes
from ..tiles import tent_weights, tile_starts
from .fcrn import FCRN, INPUT_SIZE, aligned_size, normalize_input
from .relief_data import pad_to


def scale_from_control_points(pixels: np.ndarray, coordinates: np.ndarray) -> tuple[float, float]:
    """Metres per rectified pixel (x, y) from control points' rectified pixels (n, 2) and ground
    coordinates (n, 3): least squares of d^2 = (mx du)^2 + (my dv)^2 over all pairs, or one
    scale for both axes when the pairs do not tell them apart (two points, or all on a line)."""
    if len(pixels) < 2:
        raise ValueError(f"{len(pixels)} control point(s) on the façade; a metric scale needs 2")
    i, j = np.triu_indices(len(pixels), 1)
    du, dv = np.abs(pixels[i] - pixels[j]).T
    ground = np.linalg.norm(coordinates[i] - coordinates[j], axis=1)
    design = np.column_stack([du**2, dv**2])
    if len(pixels) >= 3 and np.linalg.cond(design) < 1e3:
        squares = np.linalg.lstsq(design, ground**2, rcond=None)[0]
        if (squares > 0).all():
            return float(np.sqrt(squares[0])), float(np.sqrt(squares[1]))
    scale = float(np.sum(ground * np.hypot(du, dv)) / max(np.sum(du**2 + dv**2), 1e-12))
    return scale, scale


def _wall_frame(grid: FacadeGrid, size_m: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The façade rectangle in the reference camera's frame: its axes (3, 2) (right, down), unit
    normal (3,) into the wall and top-left corner (3,), metres, from the grid's homography and ``size_m``."""
    height, width = grid.shape
    mpp = np.array([size_m[0] / width, size_m[1] / height])
    u, v = np.meshgrid(np.linspace(0, width - 1, 5), np.linspace(0, height - 1, 5))
    grid_pixels = np.column_stack([u.ravel(), v.ravel()])
    metres = (grid_pixels + 0.5) * mpp
    normalised = grid.rays(grid_pixels)[:, :2]
    homography, _ = cv2.findHomography(metres, normalised, 0)
    if homography is None:
        raise ValueError("the rectification's homography is degenerate: no wall plane")
    scale = 2.0 / (np.linalg.norm(homography[:, 0]) + np.linalg.norm(homography[:, 1]))
    homography = homography * scale * np.sign(homography[2, 2])  # the wall lies in front of the camera
    left, _, right = np.linalg.svd(homography[:, :2], full_matrices=False)
    axes = left @ right  # the nearest orthonormal pair to the measured axes
    normal = np.cross(axes[:, 0], axes[:, 1])
    origin = homography[:, 2]
    return axes, (normal if normal @ origin > 0 else -normal), origin


def wall_plane(grid: FacadeGrid, size_m: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The façade rectangle's plane in the reference camera's frame: unit normal (3,) pointing into
    the wall and its top-left corner (3,), metres, from the grid's homography and ``size_m``."""
    _, normal, origin = _wall_frame(grid, size_m)
    return normal, origin


def camera_on_wall(grid: FacadeGrid, size_m: tuple[float, float]) -> np.ndarray:
    """The reference camera's centre in façade coordinates (s from the left edge, t up from the
    bottom edge, d out of the wall), metres: the convention of the relief views' ``eye_std``."""
    axes, normal, origin = _wall_frame(grid, size_m)
    return np.array([-origin @ axes[:, 0], size_m[1] + origin @ axes[:, 1], origin @ normal])


def depth_from_relief(grid: FacadeGrid, relief: np.ndarray, size_m: tuple[float, float]) -> np.ndarray:
    """Depth (h, w) float32 metres along the optical axis of grid pixels whose surface lies ``relief``
    (h, w) metres behind the façade plane (NaN where the ray runs parallel to it)."""
    normal, origin = wall_plane(grid, size_m)
    rays = grid.rays()
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (normal @ origin + relief) / (rays @ normal)
    depth[~(depth > 0)] = np.nan
    return depth.astype(np.float32)


def predict_relief(model: FCRN, image: np.ndarray, slopes: np.ndarray | None = None, batch_size: int = 8) -> np.ndarray:
    """Relief (h, w) float32 metres of a façade image (h, w, 3) uint8 at the model's metric resolution:
    304x228 tiles (half-overlapping, a smaller façade padded by reflection as in training) blended with tent weights.
    Each tile is padded to :func:`.fcrn.aligned_size` and the output doubled, so output and façade
    pixels line up as in training (:class:`.relief_data.ReliefCrops`). ``slopes`` (h, w, 2): the view
    slopes, which a model with ``view_slopes`` needs and one without ignores."""
    if not getattr(model, "signed", False):
        raise ValueError("this model predicts depth, not relief: use facade3d.depth.network.predict_depth")
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image must be (h, w, 3) uint8, got {image.dtype} {image.shape}")
    if model.view_slopes:
        if slopes is None or slopes.shape != image.shape[:2] + (2,):
            got = "none" if slopes is None else str(slopes.shape)
            raise ValueError(f"this model reads its camera's view slopes: give (h, w, 2) = {image.shape[:2] + (2,)}, got {got}")
        image = np.concatenate([image.astype(np.float32) / 255.0, slopes.astype(np.float32)], axis=2)
    tile_h, tile_w = INPUT_SIZE
    aligned = aligned_size(INPUT_SIZE)
    height, width = image.shape[:2]
    padded = pad_to(image, INPUT_SIZE)
    offsets = [(top, left) for top in tile_starts(padded.shape[0], tile_h) for left in tile_starts(padded.shape[1], tile_w)]
    weights = tent_weights(tile_h, tile_w)
    total = np.zeros(padded.shape[:2], dtype=np.float32)
    weight = np.zeros(padded.shape[:2], dtype=np.float32)
    device = next(model.parameters()).device
    model.eval()
    with torch.no_grad():
        for k in range(0, len(offsets), batch_size):
            chosen = offsets[k : k + batch_size]
            tiles = np.stack([pad_to(padded[t : t + tile_h, left : left + tile_w], aligned) for t, left in chosen])
            output = model(normalize_input(torch.from_numpy(tiles).permute(0, 3, 1, 2).to(device)))
            output = torch.nn.functional.interpolate(output, size=aligned, mode="bilinear", align_corners=False)
            for (t, left), relief in zip(chosen, output[:, 0, :tile_h, :tile_w].cpu().numpy()):
                total[t : t + tile_h, left : left + tile_w] += weights * relief
                weight[t : t + tile_h, left : left + tile_w] += weights
    return (total / weight)[:height, :width]


def facade_relief(
    model: FCRN, rectified: np.ndarray, size_m: tuple[float, float], grid_shape: tuple[int, int], eye_std: np.ndarray | None = None
) -> np.ndarray:
    """Relief (grid h, w) metres of a rectified façade photo whose rectangle is ``size_m`` (width, height):
    resampled to the model's resolution, predicted, and resampled to the grid. ``eye_std``: the camera
    in façade coordinates (:func:`camera_on_wall`), which a model with view slopes needs."""
    columns = max(1, round(size_m[0] / METRES_PER_PIXEL))
    rows = max(1, round(size_m[1] / METRES_PER_PIXEL))
    shrink = columns * rows < rectified.shape[0] * rectified.shape[1]
    metric = cv2.resize(rectified, (columns, rows), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    if model.view_slopes and eye_std is None:
        raise ValueError("this model reads its camera's view slopes: give the camera's place in front of the façade (eye_std)")
    slopes = view_slopes((rows, columns), size_m, eye_std) if model.view_slopes else None
    relief = predict_relief(model, metric, slopes)
    grid_shrink = grid_shape[0] * grid_shape[1] < rows * columns
    return cv2.resize(relief, grid_shape[::-1], interpolation=cv2.INTER_AREA if grid_shrink else cv2.INTER_LINEAR)


def no_scale_message(path: str | PathLike[str] | None = None) -> str:
    """What to add when a relief model meets a façade of unknown size."""
    return (
        "the façade has no metric scale, which a relief model needs: give its width_m and height_m in the sample sheet, "
        "or at least 2 control points on the wall" + (f" ({path})" if path else "")
    )


#: Relief beyond this (metres) from the wall plane is off the wall: openings, balconies, cornices.
OFF_WALL_M = 0.05


class ReliefErrors:
    """Relief errors summed over predictions: RMSE and MAE (metres) over every pixel with a target
    (``all``), those in recesses (truth > 5 cm: openings, ``recess``) and those off the wall either
    way (``off_wall``), beside the zero-relief baseline's (a flat wall, ``<region>_zero``) on the same pixels."""

    REGIONS = ("all", "recess", "off_wall")

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.counts = dict.fromkeys(self.REGIONS, 0)

    def add(self, prediction: np.ndarray, truth: np.ndarray) -> None:
        """Add a prediction and its truth (same shape, metres; NaN truth = no target)."""
        valid = np.isfinite(truth)
        masks = {"all": valid, "recess": valid & (truth > OFF_WALL_M), "off_wall": valid & (np.abs(truth) > OFF_WALL_M)}
        for region, mask in masks.items():
            for name, values in ((region, prediction[mask] - truth[mask]), (f"{region}_zero", truth[mask])):
                self.sums[f"{name}_sq"] = self.sums.get(f"{name}_sq", 0.0) + float(np.sum(values.astype(np.float64) ** 2))
                self.sums[f"{name}_abs"] = self.sums.get(f"{name}_abs", 0.0) + float(np.sum(np.abs(values)))
            self.counts[region] += int(mask.sum())

    def scores(self) -> dict:
        """``rmse_<region>[_zero]``, ``mae_<region>[_zero]`` and ``pixels_<region>``."""
        scores = {}
        for region, count in self.counts.items():
            for name in (region, f"{region}_zero"):
                scores[f"rmse_{name}"] = (self.sums.get(f"{name}_sq", 0.0) / max(count, 1)) ** 0.5
                scores[f"mae_{name}"] = self.sums.get(f"{name}_abs", 0.0) / max(count, 1)
            scores[f"pixels_{region}"] = count
        return scores


def score_views(model: FCRN, views) -> dict:
    """:class:`ReliefErrors` of ``model`` on whole views (a :class:`.relief_data.ReliefSet`), and their count."""
    errors = ReliefErrors()
    for index in range(len(views)):
        image, truth = views.read(index)
        errors.add(predict_relief(model, image, views.slopes(index) if model.view_slopes else None), truth)
    return {"views": len(views), **errors.scores()}


def score_by_source(model: FCRN, root: str | PathLike[str], part: str) -> dict[str, dict]:
    """:func:`score_views` of each source's views in ``part`` of the relief set under ``root``."""
    from .relief_data import load_relief_set

    sources = sorted(set(load_relief_set(root, part).rows["source"]))
    return {source: score_views(model, load_relief_set(root, part, (source,))) for source in sources}
