"""Deviation of a facade model from the survey (the paper's evaluation) and from a true mesh.

Measures, per model vertex (metres):

- ``distance_to_survey_m`` — the paper's measure: the distance to the nearest
  survey point of the facade (CloudCompare's nearest-neighbour cloud-to-cloud
  distance; scipy ``cKDTree``). Unsigned. Between survey points it cannot fall
  below the distance to the nearest one, so a perfect model of a wall surveyed
  on a grid of spacing g still averages ~0.38 g (0.38 m on the demo's 1 m
  grid): compare models with each other (or with the baseline), not with zero.
- ``signed_distance_to_truth_m`` — where a true mesh exists: the distance to
  the closest point on it, signed by the normal of the closest face,
  n = (b - a) x (c - a) of its vertices (a, b, c) in file order: positive where
  (vertex - closest point) . n >= 0, i.e. in front of the surface, in the air
  outside the building for a mesh whose faces are wound outwards (the
  synthetic campaign's are). Where several faces are closest (the closest
  point on an edge or a corner) the one the vertex is most in front of
  decides; a vertex level with it (within ``LEVEL_M``, e.g. beside it beyond a
  free edge) counts as in front. The true mesh is open (walls, reveals,
  ground), so open3d's inside/outside test (``compute_signed_distance``) is not
  used. open3d's ``RaycastingScene.compute_closest_points`` (float32) gives a
  first closest face; as it is millimetres off on long, thin faces (4.9 mm on
  the demo's 7 m x 1 cm arch fan triangles), every face that can be as close
  is then measured in float64 (``trimesh.triangles.closest_point``).

Coordinates: model vertices are local (campaign CRS minus a
:class:`~facade3d.crs.LocalOrigin`, float32 or float64); survey points and the
true mesh are absolute campaign coordinates (double). The origin is subtracted
in float64 first; open3d's float32 sees coordinates further centred on the
model's centroid, and the distances are taken in float64.

The facade's survey points: those within ``survey_plane_distance_m`` of the
model's plane (least-squares plane of its wall vertices, or of every vertex)
whose projection onto that plane lies inside the model's extent on it grown by
``survey_margin_m``; optionally only some survey codes. Points of a
neighbouring wall beyond the corner are thereby left out.

Baseline (the paper's "previous workflow", its Figures 17/18 b): a surface
interpolated from the survey points alone. Each model vertex keeps its
coordinates (s, t) on the model's plane (the rectified facade grid); its
offset d from the plane is interpolated from the survey points' offsets
(``scipy.interpolate.griddata``, linear inside their convex hull on the plane,
the nearest survey point's offset outside it). It is evaluated the same way as
the model.

Colour scale (the paper's, CloudCompare's default): blue < green < yellow <
red, linear in |value| from 0 (blue) through 1/3 (green) and 2/3 (yellow) to
the scale's maximum (red; larger values red too). The maximum is
``scale_max_m`` when set, else the 95th percentile of the model's coloured
measure; it is recorded in deviation.json and in the PLY's comments.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from os import PathLike

import numpy as np
import pandas as pd

from .crs import LocalOrigin
from .exchange import atomic_path, with_ply_names
from .plane import fit_plane

log = logging.getLogger(__name__)

#: The colour scale's stops (RGB), evenly spaced from 0 to the scale's maximum.
SCALE_COLOURS = ((0, 0, 255), (0, 255, 0), (255, 255, 0), (255, 0, 0))
SCALE_NAMES = ("blue", "green", "yellow", "red")
STATISTICS = ("count", "mean_m", "rms_m", "median_m", "p95_m", "max_m")
MEASURES = {
    "to_survey": "distance_to_survey_m",
    "to_truth": "signed_distance_to_truth_m",
}
DEGENERATE_AREA_M2 = 1e-12  # faces below this area have no normal and are left out
TIE_M = 1e-9  # faces this much further than the closest one are equally close (an edge, a corner)
LEVEL_M = 1e-5  # a vertex this close to the closest face's plane counts as in front (float32 models)


@dataclass(frozen=True)
class DeviationSettings:
    """Settings of :func:`evaluate_facade` (the ``deviation`` config section).

    survey_plane_distance_m : survey points further from the model's plane are not the facade's.
    survey_margin_m : how far beyond the model's extent on its plane survey points still count.
    survey_codes : survey codes to compare with (empty: every code).
    scale_max_m : the colour scale's maximum, metres; None: the 95th percentile of the measure.
    colour_by : "to_survey" (the paper's) or "to_truth" (needs a true mesh).
    baseline : also evaluate the survey-only surface (the paper's previous workflow).
    histogram_bins : bins of each histogram.
    """

    survey_plane_distance_m: float = 1.0
    survey_margin_m: float = 0.5
    survey_codes: tuple[str, ...] = ()
    scale_max_m: float | None = None
    colour_by: str = "to_survey"
    baseline: bool = True
    histogram_bins: int = 40

    def __post_init__(self) -> None:
        if self.colour_by not in MEASURES:
            raise ValueError(f"colour_by must be one of {', '.join(MEASURES)}, got {self.colour_by!r}")
        if self.scale_max_m is not None and not self.scale_max_m > 0:
            raise ValueError(f"scale_max_m must be positive or None, got {self.scale_max_m}")
        if self.survey_plane_distance_m <= 0 or self.survey_margin_m < 0 or self.histogram_bins < 1:
            raise ValueError("survey_plane_distance_m must be > 0, survey_margin_m >= 0 and histogram_bins >= 1")
        object.__setattr__(self, "survey_codes", tuple(self.survey_codes))


def _points(points, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (n, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError(f"{name} contain non-finite coordinates")
    return points


# --- distances -------------------------------------------------------------------------------


def facade_survey_mask(
    vertices: np.ndarray,
    survey: np.ndarray,
    origin: LocalOrigin,
    plane_distance_m: float = 1.0,
    margin_m: float = 0.5,
    wall: np.ndarray | None = None,
) -> np.ndarray:
    """Which survey points (m,) bool belong to the facade the model shows (see the module notes).

    vertices : (n, 3) float, local metres; survey : (m, 3) float, campaign metres;
    wall : (n,) bool, the vertices the plane is fitted to (default every vertex).
    """
    vertices = _points(vertices, "model vertices")
    local = origin.to_local(_points(survey, "survey points"))
    centre, axes = fit_plane(vertices if wall is None else vertices[np.asarray(wall, dtype=bool)])
    flat = (vertices - centre) @ axes[:2].T
    survey_flat = (local - centre) @ axes.T
    low, high = flat.min(axis=0) - margin_m, flat.max(axis=0) + margin_m
    inside = ((survey_flat[:, :2] >= low) & (survey_flat[:, :2] <= high)).all(axis=1)
    return inside & (np.abs(survey_flat[:, 2]) <= plane_distance_m)


def distance_to_survey(vertices: np.ndarray, survey: np.ndarray, origin: LocalOrigin) -> np.ndarray:
    """Distance (n,) float64, metres, of each vertex to its nearest survey point (the paper's measure).

    vertices : (n, 3) float, local metres; survey : (m, 3) float, campaign metres (m >= 1).
    """
    from scipy.spatial import cKDTree

    vertices = _points(vertices, "model vertices")
    local = origin.to_local(_points(survey, "survey points"))
    if not len(local):
        raise ValueError("no survey points to measure the model against")
    return cKDTree(local).query(vertices)[0]


def signed_distance_to_mesh(vertices: np.ndarray, mesh_vertices: np.ndarray, triangles: np.ndarray, origin: LocalOrigin) -> np.ndarray:
    """Signed distance (n,) float64, metres, of each vertex to a triangle mesh (sign: module notes).

    vertices : (n, 3) float, local metres; mesh_vertices : (k, 3) float, campaign metres;
    triangles : (t, 3) int indices into mesh_vertices, wound with normals pointing out of the building.
    """
    import open3d as o3d
    import trimesh

    vertices = _points(vertices, "model vertices")
    mesh_local = origin.to_local(_points(mesh_vertices, "mesh vertices"))
    triangles = np.asarray(triangles, dtype=np.int64)
    if triangles.ndim != 2 or triangles.shape[1] != 3 or not len(triangles):
        raise ValueError(f"triangles must be (t, 3) with t > 0, got {triangles.shape}")
    if triangles.min() < 0 or triangles.max() >= len(mesh_local):
        raise ValueError(f"triangle indices must lie in 0..{len(mesh_local) - 1}")
    faces = mesh_local[triangles]
    normals = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    area2 = np.linalg.norm(normals, axis=1)
    keep = area2 > 2 * DEGENERATE_AREA_M2
    if not keep.any():
        raise ValueError("every triangle of the mesh is degenerate (zero area)")
    faces, normals = faces[keep], normals[keep] / area2[keep, None]
    # 1. open3d's closest face (float32 on coordinates centred on the model): its exact distance
    #    bounds the closest one from above.
    centre = vertices.mean(axis=0)
    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor((faces.reshape(-1, 3) - centre).astype(np.float32))
    mesh.triangle.indices = o3d.core.Tensor(np.arange(3 * len(faces), dtype=np.int32).reshape(-1, 3))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    first = scene.compute_closest_points(o3d.core.Tensor((vertices - centre).astype(np.float32)))["primitive_ids"].numpy()
    bound = np.linalg.norm(vertices - trimesh.triangles.closest_point(faces[first.astype(np.int64)], vertices), axis=1)
    # 2. Every face that can come as close, measured in float64; the closest wins, and among
    #    equally close faces (an edge or a corner) the one the vertex is most in front of.
    point_id, face_id = _faces_within(vertices, faces, bound + TIE_M)
    offset = vertices[point_id] - trimesh.triangles.closest_point(faces[face_id], vertices[point_id])
    distance = np.linalg.norm(offset, axis=1)
    closest = np.full(len(vertices), np.inf)
    np.minimum.at(closest, point_id, distance)
    tied = distance <= closest[point_id] + TIE_M
    side = np.full(len(vertices), -np.inf)
    np.maximum.at(side, point_id[tied], np.einsum("ij,ij->i", offset[tied], normals[face_id[tied]]))
    return np.where(side >= -LEVEL_M, closest, -closest)


def _faces_within(points: np.ndarray, faces: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point index, face index) pairs (int64) of every face (t, 3, 3) whose bounding box lies
    within ``radius`` (n,) of the point (n, 3). Points grouped by radius and faces by size (within
    4x each) pair up through kd-trees of the points and of the boxes' centres."""
    from scipy.spatial import cKDTree

    low, high = faces.min(axis=1), faces.max(axis=1)
    centres, half = (low + high) / 2, np.linalg.norm(high - low, axis=1) / 2
    face_class = np.ceil(np.log(np.maximum(half, 1e-2)) / np.log(4.0)).astype(np.int64)
    point_class = np.ceil(np.log(np.maximum(radius, 1e-2)) / np.log(4.0)).astype(np.int64)
    face_groups = [
        (members, cKDTree(centres[members]), half[members].max())
        for members in (np.flatnonzero(face_class == c) for c in np.unique(face_class))
    ]
    point_ids, face_ids = [], []
    for c in np.unique(point_class):
        members = np.flatnonzero(point_class == c)
        tree, reach = cKDTree(points[members]), radius[members].max()
        for face_members, face_tree, face_half in face_groups:
            pairs = tree.sparse_distance_matrix(face_tree, reach + face_half, output_type="ndarray")
            point_ids.append(members[pairs["i"]])
            face_ids.append(face_members[pairs["j"]])
    point_id, face_id = np.concatenate(point_ids), np.concatenate(face_ids)
    gap = np.maximum(np.maximum(low[face_id] - points[point_id], points[point_id] - high[face_id]), 0.0)
    near = (gap**2).sum(axis=1) <= radius[point_id] ** 2
    return point_id[near], face_id[near]


def baseline_vertices(vertices: np.ndarray, survey: np.ndarray, origin: LocalOrigin, wall: np.ndarray | None = None) -> np.ndarray:
    """The survey-only surface (the paper's previous workflow) at the model's grid, (n, 3) local metres.

    vertices : (n, 3) float, local metres (their plane coordinates are kept); survey : (m, 3) float,
    campaign metres, m >= 3 not on one line; wall : (n,) bool, the vertices the plane is fitted to.
    """
    from scipy.interpolate import griddata
    from scipy.spatial import QhullError

    vertices = _points(vertices, "model vertices")
    local = origin.to_local(_points(survey, "survey points"))
    if len(local) < 3:
        raise ValueError(f"{len(local)} survey point(s): the baseline surface needs 3")
    centre, axes = fit_plane(vertices if wall is None else vertices[np.asarray(wall, dtype=bool)])
    flat = (vertices - centre) @ axes.T
    survey_flat = (local - centre) @ axes.T
    try:
        offset = griddata(survey_flat[:, :2], survey_flat[:, 2], flat[:, :2], method="linear")
    except QhullError:
        raise ValueError("the survey points lie on one line on the facade plane: no surface to interpolate") from None
    outside = ~np.isfinite(offset)
    if outside.any():
        offset[outside] = griddata(survey_flat[:, :2], survey_flat[:, 2], flat[outside, :2], method="nearest")
    return centre + flat[:, :2] @ axes[:2] + offset[:, None] * axes[2]


# --- statistics ------------------------------------------------------------------------------


def deviation_stats(values: np.ndarray, signed: bool = False) -> dict:
    """count, mean, RMS, median, 95th percentile and max of |values| (metres); with ``signed`` also
    the signed mean. None for every statistic of an empty array; non-finite values are not counted."""
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    magnitude = np.abs(values)
    stats = {"count": int(len(values))}
    empty = not len(values)
    stats["mean_m"] = None if empty else float(magnitude.mean())
    stats["rms_m"] = None if empty else float(np.sqrt(np.mean(values**2)))
    stats["median_m"] = None if empty else float(np.median(magnitude))
    stats["p95_m"] = None if empty else float(np.percentile(magnitude, 95))
    stats["max_m"] = None if empty else float(magnitude.max())
    if signed:
        stats["signed_mean_m"] = None if empty else float(values.mean())
    return stats


# --- one facade ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Evaluation:
    """One vertex set measured: vertices (n, 3) local metres, to_survey (n,), to_truth (n,) or None."""

    vertices: np.ndarray
    to_survey: np.ndarray
    to_truth: np.ndarray | None

    def stats(self, subset: np.ndarray | None = None) -> dict:
        """{"to_survey": stats, "to_truth": signed stats (when known)} of every vertex or a subset (n,) bool."""
        keep = slice(None) if subset is None else np.asarray(subset, dtype=bool)
        out = {"to_survey": deviation_stats(self.to_survey[keep])}
        if self.to_truth is not None:
            out["to_truth"] = deviation_stats(self.to_truth[keep], signed=True)
        return out

    def record(self, wall: np.ndarray | None = None) -> dict:
        """:meth:`stats` of every vertex, and with ``wall`` also of the wall vertices (``wall_`` keys)."""
        return {**self.stats(), **({} if wall is None else {f"wall_{k}": v for k, v in self.stats(wall).items()})}

    def measure(self, name: str) -> np.ndarray:
        values = {"to_survey": self.to_survey, "to_truth": self.to_truth}[name]
        if values is None:
            raise ValueError(f"no {MEASURES[name]}: no true mesh was given")
        return values


@dataclass(frozen=True)
class FacadeDeviation:
    """A facade's evaluation: the model, the baseline (or None), the grid pixels, the record."""

    model: Evaluation
    baseline: Evaluation | None
    uv: np.ndarray | None
    origin: LocalOrigin
    scale_max_m: float
    record: dict


def evaluate_facade(
    vertices: np.ndarray,
    origin: LocalOrigin,
    survey: pd.DataFrame,
    settings: DeviationSettings = DeviationSettings(),
    truth: tuple[np.ndarray, np.ndarray] | None = None,
    uv: np.ndarray | None = None,
    wall: np.ndarray | None = None,
    crs: str | None = None,
) -> FacadeDeviation:
    """Measure a facade model (and the baseline) against the survey and, when given, the true mesh.

    vertices : (n, 3) float, local metres around ``origin``; survey : DataFrame with E, N, H, code
    (campaign metres, :func:`facade3d.survey.read_survey`); truth : (mesh vertices (k, 3) campaign
    metres, triangles (t, 3)); uv : (n, 2) int grid pixels; wall : (n,) bool wall (building) vertices,
    used for the plane and reported apart; crs : the campaign CRS label, recorded.
    """
    vertices = _points(vertices, "model vertices")
    if not len(vertices):
        raise ValueError("the model has no vertices")
    if wall is not None:
        wall = np.asarray(wall, dtype=bool)
        if wall.shape != (len(vertices),) or wall.sum() < 3:
            raise ValueError(f"wall must be ({len(vertices)},) bool with at least 3 wall vertices")
    if uv is not None:
        uv = np.asarray(uv, dtype=np.int64)
        if uv.shape != (len(vertices), 2):
            raise ValueError(f"uv must be ({len(vertices)}, 2), got {uv.shape}")
    if settings.colour_by == "to_truth" and truth is None:
        raise ValueError("colour_by 'to_truth' needs a true mesh")
    codes = survey["code"].astype(str)
    chosen = codes.isin(settings.survey_codes).to_numpy() if settings.survey_codes else np.ones(len(survey), dtype=bool)
    points = survey[["E", "N", "H"]].to_numpy(dtype=np.float64)
    on_facade = chosen & facade_survey_mask(vertices, points, origin, settings.survey_plane_distance_m, settings.survey_margin_m, wall)
    used = points[on_facade]
    if not len(used):
        raise ValueError(
            f"no survey point{' with code ' + '/'.join(settings.survey_codes) if settings.survey_codes else ''} "
            f"lies within {settings.survey_plane_distance_m} m of the model's plane and its extent"
        )

    def measured(points_local: np.ndarray) -> Evaluation:
        to_truth = None if truth is None else signed_distance_to_mesh(points_local, truth[0], truth[1], origin)
        return Evaluation(points_local, distance_to_survey(points_local, used, origin), to_truth)

    model = measured(vertices)
    baseline = measured(baseline_vertices(vertices, used, origin, wall)) if settings.baseline else None
    coloured = np.abs(model.measure(settings.colour_by))
    scale_max = settings.scale_max_m if settings.scale_max_m is not None else max(float(np.percentile(coloured, 95)), 1e-6)
    measures = {"distance_to_survey_m": "distance of each vertex to its nearest survey point of the facade (unsigned)"}
    if truth is not None:
        measures["signed_distance_to_truth_m"] = (
            "distance to the closest point of the true mesh, positive in front of its closest face (outside the building)"
        )
    record = {
        "measures": measures,
        "crs": crs,
        "local_origin": origin.as_dict(),
        "coordinates": "x, y, z are campaign CRS minus local_origin, metres",
        "vertices": int(len(vertices)),
        "wall_vertices": None if wall is None else int(wall.sum()),
        "survey": {
            "points": int(len(survey)),
            "used": int(len(used)),
            "used_by_code": {str(k): int(v) for k, v in codes[on_facade].value_counts().sort_index().items()},
        },
        "true_mesh": truth is not None,
        "model": model.record(wall),
        "baseline": None if baseline is None else baseline.record(wall),
        "colour_scale": {
            "measure": MEASURES[settings.colour_by],
            "of": "absolute value",
            "colours": list(SCALE_NAMES),
            "min_m": 0.0,
            "max_m": float(scale_max),
            "source": "setting scale_max_m" if settings.scale_max_m is not None else "95th percentile",
        },
        "settings": {**asdict(settings), "survey_codes": list(settings.survey_codes)},
    }
    log.info(
        "%d vertices against %d survey points: mean %.3f m, RMS %.3f m to the survey",
        len(vertices),
        len(used),
        record["model"]["to_survey"]["mean_m"],
        record["model"]["to_survey"]["rms_m"],
    )
    return FacadeDeviation(model, baseline, uv, origin, float(scale_max), record)


# --- colours and pictures ----------------------------------------------------------------------


def colour_map():
    """The deviation colour scale as a matplotlib colormap (blue, green, yellow, red)."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("facade3d_deviation", [np.array(c) / 255.0 for c in SCALE_COLOURS], N=256)


def scale_colours(values: np.ndarray, scale_max_m: float) -> np.ndarray:
    """RGB (n, 3) uint8 of |values| on the colour scale from 0 (blue) to ``scale_max_m`` (red)."""
    if not scale_max_m > 0:
        raise ValueError(f"the colour scale's maximum must be positive, got {scale_max_m}")
    fraction = np.clip(np.abs(np.asarray(values, dtype=np.float64)) / scale_max_m, 0.0, 1.0)
    return np.round(colour_map()(fraction)[..., :3] * 255).astype(np.uint8)


def deviation_grid(values: np.ndarray, uv: np.ndarray, shape: tuple[int, int] = (256, 256)) -> np.ndarray:
    """Per-vertex values (n,) rendered on the facade grid (h, w) float64: the mean of the vertices
    of each grid pixel (u column, v row), NaN where there is none. uv : (n, 2) int."""
    values = np.asarray(values, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.int64)
    h, w = shape
    if uv.shape != (len(values), 2) or (len(uv) and (uv.min() < 0 or uv[:, 0].max() >= w or uv[:, 1].max() >= h)):
        raise ValueError(f"uv must be ({len(values)}, 2) pixels inside the {w}x{h} grid")
    index = uv[:, 1] * w + uv[:, 0]
    total = np.bincount(index, weights=values, minlength=h * w)
    count = np.bincount(index, minlength=h * w)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan).reshape(h, w)


def _figure(size_px: tuple[int, int], dpi: int = 100):
    from matplotlib.figure import Figure

    return Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)


def _save(figure, path: str | PathLike[str]) -> None:
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=figure.dpi)


def _stats_text(stats: dict) -> str:
    lines = [f"n = {stats['count']}"]
    if stats["count"]:
        if "signed_mean_m" in stats:
            lines.append(f"signed mean = {stats['signed_mean_m']:.4f} m")
        lines += [
            f"mean |d| = {stats['mean_m']:.4f} m",
            f"RMS = {stats['rms_m']:.4f} m",
            f"median = {stats['median_m']:.4f} m",
            f"95% = {stats['p95_m']:.4f} m",
            f"max = {stats['max_m']:.4f} m",
        ]
    return "\n".join(lines)


@dataclass(frozen=True)
class HistogramRow:
    """One row of histograms: a measure (its axis label), its series side by side, signed or not."""

    label: str
    series: dict[str, np.ndarray]
    signed: bool = False


def write_histogram_png(
    path: str | PathLike[str],
    rows: list[HistogramRow],
    scale_max_m: float,
    bins: int = 40,
    title: str = "",
    panel_px: tuple[int, int] = (600, 400),
) -> None:
    """Histograms (matplotlib, Agg) one row per measure, its series side by side on shared bins,
    each annotated with its statistics, bars coloured on the colour scale. Image size:
    (panel_px[0] x the most series in a row, panel_px[1] x rows) pixels."""
    if not rows or not all(row.series for row in rows):
        raise ValueError("a histogram needs at least one row with at least one series")
    columns = max(len(row.series) for row in rows)
    figure = _figure((panel_px[0] * columns, panel_px[1] * len(rows)))
    axes = figure.subplots(len(rows), columns, squeeze=False)
    cmap = colour_map()
    for r, row in enumerate(rows):
        arrays = {name: np.asarray(values, dtype=np.float64)[np.isfinite(values)] for name, values in row.series.items()}
        everything = np.concatenate(list(arrays.values()))
        high = float(everything.max()) if len(everything) else 1.0
        low = float(min(everything.min(), 0.0)) if row.signed and len(everything) else 0.0
        edges = np.linspace(low, high if high > low else low + 1.0, bins + 1)
        centres = np.abs((edges[:-1] + edges[1:]) / 2)
        colours = cmap(np.clip(centres / scale_max_m, 0, 1))
        for c in range(columns):
            ax = axes[r, c]
            if c >= len(arrays):
                ax.set_axis_off()
                continue
            name, values = list(arrays.items())[c]
            counts, _ = np.histogram(values, bins=edges)
            ax.bar(edges[:-1], counts, width=np.diff(edges), align="edge", color=colours, edgecolor="none")
            ax.set_title(name, fontsize=10)
            ax.set_xlabel(row.label)
            ax.set_ylabel("vertices")
            ax.text(
                0.97,
                0.95,
                _stats_text(deviation_stats(values, row.signed)),
                transform=ax.transAxes,
                ha="right",
                va="top",
                fontsize=8,
                family="monospace",
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
            )
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    _save(figure, path)


def write_map_png(
    path: str | PathLike[str],
    maps: dict[str, np.ndarray],
    scale_max_m: float,
    label: str,
    extent_m: tuple[float, float] | None = None,
    title: str = "",
    panel_px: tuple[int, int] = (600, 480),
) -> None:
    """Deviation maps of the facade grid side by side, |value| on the colour scale (0 .. scale_max_m,
    larger values red), no value white, with one colour bar. maps : name -> (h, w) float (row 0 at
    the top of the facade); extent_m : the facade's (width, height) in metres for the axes (else
    grid pixels). Image size: (panel_px[0] x len(maps), panel_px[1]) pixels."""
    if not maps:
        raise ValueError("no map to draw")
    if not scale_max_m > 0:
        raise ValueError(f"the colour scale's maximum must be positive, got {scale_max_m}")
    figure = _figure((panel_px[0] * len(maps), panel_px[1]))
    axes = figure.subplots(1, len(maps), squeeze=False)[0]
    cmap = colour_map().with_extremes(bad="white")
    image = None
    for ax, (name, grid) in zip(axes, maps.items()):
        grid = np.abs(np.asarray(grid, dtype=np.float64))
        h, w = grid.shape
        extent = (0.0, extent_m[0], 0.0, extent_m[1]) if extent_m else (-0.5, w - 0.5, h - 0.5, -0.5)
        image = ax.imshow(
            np.ma.masked_invalid(grid), cmap=cmap, vmin=0.0, vmax=scale_max_m, extent=extent, origin="upper", interpolation="nearest"
        )
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("s (m)" if extent_m else "u (grid pixel)")
        ax.set_ylabel("t (m)" if extent_m else "v (grid pixel)")
    figure.colorbar(image, ax=list(axes), extend="max", label=label, shrink=0.9)
    if title:
        figure.suptitle(title)
    _save(figure, path)


# --- files -------------------------------------------------------------------------------------


def write_deviation_csv(path: str | PathLike[str], evaluation: Evaluation, uv: np.ndarray | None = None) -> None:
    """Per vertex: x, y, z (local metres), u, v (with ``uv``), distance_to_survey_m and, when known,
    signed_distance_to_truth_m."""
    table = pd.DataFrame(evaluation.vertices, columns=["x", "y", "z"])
    if uv is not None:
        table["u"], table["v"] = np.asarray(uv, dtype=np.int64).T
    table["distance_to_survey_m"] = evaluation.to_survey
    if evaluation.to_truth is not None:
        table["signed_distance_to_truth_m"] = evaluation.to_truth
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6f", lineterminator="\n")


def write_deviation_ply(
    path: str | PathLike[str],
    evaluation: Evaluation,
    origin: LocalOrigin,
    scale_max_m: float,
    colour_by: str = "to_survey",
    triangles: np.ndarray | None = None,
    uv: np.ndarray | None = None,
    comments: list[str] = (),
) -> None:
    """Binary PLY: float x, y, z (local metres), red, green, blue (|colour_by| on the colour scale),
    the grid pixel ``scalar_u``, ``scalar_v`` (with ``uv``), float ``scalar_distance_to_survey_m`` and, when known,
    ``scalar_signed_distance_to_truth_m`` (CloudCompare shows ``scalar_*`` properties as scalar
    fields); faces when ``triangles`` (t, 3) is given. The comments record the origin and the scale."""
    from plyfile import PlyData, PlyElement

    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if uv is not None:
        fields += [("u", "i4"), ("v", "i4")]  # open3d reads int, not ushort
    fields.append(("scalar_distance_to_survey_m", "f4"))
    if evaluation.to_truth is not None:
        fields.append(("scalar_signed_distance_to_truth_m", "f4"))
    vertex = np.empty(len(evaluation.vertices), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = evaluation.vertices.T
    vertex["red"], vertex["green"], vertex["blue"] = scale_colours(evaluation.measure(colour_by), scale_max_m).T
    if uv is not None:
        vertex["u"], vertex["v"] = np.asarray(uv).T
    vertex["scalar_distance_to_survey_m"] = evaluation.to_survey
    if evaluation.to_truth is not None:
        vertex["scalar_signed_distance_to_truth_m"] = evaluation.to_truth
    elements = [PlyElement.describe(with_ply_names(vertex), "vertex")]
    if triangles is not None:
        triangles = np.asarray(triangles, dtype=np.int32)
        if triangles.ndim != 2 or triangles.shape[1] != 3 or (len(triangles) and triangles.max() >= len(vertex)):
            raise ValueError(f"triangles must be (t, 3) indices into the {len(vertex)} vertices")
        face = np.empty(len(triangles), dtype=[("vertex_indices", "i4", (3,))])
        face["vertex_indices"] = triangles
        elements.append(PlyElement.describe(face, "face"))
    offset = origin.offset
    header = [
        *comments,
        f"local_origin {offset[0]:.3f} {offset[1]:.3f} {offset[2]:.3f}",
        "x, y, z: campaign coordinates minus local_origin, metres (float32)",
        f"colour: |{MEASURES[colour_by]}| blue < green < yellow < red from 0 to {scale_max_m:.4f} m (red beyond)",
    ]
    data = PlyData(elements, text=False, byte_order="<", comments=header)
    with atomic_path(path) as tmp:
        data.write(str(tmp))


def write_facade_outputs(
    deviation: FacadeDeviation,
    csv: str | PathLike[str],
    ply: str | PathLike[str],
    histogram: str | PathLike[str],
    deviation_map: str | PathLike[str] | None = None,
    facade: str = "",
    triangles: np.ndarray | None = None,
    extent_m: tuple[float, float] | None = None,
    grid_shape: tuple[int, int] = (256, 256),
) -> None:
    """deviation.csv, deviation.ply, deviation_hist.png and (with the vertices' grid pixels) the map.

    The histogram has a row per measure (to the survey; to the truth when known), the model and the
    baseline side by side; the map shows the model's and the baseline's distance to the survey (and
    the model's |distance| to the truth when known) on the grid. deviation.json is
    ``deviation.record`` (:func:`facade3d.exchange.write_json`).
    """
    settings = deviation.record["settings"]
    colour_by = settings["colour_by"]
    crs = deviation.record["crs"]
    comments = [f"facade {facade}"] * bool(facade) + [f"crs {crs}"] * bool(crs)
    write_deviation_csv(csv, deviation.model, deviation.uv)
    write_deviation_ply(ply, deviation.model, deviation.origin, deviation.scale_max_m, colour_by, triangles, deviation.uv, comments)
    evaluations = {"model": deviation.model}
    if deviation.baseline is not None:
        evaluations["baseline (survey only)"] = deviation.baseline
    rows = [HistogramRow("distance to the nearest survey point (m)", {k: e.to_survey for k, e in evaluations.items()})]
    if deviation.model.to_truth is not None:
        rows.append(
            HistogramRow("signed distance to the true mesh (m, + outside)", {k: e.to_truth for k, e in evaluations.items()}, signed=True)
        )
    write_histogram_png(histogram, rows, deviation.scale_max_m, settings["histogram_bins"], title=facade)
    if deviation_map is not None:
        if deviation.uv is None:
            raise ValueError("the deviation map needs the vertices' grid pixels (uv)")
        maps = {f"{k}: to survey": deviation_grid(e.to_survey, deviation.uv, grid_shape) for k, e in evaluations.items()}
        if deviation.model.to_truth is not None:
            maps["model: |to truth|"] = deviation_grid(deviation.model.to_truth, deviation.uv, grid_shape)
        write_map_png(deviation_map, maps, deviation.scale_max_m, "deviation (m)", extent_m, title=facade)


# --- the campaign --------------------------------------------------------------------------------


def campaign_summary(deviations: dict[str, dict], registrations: dict[str, dict] | None = None) -> dict:
    """results/summary.json: per facade its deviation statistics (model, baseline) and, with
    ``registrations`` (facade -> registration.json), the registration's convergence and check RMS.

    deviations : facade -> deviation.json record (:attr:`FacadeDeviation.record`).
    """
    if not deviations:
        raise ValueError("no facade to summarise")
    facades = {}
    for facade, record in sorted(deviations.items()):
        entry = {
            "vertices": record["vertices"],
            "survey_points": record["survey"]["used"],
            "model": record["model"],
            "baseline": record["baseline"],
            "colour_scale_max_m": record["colour_scale"]["max_m"],
        }
        if registrations is not None:
            registration = registrations.get(facade)
            if registration is None:
                raise ValueError(f"no registration record for facade {facade}")
            entry["registration"] = {
                "converged": bool(registration["converged"]),
                "reason": registration.get("refinement", {}).get("reason"),
                "check_rms_3d_m": registration.get("check_accuracy", {}).get("rms_3d_m"),
            }
        facades[facade] = entry
    summary = {}
    if registrations is not None:  # first: a wrong georeference is the first thing a reader must see
        not_converged = [f for f, e in facades.items() if not e["registration"]["converged"]]
        summary.update(all_converged=not not_converged, not_converged=not_converged)
    return {**summary, "facades": facades, "count": len(facades)}


def _number(value) -> str:
    return "—" if value is None or not np.isfinite(value) else f"{value:.3f}"


def _markdown(table: pd.DataFrame) -> str:
    """Formatted cells as they are; the first column left-aligned, the others right."""
    return table.to_markdown(index=False, disable_numparse=True, colalign=("left",) + ("right",) * (table.shape[1] - 1))


def summary_markdown(summary: dict) -> str:
    """The campaign summary as markdown: one row per facade, distances in metres."""
    rows = []
    for facade, entry in summary["facades"].items():
        model, baseline = entry["model"], entry["baseline"] or {}
        row = {
            "facade": facade,
            "vertices": entry["vertices"],
            "survey points": entry["survey_points"],
            "to survey mean": _number(model["to_survey"]["mean_m"]),
            "RMS": _number(model["to_survey"]["rms_m"]),
            "p95": _number(model["to_survey"]["p95_m"]),
            "max": _number(model["to_survey"]["max_m"]),
            "baseline RMS": _number(baseline.get("to_survey", {}).get("rms_m")),
        }
        if "to_truth" in model:
            row["to truth RMS"] = _number(model["to_truth"]["rms_m"])
            row["signed mean"] = _number(model["to_truth"]["signed_mean_m"])
            row["baseline to truth RMS"] = _number(baseline.get("to_truth", {}).get("rms_m"))
        if "registration" in entry:
            row["converged"] = "yes" if entry["registration"]["converged"] else "**no**"
        rows.append(row)
    lines = ["# Deviation of the facade models (metres)\n"]
    if summary.get("not_converged"):
        lines.append(
            "**Registration did not converge for: "
            + ", ".join(f"{f} ({summary['facades'][f]['registration']['reason']})" for f in summary["not_converged"])
            + ".** Their models are not georeferenced to the survey's accuracy.\n"
        )
    lines += [
        "Distance of every model vertex to its nearest survey point of the facade (the paper's measure); "
        "signed distance to the true mesh where it is known (positive outside). Baseline: the surface "
        "interpolated from the survey points alone (the paper's previous workflow).\n",
        _markdown(pd.DataFrame(rows)),
    ]
    return "\n".join(lines) + "\n"


COMPARED = ("mean_m", "rms_m", "p95_m", "max_m")


def comparison_table(results: dict[str, dict[str, dict]], statistics: tuple[str, ...] = COMPARED) -> pd.DataFrame:
    """Configurations side by side: one row per facade, for each configuration (in the given order)
    a column per statistic. results : configuration -> facade -> statistics dict (:func:`deviation_stats`)."""
    if not results:
        raise ValueError("no configuration to compare")
    unknown = [s for s in statistics if s not in STATISTICS and s != "signed_mean_m"]
    if unknown:
        raise ValueError(f"unknown statistic(s) {', '.join(unknown)}; known: {', '.join(STATISTICS)}, signed_mean_m")
    facades = sorted({f for per_facade in results.values() for f in per_facade})
    table = pd.DataFrame(index=pd.Index(facades, name="facade"))
    for config, per_facade in results.items():
        for stat in statistics:
            table[f"{config} {stat}"] = [per_facade[f].get(stat) if f in per_facade else None for f in facades]
    return table


def comparison_markdown(results: dict[str, dict[str, dict]], statistics: tuple[str, ...] = COMPARED) -> str:
    """:func:`comparison_table` as markdown (metres, 3 decimals; — where a facade was not evaluated)."""
    table = comparison_table(results, statistics)
    return _markdown(table.map(_number).reset_index()) + "\n"


def write_text(path: str | PathLike[str], text: str) -> None:
    """A text file (markdown tables), written atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
