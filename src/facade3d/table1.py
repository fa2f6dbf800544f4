"""The paper's Table 1: estimated protrusions against the ground truth.

Matching: an estimated element matches the ground-truth element of the same
class on the same facade whose extent on the facade plane (metres from the
wall's bottom-left corner) overlaps it most, if their intersection-over-union
is at least ``MIN_IOU``; each truth element takes at most one estimate.
Elements the images cannot show (ledges: survey only) and hollow openings
(no protrusion) are listed without an error.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

MIN_IOU = 0.3
#: The paper's Table 1 (Neoria building), metres.
PAPER = pd.DataFrame(
    [
        ("front view (left bottom window)", 0.544, 0.540, 0.520),
        ("front view (right bottom window)", 0.712, 0.636, 0.580),
        ("front view (middle up window)", 0.894, 0.718, np.nan),
        ("side view (door)", 2.412, 1.831, 1.750),
    ],
    columns=["case", "stereo_m", "fcrn_m", "ground_truth_m"],
)


def _iou(a: pd.Series, b: pd.Series) -> float:
    ds = min(a["s_max_m"], b["s_max_m"]) - max(a["s_min_m"], b["s_min_m"])
    dt = min(a["t_max_m"], b["t_max_m"]) - max(a["t_min_m"], b["t_min_m"])
    inter = max(ds, 0.0) * max(dt, 0.0)
    union = (
        (a["s_max_m"] - a["s_min_m"]) * (a["t_max_m"] - a["t_min_m"])
        + (b["s_max_m"] - b["s_min_m"]) * (b["t_max_m"] - b["t_min_m"])
        - inter
    )
    return inter / union if union > 0 else 0.0


def match_elements(estimates: pd.DataFrame, truth: pd.DataFrame, source: str) -> pd.DataFrame:
    """One row per ground-truth element: its matched estimate (or none) and the error."""
    rows = []
    for _, true in truth.iterrows():
        candidates = estimates[(estimates["facade"] == true["facade"]) & (estimates["class"] == true["class"])]
        best, score = None, 0.0
        for _, estimate in candidates.iterrows():
            overlap = _iou(estimate, true)
            if overlap > score:
                best, score = estimate, overlap
        found = best is not None and score >= MIN_IOU
        estimate = float(best["protrusion_m"]) if found else np.nan
        known = not true["hollow"] and np.isfinite(true["protrusion_m"])
        if true["class"] == "ledge":
            status = "survey only"
        elif true["hollow"]:
            status = "hollow" if found else "hollow, not found"
        else:
            status = "matched" if found else "not found"
        rows.append(
            {
                "facade": true["facade"],
                "element": true["element"],
                "class": true["class"],
                "description": true["description"],
                "source": source,
                "estimate_element": best["element"] if found else "",
                "iou": round(score, 3) if found else np.nan,
                "estimate_m": estimate,
                "estimate_source": best.get("protrusion_source", "depth") if found else "",
                "depth_estimate_m": float(best.get("depth_protrusion_m", estimate)) if found else np.nan,
                "truth_m": true["protrusion_m"] if known else np.nan,
                "abs_error_m": abs(estimate - true["protrusion_m"]) if found and known else np.nan,
                "status": status,
            }
        )
    return pd.DataFrame(rows)


def unmatched_estimates(estimates: pd.DataFrame, matched: pd.DataFrame) -> pd.DataFrame:
    """Estimated elements no ground-truth element took (spurious instances)."""
    taken = set(zip(matched["facade"], matched["estimate_element"]))
    return estimates[[(f, e) not in taken for f, e in zip(estimates["facade"], estimates["element"])]]


def table1_markdown(matched: pd.DataFrame, spurious: pd.DataFrame) -> str:
    """Table 1 in the paper's form, one estimate and error column per depth source, the mean
    absolute error per class and source (with how many estimates the survey's back-face points or the
    reveal measured, ``measured``, and the depth source's own error without them), and the paper's own figures."""
    sources = list(dict.fromkeys(matched["source"]))
    keys = ["facade", "element", "description"]
    first = matched[matched["source"] == sources[0]].set_index(keys)
    wide = matched.set_index(keys + ["source"])[["estimate_m", "abs_error_m"]].unstack("source")
    table = pd.DataFrame(index=first.index)
    for source in sources:
        table[f"{source} (m)"] = wide[("estimate_m", source)]
    table["truth (m)"] = first["truth_m"]
    for source in sources:
        table[f"{source} error (m)"] = wide[("abs_error_m", source)]
    table["status"] = first["status"]
    scored = matched.dropna(subset=["abs_error_m"])
    scored = scored.assign(  # the depth source's own estimate, before the survey's or the reveal's took over
        depth_alone_error_m=(scored["depth_estimate_m"] - scored["truth_m"]).abs(),
        measured=scored["estimate_source"].isin(["survey", "reveal"]),
    )
    per_class = (
        scored.groupby(["source", "class"])
        .agg(
            mean=("abs_error_m", "mean"),
            max=("abs_error_m", "max"),
            count=("abs_error_m", "count"),
            measured=("measured", "sum"),
            depth_alone_mean=("depth_alone_error_m", "mean"),
        )
        .round(4)
    )
    found = [
        f"{source}: found {int(((matched['source'] == source) & (matched['status'] == 'matched')).sum())} of "
        f"{int(((matched['source'] == source) & matched['status'].isin(['matched', 'not found'])).sum())} openings with a protrusion, "
        f"{int((spurious['source'] == source).sum()) if 'source' in spurious else len(spurious)} spurious instance(s)"
        for source in sources
    ]
    parts = [
        "# Table 1: protrusion estimates against the ground truth (metres, positive into the wall)\n\n",
        table.reset_index().drop(columns="element").round(3).to_markdown(index=False),
        "\n\n## Mean absolute error per class\n\n",
        per_class.to_markdown() if len(per_class) else "(no matched element with a known protrusion)",
        "\n\n" + "\n".join(f"- {line}" for line in found),
        "\n\n## The paper's Table 1 (Neoria building), for comparison\n\n",
        PAPER.to_markdown(index=False),
        "\n\nPaper's mean absolute errors: FCRN windows 0.020 and 0.056 m (mean 0.038 m), door 0.081 m; "
        "stereo windows 0.024 and 0.132 m, door 0.662 m.\n",
    ]
    return "".join(parts)
