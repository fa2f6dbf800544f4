"""One facade's evaluation: the model (and the survey-only baseline) against the survey's
points of the facade and, when known, the true mesh (measures: :mod:`.distances`)."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from ..crs import LocalOrigin
from .distances import as_points, baseline_vertices, distance_to_survey, facade_survey_mask, signed_distance_to_mesh
from .figures import SCALE_NAMES
from .stats import deviation_stats

log = logging.getLogger(__name__)

MEASURES = {
    "to_survey": "distance_to_survey_m",
    "to_truth": "signed_distance_to_truth_m",
}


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
    vertices = as_points(vertices, "model vertices")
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
