"""The deviation colour scale, the histograms and the maps on the facade grid (matplotlib, Agg).

Colour scale (the paper's, CloudCompare's default): blue < green < yellow <
red, linear in |value| from 0 (blue) through 1/3 (green) and 2/3 (yellow) to
the scale's maximum (red; larger values red too). The maximum is
``scale_max_m`` when set, else the 95th percentile of the model's coloured
measure; it is recorded in deviation.json and in the PLY's comments.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike

import numpy as np

from ..exchange import atomic_path
from .stats import deviation_stats

#: The colour scale's stops (RGB), evenly spaced from 0 to the scale's maximum.
SCALE_COLOURS = ((0, 0, 255), (0, 255, 0), (255, 255, 0), (255, 0, 0))
SCALE_NAMES = ("blue", "green", "yellow", "red")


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
