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
from facade3d.table1 import PAPER, match_elements, table1_markdown, unmatched_estimates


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


def box(s_min, s_max, t_min, t_max):
    return {"s_min_m": s_min, "s_max_m": s_max, "t_min_m": t_min, "t_max_m": t_max}


def truth_row(facade, element, cls, protrusion, hollow, extent, description=""):
    return {
        "facade": facade,
        "element": element,
        "class": cls,
        "description": description,
        "protrusion_m": protrusion,
        "hollow": hollow,
        **extent,
    }


def estimate_row(facade, element, cls, protrusion, extent):
    return {"facade": facade, "element": element, "class": cls, "protrusion_m": protrusion, **extent}


#: Two facades, every status: the best of two overlapping estimates, an opening not found, a hollow one found
#: and one not, a ledge, and a door whose only estimates are of another facade or another class.
TRUTH = pd.DataFrame(
    [
        truth_row("f", "w1", "window", 0.5, False, box(1, 2, 1, 3), "left window"),
        truth_row("f", "w2", "window", 0.4, False, box(4, 5, 1, 3), "right window"),
        truth_row("f", "h1", "window", np.nan, True, box(6, 7, 1, 3), "hollow window"),
        truth_row("f", "h2", "window", np.nan, True, box(8, 9, 1, 3), "hollow window too"),
        truth_row("f", "l1", "ledge", -0.2, False, box(0, 10, 5, 5.3), "ledge"),
        truth_row("g", "d1", "door", 1.75, False, box(1, 2, 0, 2.2), "door"),
    ]
)
ESTIMATES = pd.DataFrame(
    [
        estimate_row("f", "window_1", "window", 0.45, box(1.5, 2.5, 1, 3)),  # IoU 1/3 with w1
        estimate_row("f", "window_2", "window", 0.52, box(1.1, 2.1, 1, 3)),  # IoU 0.9/1.1 with w1: the better one
        estimate_row("f", "window_3", "window", 0.0, box(6, 7, 1, 3.2)),  # h1
        estimate_row("f", "door_1", "door", 1.7, box(1, 2, 0, 2.2)),  # the door's extent, on the other facade
        estimate_row("g", "window_1", "window", 1.7, box(1, 2, 0, 2.2)),  # the door's extent, another class
    ]
)


def test_every_truth_element_gets_its_best_overlap_of_its_facade_and_class():
    matched = match_elements(ESTIMATES, TRUTH, "network").set_index("element")
    assert matched["status"].to_dict() == {
        "w1": "matched",
        "w2": "not found",
        "h1": "hollow",
        "h2": "hollow, not found",
        "l1": "survey only",
        "d1": "not found",
    }
    assert matched.loc["w1", ["estimate_element", "estimate_m", "truth_m", "iou", "source"]].tolist() == [
        "window_2",
        0.52,
        0.5,
        round(0.9 / 1.1, 3),
        "network",
    ]
    assert matched.loc["w1", "abs_error_m"] == pytest.approx(0.02)
    assert matched.loc["h1", "estimate_element"] == "window_3" and matched.loc["h1", "iou"] == round(2 / 2.2, 3)
    assert np.isnan(matched.loc["h1", ["truth_m", "abs_error_m"]].astype(float)).all()  # a hollow opening has no error
    for missing in ("w2", "h2", "l1", "d1"):
        assert matched.loc[missing, "estimate_element"] == ""
        assert np.isnan(matched.loc[missing, ["iou", "estimate_m", "abs_error_m"]].astype(float)).all()
    assert matched.loc["w2", "truth_m"] == 0.4 and matched.loc["l1", "truth_m"] == -0.2
    assert matched.loc["d1", ["facade", "class", "description"]].tolist() == ["g", "door", "door"]
    spurious = unmatched_estimates(ESTIMATES, matched.reset_index())
    assert list(zip(spurious["facade"], spurious["element"])) == [("f", "window_1"), ("f", "door_1"), ("g", "window_1")]


def test_an_overlap_of_exactly_min_iou_matches_and_disjoint_or_empty_extents_never_do():
    truth = pd.DataFrame([truth_row("f", "w", "window", 0.5, False, box(0, 1, 0, 1))])

    def status(extent, of_truth=None):
        t = truth if of_truth is None else truth.assign(**of_truth)
        return match_elements(pd.DataFrame([estimate_row("f", "e", "window", 0.5, extent)]), t, "x").loc[0, "status"]

    assert status(box(0, 0.3, 0, 1)) == "matched"  # IoU 0.3 exactly: "at least MIN_IOU"
    assert status(box(0, 0.29, 0, 1)) == "not found"
    assert status(box(2, 3, 2, 3)) == "not found"  # apart both ways: no overlap, whatever the signs
    assert status(box(0, 1, 2, 3)) == "not found"  # the same columns, above it
    assert status(box(2, 3, 0, 1)) == "not found"  # the same rows, beside it
    assert status(box(-3, -2, -3, -2)) == "not found"
    assert status(box(0.5, 0.5, 0, 1), box(0.5, 0.5, 0, 1)) == "not found"  # no area on either side: IoU 0, not 0/0


def test_a_hollow_opening_has_no_error_whatever_its_protrusion():
    truth = TRUTH.assign(protrusion_m=TRUTH["protrusion_m"].where(~TRUTH["hollow"], 0.3))  # a depth given for the hollow ones
    matched = match_elements(ESTIMATES, truth, "network").set_index("element")
    assert matched.loc["h1", "status"] == "hollow" and matched.loc["h1", "estimate_m"] == 0.0
    assert np.isnan(matched.loc[["h1", "h2"], ["truth_m", "abs_error_m"]].astype(float)).all(axis=None)


def test_markdown_columns_per_source_class_means_and_counts():
    """Rows in the truth's order, the first source's status; each source's counts of its own rows, even when it
    saw fewer facades; millimetres in the table, 0.1 mm in the class means."""
    network = match_elements(ESTIMATES.assign(protrusion_m=ESTIMATES["protrusion_m"] + 0.00347), TRUTH, "network")
    on_f = TRUTH["facade"] == "f"
    stereo = match_elements(ESTIMATES.drop(index=[0, 1, 2]), TRUTH[on_f], "stereo")
    spurious = pd.concat([unmatched_estimates(ESTIMATES, network).assign(source="network"), ESTIMATES.iloc[:1].assign(source="stereo")])
    text = table1_markdown(pd.concat([network, stereo], ignore_index=True), spurious)
    tables = markdown_tables(text)
    table = tables[0]
    assert table["description"].tolist() == TRUTH["description"].tolist()
    assert list(table.columns) == [
        "facade",
        "description",
        "network (m)",
        "stereo (m)",
        "truth (m)",
        "network error (m)",
        "stereo error (m)",
        "status",
    ]
    table = table.set_index("description")
    assert table.loc["left window", ["network (m)", "stereo (m)", "truth (m)", "network error (m)", "stereo error (m)"]].tolist() == [
        "0.523",  # 0.52347
        "nan",  # stereo found no window
        "0.5",
        "0.023",
        "nan",
    ]
    assert table.loc["door", ["stereo (m)", "status"]].tolist() == ["nan", "not found"]
    assert table.loc["hollow window", "status"] == "hollow"  # network's, though stereo found nothing there
    per_class = tables[1]
    assert per_class.iloc[:, 0].tolist() == ["('network', 'window')"]
    assert per_class[["mean", "max", "count"]].values.tolist() == [["0.0235", "0.0235", "1"]]
    lines = text.splitlines()
    assert "- network: found 1 of 3 openings with a protrusion, 3 spurious instance(s)" in lines
    assert "- stereo: found 0 of 2 openings with a protrusion, 1 spurious instance(s)" in lines
    assert list(tables[2].columns) == list(PAPER.columns) and tables[2]["case"].tolist() == PAPER["case"].tolist()


def test_an_element_without_a_description_still_counts():
    matched = match_elements(ESTIMATES, TRUTH.assign(description=np.nan), "network")  # an empty cell of ground_truth.csv
    assert markdown_tables(table1_markdown(matched, ESTIMATES.iloc[:0]))[1]["count"].tolist() == ["1"]


def test_markdown_without_a_known_error_or_a_source_column():
    truth = TRUTH[TRUTH["hollow"]]
    matched = match_elements(ESTIMATES, truth, "network")
    text = table1_markdown(matched, ESTIMATES.iloc[:2])  # spurious without a source column: all of them count
    assert "(no matched element with a known protrusion)" in text.splitlines()
    assert "- network: found 0 of 0 openings with a protrusion, 2 spurious instance(s)" in text.splitlines()


def test_table1_says_which_estimates_the_reveal_gave_and_the_depth_sources_own_error():
    estimates = ESTIMATES.assign(protrusion_source="depth", depth_protrusion_m=ESTIMATES["protrusion_m"])
    estimates.loc[1, ["protrusion_source", "depth_protrusion_m"]] = ["reveal", 0.30]  # the depth said 0.30, the reveal 0.52
    matched = match_elements(estimates, TRUTH, "network").set_index("element")
    assert matched.loc["w1", ["estimate_source", "depth_estimate_m", "estimate_m"]].tolist() == ["reveal", 0.30, 0.52]
    assert matched.loc["d1", "estimate_source"] == "" and np.isnan(matched.loc["d1", "depth_estimate_m"])
    (window,) = markdown_tables(table1_markdown(matched.reset_index(), estimates.iloc[:0]))[1].itertuples()
    assert (window.mean, window.measured, window.depth_alone_mean) == ("0.02", "1", "0.2")
