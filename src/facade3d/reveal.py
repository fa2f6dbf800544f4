"""An opening's recess depth from the reveal it shows at an angle: one photo, the resected camera.

A window or door whose back face lies ``d`` behind the wall, seen from a camera off its
axis, shows its back face shifted towards the camera's foot on the wall, by ``d / (h + d)``
of the way there (``h`` the camera's distance from the wall): on the sides away from the
camera a strip of reveal appears between the opening's outline on the wall and the back
face's edge (the sides towards the camera hide the back face's edges behind the wall). With
the outline surveyed on the wall plane and the camera resected, each candidate depth
predicts where those far edges appear in the rectified photo; the recess is where they lie
on an image edge. Several depths do (the back face's edge, a frame's inner edge, glazing
bars, a shadow's edge on the reveal): of the strong ones, the one nearest the depth source's
estimate is taken (without one, the first met going inwards, past the smooth reveal), and a
weaker edge up to a frame's width before it is the back face's own edge where the strong one
is the frame's inner edge (frame to glass). The depth source proposes roughly, the edges
measure exactly.

An opening seen square-on shows no reveal: where no far edge moves by ``min_shift_px``
over the depths swept, or no edge stands out of the sweep, there is no measurement and the
depth source's protrusion stays. The segmentation's outline is no substitute for the
survey's: it stops where the reveal looks like wall, which biases the sweep (measured in
docs/results.md).

:func:`with_survey` is the elements stage's use of the survey: the reveal where the stage reads
it, then the back-face points (:func:`facade3d.elements.survey_protrusions`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .camera import PinholeCamera
from .elements import Element, survey_protrusions
from .plane import plane_axes

if TYPE_CHECKING:
    import pandas as pd

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RevealSettings:
    """Settings of :func:`reveal_sweep` and :func:`reveal_depth`: the depths swept (m); how far (image px) a back-face edge must move
    off the outline to count and how far (m on the wall) a peak must lie from it (the outline's own edge,
    within the survey's and the resection's error); the peaks' least prominence (grey levels per pixel across
    the edge) and the share of the most prominent's that makes one strong; a window frame's widest (m);
    how far the chosen edge must stand out of the sweep (its score over the median)."""

    min_depth_m: float = 0.03
    max_depth_m: float = 2.0
    step_m: float = 0.01
    min_shift_px: float = 3.0
    min_contrast: float = 1.5
    min_prominence: float = 0.6
    frame_width_m: float = 0.12
    strong_fraction: float = 0.3
    outline_tolerance_m: float = 0.03
    samples_per_edge: int = 24


@dataclass(frozen=True)
class RevealDepth:
    """A measured recess: its depth (m), the chosen edge strength over the sweep's median
    (``contrast``), and the outline edges whose back-face edge showed (``edges``)."""

    depth_m: float
    contrast: float
    edges: int


def reveal_protrusions(
    elements: list[Element],
    instances: np.ndarray,
    grid,
    image: np.ndarray,
    to_image: Callable[[np.ndarray], np.ndarray],
    camera: PinholeCamera,
    planes: list,
    survey_local: np.ndarray,
    codes: np.ndarray,
    outline_codes=("opening",),
    on_plane_m: float = 0.1,
    link_m: float = 0.6,
    settings: RevealSettings = RevealSettings(),
) -> list[Element]:
    """Elements whose reveal gives their recess (source ``reveal``). Each surveyed opening without back-face
    points (:func:`facade3d.openings.surveyed_openings` on each wall plane, ``on_plane_m`` and ``link_m`` as
    there), seen by ``camera`` (the resected reference photo) in ``image`` (the rectified photo, grey;
    ``to_image`` maps photo pixels to it), is swept (:func:`reveal_sweep`), and its recess (:func:`reveal_depth`,
    the element's depth-source protrusion as the prior) goes to the elements most of whose blob (``instances``
    on the ``grid``) lies inside its outline. Elements without a measurement keep theirs."""
    from .openings import surveyed_openings
    from .resection import rays_plane

    walls = [
        (plane, surveyed_openings(survey_local, codes, plane.centre, plane.normal, outline_codes, on_plane_m, link_m)) for plane in planes
    ]
    walls = [(plane, [o for o in found if o.back_points == 0]) for plane, found in walls]
    if not any(found for _, found in walls):
        return elements
    gradient = image_gradient(image)
    measured: dict[tuple[int, str], RevealDepth | None] = {}
    out = []
    for element in elements:
        v, u = np.nonzero(instances == element.instance)
        rays = grid.rays(np.column_stack([u, v]).astype(np.float64))
        for k, (plane, openings) in enumerate(walls):
            st = (rays_plane(camera, rays, plane) - plane.centre) @ plane_axes(plane.normal).T
            around = [o for o in openings if np.mean(o.contains(st)) >= 0.5]
            if not around:
                continue
            key = (k, around[0].name)
            if key not in measured:
                sweep = reveal_sweep(gradient, to_image, camera, plane.centre, plane.normal, around[0].hull, settings)
                measured[key] = None if sweep is None else reveal_depth(sweep, settings, element.protrusion_m)
            found = measured[key]
            if found is None:
                log.info("%s: the reveal of its surveyed outline %s does not show: depth source kept", element.name, around[0].name)
            else:
                log.info(
                    "%s: the reveal of its surveyed outline %s gives %.3f m (%d far edges, contrast %.1f; depth source: %.3f m)",
                    element.name,
                    around[0].name,
                    found.depth_m,
                    found.edges,
                    found.contrast,
                    element.protrusion_m,
                )
                element = replace(element, protrusion_m=found.depth_m, spread_m=float("nan"), source="reveal")
            break
        out.append(element)
    return out


@dataclass(frozen=True)
class RevealSweep:
    """The sweep of :func:`reveal_sweep`: per candidate depth (m), the showing far edges' strength (grey levels
    per pixel across them, length-weighted; NaN where none shows), how far (m on the wall) they moved inwards,
    and how many show."""

    depths_m: np.ndarray
    score: np.ndarray
    shift_m: np.ndarray
    edges: np.ndarray


def reveal_depth(sweep: RevealSweep, settings: RevealSettings = RevealSettings(), prior_m: float = float("nan")) -> RevealDepth | None:
    """The recess a :func:`reveal_sweep` shows; ``prior_m``, the depth source's estimate, picks among its strong
    edges. None where no edge stands out (the module's docstring)."""
    chosen = _back_face_peak(sweep.score, sweep.shift_m, sweep.depths_m, settings, prior_m)
    if chosen is None:
        return None
    contrast = float(sweep.score[chosen] / np.nanmedian(sweep.score))
    if contrast < settings.min_contrast:
        return None
    return RevealDepth(float(sweep.depths_m[chosen]), contrast, int(sweep.edges[chosen]))


def reveal_sweep(
    gradient: np.ndarray,
    to_image: Callable[[np.ndarray], np.ndarray],
    camera: PinholeCamera,
    centre: np.ndarray,
    normal: np.ndarray,
    outline_st: np.ndarray,
    settings: RevealSettings = RevealSettings(),
) -> RevealSweep | None:
    """The edge strength along the back face's far edges at each candidate depth, for the opening with ``outline_st``
    (k, 2) (s, t) metres on the wall plane through ``centre`` with outward unit ``normal`` (axes of
    :func:`facade3d.plane.plane_axes`), seen by ``camera`` in the image whose :func:`image_gradient` is ``gradient``
    (``to_image`` maps photo pixels (n, 2) to that image's pixels). None where the outline spans no area, lies
    behind the camera, or no far edge ever shows (seen square-on or from afar)."""
    outline = _convex(np.asarray(outline_st, dtype=np.float64))
    if outline is None:
        return None
    axes = plane_axes(normal)
    depths = np.arange(settings.min_depth_m, settings.max_depth_m + settings.step_m / 2, settings.step_m)
    front_px = _project(camera, to_image, centre + outline @ axes)
    if front_px is None:
        return None
    k, m = len(outline), settings.samples_per_edge
    fractions = (np.arange(m) + 0.5) / m * 0.8 + 0.1  # the middle 80 % of each edge: corners blur
    start, end = outline, np.roll(outline, -1, axis=0)
    along = centre + (start[None] + fractions[:, None, None] * (end - start)[None]).reshape(-1, 2) @ axes  # (m k, 3)
    behind = along[None] - depths[:, None, None] * np.asarray(normal, dtype=np.float64)  # (D, m k, 3)
    pixels = _project(camera, to_image, behind.reshape(-1, 3))
    if pixels is None:
        return None
    pixels = pixels.reshape(len(depths), m, k, 2)
    inwards, edge_normal = _inward_offsets(front_px, pixels)  # (D, m, k), (k, 2)
    across = np.einsum("dmkc,kc->dmk", _sample(gradient, pixels), edge_normal)  # signed: one polarity along an edge
    inside = inwards >= 1.0
    shows = (np.median(inwards, axis=1) >= settings.min_shift_px) & (inside.mean(axis=1) >= 0.5)  # (D, k)
    if not shows.any():
        return None
    per_edge = np.abs(np.where(inside, across, 0.0).sum(axis=1)) / np.maximum(inside.sum(axis=1), 1)  # (D, k)
    weights = np.where(shows, np.linalg.norm(np.roll(front_px, -1, axis=0) - front_px, axis=1)[None], 0.0)
    return RevealSweep(
        depths,
        _weighted_mean(per_edge, weights),
        _weighted_mean(_edge_shift_m(camera, centre, normal, outline, axes, depths), weights),
        shows.sum(axis=1),
    )


def image_gradient(gray: np.ndarray, sigma_px: float = 1.0) -> np.ndarray:
    """(h, w, 2) x and y derivatives of a grey image (any scale) after a Gaussian blur of ``sigma_px``."""
    image = cv2.GaussianBlur(np.asarray(gray, dtype=np.float32), (0, 0), sigma_px)
    return np.stack([cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=3)], axis=-1) / 8.0


def _back_face_peak(
    score: np.ndarray, shift_m: np.ndarray, depths_m: np.ndarray, settings: RevealSettings, prior_m: float = float("nan")
) -> int | None:
    """The depth index of the back face's edge in the sweep's ``score`` (at ``depths_m``): of the peaks whose
    prominence reaches ``strong_fraction`` of the most prominent's, the one nearest ``prior_m`` (the depth
    source's estimate), or without one the first (going inwards, the first strong edge after the smooth reveal;
    glazing bars and mullions lie further in), unless a weaker peak before it lies within a window frame's
    width (``frame_width_m`` of shift on the wall) — then that strong edge is the frame's inner edge (frame to
    glass) and the peak just before it the back face's own (those further out lie on the reveal). Peaks need
    ``min_prominence``; an end of the sweep is none. None without peaks."""
    peaks, prominence = peak_prominences(np.where(np.isfinite(score), score, np.nanmin(score)))
    keep = (prominence >= settings.min_prominence) & (shift_m[peaks] > settings.outline_tolerance_m)
    peaks, prominence = peaks[keep], prominence[keep]
    if not len(peaks):
        return None
    strong = np.flatnonzero(prominence >= settings.strong_fraction * prominence.max())
    if np.isfinite(prior_m):  # the strong edge nearest the depth source's estimate
        strong = int(strong[np.argmin(np.abs(depths_m[peaks[strong]] - prior_m))])
    else:
        strong = int(strong[0])
    reference = shift_m[peaks[strong]]
    framed = [i for i in range(strong) if reference - shift_m[peaks[i]] <= settings.frame_width_m]
    if framed:
        return int(peaks[framed[-1]])
    return int(peaks[strong])


def peak_prominences(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The local maxima of a 1D array (a plateau's middle; the ends are none) and their prominences: the height
    over the higher of the two lowest points between the peak and a higher one on each side (or the end).
    What ``scipy.signal.find_peaks`` gives, without importing scipy.signal (a second per job)."""
    values = np.asarray(values, dtype=np.float64)
    change = np.flatnonzero(np.diff(values) != 0) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(values)]]) - 1
    level = values[starts]
    inner = np.arange(1, len(starts) - 1)
    top = inner[(level[inner] > level[inner - 1]) & (level[inner] > level[inner + 1])]
    peaks = (starts[top] + ends[top]) // 2
    prominences = np.empty(len(peaks))
    for j, (peak, height) in enumerate(zip(peaks, values[peaks])):
        higher_left = np.flatnonzero(values[:peak] > height)
        higher_right = np.flatnonzero(values[peak + 1 :] > height)
        left = values[higher_left[-1] + 1 if len(higher_left) else 0 : peak + 1].min()
        right = values[peak : peak + 1 + (higher_right[0] if len(higher_right) else len(values))].min()
        prominences[j] = height - max(left, right)
    return peaks, prominences


def _edge_shift_m(camera, centre, normal, outline, axes, depths) -> np.ndarray:
    """(D, k) how far (m, on the wall) each outline edge's back-face edge moves inwards at each depth: a point d
    behind the wall point P appears d / (h + d) of the way from P to the camera's foot on the wall."""
    height = float((camera.center - centre) @ normal)
    foot = (camera.center - centre) @ axes.T
    middle = (outline + np.roll(outline, -1, axis=0)) / 2
    edges = np.roll(outline, -1, axis=0) - outline
    inwards = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1, keepdims=True)  # CCW: left
    return ((foot - middle) * inwards).sum(axis=1)[None] * (depths / (height + depths))[:, None]


def _weighted_mean(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Row-wise weighted mean of (D, k) values; NaN where a row's weights are all zero."""
    total = weights.sum(axis=1)
    return np.where(total > 0, (values * weights).sum(axis=1) / np.where(total > 0, total, 1.0), np.nan)


def _convex(outline: np.ndarray) -> np.ndarray | None:
    """The convex hull (counter-clockwise) of (n, 2) points; None when it spans no area."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(outline)
    except (QhullError, ValueError):
        return None
    return outline[hull.vertices]


def _project(camera: PinholeCamera, to_image: Callable[[np.ndarray], np.ndarray], points: np.ndarray) -> np.ndarray | None:
    pixels, z = camera.project(points)
    if not (z > 0).all():
        return None
    return np.asarray(to_image(pixels), dtype=np.float64)


def _inward_offsets(front_px: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far (px) each sample (D, m, k, 2) lies inside the projected outline (k, 2) convex polygon
    (its distance to the nearest edge's line, negative outside), and each edge's unit normal."""
    edges = np.roll(front_px, -1, axis=0) - front_px
    normals = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1, keepdims=True)
    centroid = front_px.mean(axis=0)
    normals *= np.sign(np.einsum("kc,kc->k", centroid - front_px, normals))[:, None]  # pointing inwards
    offsets = np.einsum("dmkc,jc->dmkj", pixels, normals) - np.einsum("jc,jc->j", front_px, normals)
    return offsets.min(axis=-1), normals


def _sample(gradient: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Bilinear samples (..., 2) of the (h, w, 2) gradient at pixels (..., 2); zero outside."""
    from scipy.ndimage import map_coordinates

    rows_cols = pixels.reshape(-1, 2)[:, ::-1].T
    channels = [map_coordinates(gradient[..., c], rows_cols, order=1, mode="constant", cval=0.0) for c in range(2)]
    return np.stack(channels, axis=-1).reshape(pixels.shape)


def with_survey(
    elements: list[Element],
    instances: np.ndarray,
    grid,
    rectification,
    resection: dict,
    survey: pd.DataFrame,
    registration: dict,
    rectified: np.ndarray | None = None,
) -> list[Element]:
    """Elements with what the survey measures of them: the recess of each outlined opening read from its
    reveal in ``rectified`` (the rectified photo, grey (h, w), over the full-size ``rectification``;
    None: not read; :func:`facade3d.reveal.reveal_protrusions`), then the back-face points'
    (:func:`~facade3d.elements.survey_protrusions`), which take precedence. ``resection`` is a ``resection.json`` record,
    ``survey`` the survey table (:func:`facade3d.survey.read_survey`), ``registration`` the
    configuration's ``registration`` section (outline codes and the outlines' tolerances)."""
    from .crs import LocalOrigin
    from .resection import load_resection

    camera, planes = load_resection(resection)
    origin = LocalOrigin(tuple(float(resection["local_origin"][k]) for k in "ENH"))
    survey_local, codes = origin.to_local(survey[["E", "N", "H"]].to_numpy()), survey["code"].to_numpy()
    outline_codes = registration["outline_codes"]
    if rectified is not None:
        from .openings import outline_on_plane_m

        elements = reveal_protrusions(
            elements,
            instances,
            grid,
            rectified,
            lambda pixels: rectification.photo_to_rectified(grid.reference, pixels),
            camera,
            planes,
            survey_local,
            codes,
            outline_codes,
            outline_on_plane_m(registration["relief_inlier_m"]),
            registration["outline_link_m"],
        )
    return survey_protrusions(elements, instances, grid, camera, planes, survey_local, codes, outline_codes)
