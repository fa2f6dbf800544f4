"""The campaign's deviations: results/summary.json and summary.md, and configurations side by side."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .stats import STATISTICS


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
