"""A facade's deviation files: deviation.csv, deviation.ply, deviation_hist.png and deviation_map.png."""

from __future__ import annotations

from os import PathLike

import numpy as np

from ..crs import LocalOrigin
from ..exchange import with_ply_names, write_csv_columns, write_ply
from .evaluation import MEASURES, Evaluation, FacadeDeviation
from .figures import HistogramRow, deviation_grid, scale_colours, write_histogram_png, write_map_png


def write_deviation_csv(path: str | PathLike[str], evaluation: Evaluation, uv: np.ndarray | None = None) -> None:
    """Per vertex: x, y, z (local metres), u, v (with ``uv``), distance_to_survey_m and, when known,
    signed_distance_to_truth_m."""
    columns = dict(zip("xyz", np.asarray(evaluation.vertices, dtype=np.float64).T))
    if uv is not None:
        columns["u"], columns["v"] = np.asarray(uv, dtype=np.int64).T
    columns["distance_to_survey_m"] = np.asarray(evaluation.to_survey, dtype=np.float64)
    if evaluation.to_truth is not None:
        columns["signed_distance_to_truth_m"] = np.asarray(evaluation.to_truth, dtype=np.float64)
    write_csv_columns(path, columns)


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
    write_ply(path, PlyData(elements, text=False, byte_order="<", comments=header))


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
