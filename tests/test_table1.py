"""Oracle mode (exact depth and labels): every protrusion within 0.1 mm, every opening found, nothing spurious."""

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.elements import elements_table, find_elements, with_protrusions
from facade3d.grid import FacadeGrid
from facade3d.rectify import rectify_from_corners
from facade3d.samples import oracle_depth_path, oracle_labels_path, parse_corners
from facade3d.table1 import match_elements, table1_markdown, unmatched_estimates


def oracle_elements(outdir, row, method):
    photo = row["image"]
    camera = PinholeCamera.from_dict(json.loads((outdir / row["scene"] / f"{row['view']}_camera.json").read_text())["camera"])
    rect = rectify_from_corners(
        parse_corners(row["corners"]), (float(row["width_m"]), float(row["height_m"])), 1024, sources={f"{row['view']}.jpg": np.eye(3)}
    )
    grid = FacadeGrid.of(rect, 256, 256, camera.intrinsics, f"{row['view']}.jpg")
    depth = grid.resample_depth(np.load(oracle_depth_path(photo)))
    labels = grid.resample(np.array(Image.open(oracle_labels_path(photo))), fill=0).astype(np.uint8)
    elements, instances = find_elements(labels, ETRIMS)
    elements = with_protrusions(elements, instances, grid.back_project(depth), labels == ETRIMS.index("building"), 6, method)
    return elements_table(row.name, elements, grid.rectification.metres_per_pixel, grid.shape, method)


@pytest.fixture(scope="module")
def oracle(small_campaign):
    outdir, _ = small_campaign
    sheet = pd.read_csv(outdir / "samples.tsv", sep="\t", dtype=str, keep_default_na=False).set_index("facade", drop=False)
    sheet["scene"] = [p.split("/")[-2] for p in sheet["image"]]
    sheet["view"] = [p.split("/")[-1][:-4] for p in sheet["image"]]
    truth = pd.read_csv(outdir / "ground_truth.csv")
    return outdir, sheet, truth


def test_oracle_table1_within_a_tenth_of_a_millimetre(oracle):
    outdir, sheet, truth = oracle
    estimates = pd.concat([oracle_elements(outdir, row, "back_face") for _, row in sheet.iterrows()], ignore_index=True)
    matched = match_elements(estimates, truth, "ground_truth")
    with_truth = matched[matched["status"] == "matched"]
    assert len(with_truth) == 4 and (matched["status"] != "not found").all()
    assert with_truth["abs_error_m"].between(0.0, 1e-4).all()  # results.md: "within 0.1 mm"
    assert set(matched.loc[matched["class"] == "ledge", "status"]) == {"survey only"}
    assert (matched.loc[matched["description"].str.contains("hollow"), "status"] == "hollow").all()
    assert len(unmatched_estimates(estimates, matched)) == 0
    hollow_found = estimates.loc[estimates["hollow"]].groupby("facade").size()
    hollow_true = truth.loc[truth["hollow"] & truth["facade"].isin(sheet.index)].groupby("facade").size()
    assert hollow_found.to_dict() == hollow_true.to_dict() and len(hollow_true) > 0
    text = table1_markdown(matched, unmatched_estimates(estimates, matched).assign(source="ground_truth"))
    assert "ground_truth: found 4 of 4 openings with a protrusion, 0 spurious" in text
    table = markdown_tables(text)[0]
    errors = table.loc[table["status"] == "matched", "ground_truth error (m)"].astype(float)
    assert len(errors) == 4 and errors.between(0.0, 1e-4).all()


def test_the_papers_mean_is_pulled_short_by_the_reveals(oracle):
    outdir, sheet, truth = oracle
    estimates = oracle_elements(outdir, sheet.loc["historic_side"], "mean")
    door = match_elements(estimates, truth[truth["facade"] == "historic_side"], "ground_truth").set_index("element").loc["door"]
    assert door["estimate_m"] < 1.75 - 0.05


def markdown_tables(text):
    """The pipe tables of a markdown text, as DataFrames of the cells' text."""
    tables, rows = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            rows.append([cell.strip() for cell in line.strip("|").split("|")])
        elif rows:
            tables.append(pd.DataFrame(rows[2:], columns=rows[0]))
            rows = []
    return tables


def test_errors_are_absolute_and_weak_overlaps_do_not_match():
    truth = pd.DataFrame(
        [
            {
                "facade": "f",
                "element": "w",
                "class": "window",
                "description": "",
                "protrusion_m": 0.5,
                "hollow": False,
                "s_min_m": 1.0,
                "s_max_m": 2.0,
                "t_min_m": 1.0,
                "t_max_m": 3.0,
            }
        ]
    )
    short = pd.DataFrame(
        [
            {
                "facade": "f",
                "element": "window_1",
                "class": "window",
                "protrusion_m": 0.3,
                "s_min_m": 1.0,
                "s_max_m": 2.0,
                "t_min_m": 1.0,
                "t_max_m": 3.0,
            }
        ]
    )
    matched = match_elements(short, truth, "network")
    assert matched.loc[0, "abs_error_m"] == pytest.approx(0.2) and matched.loc[0, "status"] == "matched"
    both = pd.concat([matched, match_elements(short.assign(protrusion_m=0.62), truth, "stereo")], ignore_index=True)
    text = table1_markdown(both, unmatched_estimates(short, matched).assign(source="network"))
    row = markdown_tables(text)[0].iloc[0]
    assert (row["network (m)"], row["stereo (m)"], row["truth (m)"]) == ("0.3", "0.62", "0.5")
    assert (row["network error (m)"], row["stereo error (m)"], row["status"]) == ("0.2", "0.12", "matched")
    assert markdown_tables(text)[1]["mean"].tolist() == ["0.2", "0.12"]
    shifted = short.assign(s_min_m=1.8, s_max_m=2.8)  # IoU 0.2 / 1.8 = 0.11 < MIN_IOU
    assert match_elements(shifted, truth, "network").loc[0, "status"] == "not found"
    barely = short.assign(s_min_m=1.5, s_max_m=2.5)  # IoU 0.5 / 1.5 = 0.33 >= 0.3
    assert match_elements(barely, truth, "network").loc[0, "status"] == "matched"
