"""Figures for the HTML report that no single stage owns the data of."""

from __future__ import annotations

from os import PathLike

import numpy as np

from .exchange import atomic_path


def plot_registration(record: dict, path: str | PathLike[str], title: str = "") -> None:
    """Registration at a glance (PNG): control and check point errors, and the refinement's
    largest and RMS distance per iteration with its stopping reason (``registration.json``)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 4), dpi=100)
    points, iterations = figure.subplots(1, 2)
    controls = [(p["name"], np.linalg.norm(p["residual_m"]), p["used"]) for p in record["control_points"]]
    checks = [(p["name"], np.linalg.norm(p["error_m"]), True) for p in record["check_points"]]
    names = [n for n, _, _ in controls + checks]
    values = [v * 1000 for _, v, _ in controls + checks]
    colours = ["tab:blue" if used else "tab:grey" for _, _, used in controls] + ["tab:orange"] * len(checks)
    points.bar(range(len(values)), values, color=colours)
    points.set_xticks(range(len(values)), names, rotation=90, fontsize=7)
    points.set_ylabel("3D error (mm)")
    points.set_title(
        f"control (blue; grey = rejected) and check (orange) points\ncontrol RMS {record['control_rms_m'] * 1000:.1f} mm", fontsize=9
    )
    steps = record["refinement"]["iterations"]
    if steps:
        x = [s["iteration"] for s in steps]
        iterations.semilogy(x, [max(s["max_abs_m"], 1e-6) * 1000 for s in steps], "o-", label="largest |distance|")
        iterations.semilogy(x, [max(s["rms_m"], 1e-6) * 1000 for s in steps], "s-", label="RMS distance")
        iterations.set_xticks(x)
        iterations.legend(fontsize=8)
    iterations.set_xlabel("iteration")
    iterations.set_ylabel("distance to the survey surface (mm)")
    verdict = "converged" if record["converged"] else "NOT converged"
    iterations.set_title(f"refinement: {verdict}\n{record['refinement']['reason'][:70]}", fontsize=9)
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
