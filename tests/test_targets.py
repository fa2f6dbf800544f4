"""The workflow's plan: each façade's targets and each stage's inputs, from the sheet and the config."""

import copy
import re

import pandas as pd
import pytest
import yaml
from conftest import REPO
from PIL import Image

from facade3d.checkpoint import SHIPPED_SEGMENTATION
from facade3d.errors import InputError
from facade3d.samples import read_sample_sheet
from facade3d.targets import BROUGHT_WEIGHTS_CHECK, FACADE_PRODUCTS, Plan, campaign_files, relief_cache_mb

DEFAULTS = yaml.safe_load((REPO / "config" / "config.yaml").read_text())
SHIPPED_SEGMENTATION_IN_REPO = str(SHIPPED_SEGMENTATION.relative_to(REPO))


def configured(**overrides):
    """The default configuration with ``section={key: value}`` overrides."""
    config = copy.deepcopy(DEFAULTS)
    for section, values in overrides.items():
        if isinstance(values, dict):
            config[section].update(values)
        else:
            config[section] = values
    return config


@pytest.fixture(scope="module")
def demo():
    """The demo's sheet and the files its campaign rule writes."""
    return read_sample_sheet(REPO / "config" / "samples.tsv"), campaign_files(DEFAULTS)


def nothing_there(path):
    return False


def test_the_demo_plans_every_product_table1_and_the_summary(demo):
    samples, campaign = demo
    plan = Plan(DEFAULTS, samples, campaign, nothing_there)
    assert plan.facades == ["historic_front", "historic_side", "modern_front", "modern_side"]
    targets = plan.all_outputs()
    assert targets[: len(campaign)] == campaign and "results/campaign/ground_truth.csv" in campaign
    for facade in plan.facades:
        assert f"results/{facade}/inputs.json" in targets
        assert all(f"results/{facade}/{name}" in targets for name in FACADE_PRODUCTS)
    assert targets[-3:] == ["results/table1.csv", "results/table1.md", "results/summary.json"]
    assert plan.table1_sources == ["network", "stereo", "ground_truth"]
    table1 = plan.table1_inputs()
    assert table1["network"][0] == "results/historic_front/elements.csv"
    assert table1["stereo"][0] == "results/historic_front/compare/stereo/elements.csv"
    assert plan.summary_inputs()["table1"] == ["results/table1.csv", "results/table1.md"]


def test_oracle_labels_decide_which_facades_get_a_model(demo):
    """Without the exact labels a façade gets its depth only; Table 1 needs every façade labelled."""
    samples, _ = demo
    config = configured(segmentation={"source": "ground_truth"}, synthetic_campaign={"enabled": False})
    plan = Plan(config, samples, campaign_files(config), lambda path: path.startswith("results/campaign/historic/"))
    assert plan.labelled == ["historic_front", "historic_side"]
    assert "results/modern_front/depth.npy" in plan.facade_outputs()
    assert "results/modern_front/mesh.glb" not in plan.facade_outputs()
    assert plan.table1_outputs() == [] and plan.summary_outputs() == ["results/summary.json"]
    assert plan.summary_inputs()["deviations"] == ["results/historic_front/deviation.json", "results/historic_side/deviation.json"]
    assert plan.segment_inputs("historic_side") == {"oracle": ["results/campaign/historic/side_labels.png"]}
    plan = Plan(config, samples, (), nothing_there)
    assert plan.facade_outputs() == [f"results/{f}/depth.npy" for f in plan.facades] and plan.summary_outputs() == []


def test_the_file_system_is_asked_once_per_file_when_the_plan_is_made(demo):
    """Input functions run once per job: none of them looks at the disk."""
    samples, _ = demo
    asked = []
    config = configured(segmentation={"source": "ground_truth"})
    plan = Plan(config, samples, (), lambda path: asked.append(path) or True)
    made = len(asked)
    assert made == len(set(asked))
    for facade in plan.facades:
        plan.facade_inputs(facade), plan.rectify_inputs(facade), plan.segment_inputs(facade)
        plan.depth_inputs(facade, "ground_truth"), plan.register_inputs(facade), plan.evaluate_inputs(facade)
    plan.all_outputs(), plan.table1_inputs(), plan.summary_inputs()
    assert len(asked) == made


def test_compared_depth_sources_need_what_every_facade_reads(demo):
    samples, _ = demo
    unpaired = samples.copy()
    unpaired.loc["modern_side", "stereo_image"] = ""
    assert Plan(DEFAULTS, unpaired, (), nothing_there).table1_sources == ["network"]
    plan = Plan(DEFAULTS, samples, (), lambda path: path.endswith("_depth.npy"))
    assert plan.table1_sources == ["network", "stereo", "ground_truth"]
    assert plan.table1_outputs() == []  # no ground truth there, none made
    with pytest.raises(ValueError, match="needs a stereo_image for facade 'modern_side'"):
        Plan(DEFAULTS, unpaired, (), nothing_there).depth_inputs("modern_side", "stereo")


def test_depth_inputs_by_source(demo):
    samples, _ = demo
    plan = Plan(DEFAULTS, samples, (), nothing_there)
    common = {"gcp": "results/campaign/modern/gcp_list.txt", "photos": ["results/campaign/modern/oblique.jpg"]}
    assert plan.depth_inputs("modern_side", "network") == {
        **common,
        "weights": DEFAULTS["depth"]["weights"],
        "resection": "results/modern_side/resection.json",
    }
    assert plan.depth_inputs("modern_side", "stereo") == {**common, "stereo_image": "results/campaign/modern/oblique_right.jpg"}
    assert plan.depth_inputs("modern_side", "ground_truth") == {**common, "oracle": ["results/campaign/modern/oblique_depth.npy"]}
    similarity = Plan(configured(registration={"method": "similarity"}), samples, (), nothing_there)
    assert "resection" not in similarity.depth_inputs("modern_side", "network")
    assert similarity.survey_geometry_inputs("modern_side") == {}
    assert similarity.min_control_points < plan.min_control_points


def test_rows_without_corners_and_mosaics(demo):
    """A row without corners is rectified on the resected wall; a row of several photos on its mosaic."""
    samples, _ = demo
    sheet = samples.copy()
    sheet.loc["historic_front", "corners"] = ""
    sheet.loc["historic_side", "image"] = "a.jpg;b.jpg"
    plan = Plan(DEFAULTS, sheet, (), nothing_there)
    assert plan.rectify_inputs("historic_front") == {
        "inputs": "results/historic_front/inputs.json",
        "gcp": "results/campaign/historic/gcp_list.txt",
        "image": "results/campaign/historic/front.jpg",
        "resection": "results/historic_front/resection.json",
    }
    assert plan.rectify_inputs("historic_side")["image"] == "results/historic_side/mosaic.png"
    assert plan.photos("historic_side") == ["a.jpg", "b.jpg"] and plan.mosaic_facades == ["historic_side"]
    assert plan.sheet_row("historic_side").equals(sheet.loc[["historic_side"]])
    pattern = re.compile(plan.mosaic_pattern())
    assert pattern.fullmatch("historic_side") and not pattern.fullmatch("historic_front")
    assert not re.compile(Plan(DEFAULTS, samples, (), nothing_there).mosaic_pattern()).fullmatch("historic_side")
    similarity = Plan(configured(registration={"method": "similarity"}), sheet, (), nothing_there)
    assert "resection" not in similarity.rectify_inputs("historic_front")


def test_brought_weights_are_inputs_checked_before_any_facade(demo, tmp_path):
    samples, campaign = demo
    brought = tmp_path / "fcrn.pt"
    brought.write_bytes(b"weights")
    plan = Plan(configured(depth={"weights": str(brought)}), samples, campaign, nothing_there)
    assert plan.brought_weights == {"segmentation": SHIPPED_SEGMENTATION_IN_REPO, "depth": str(brought)}
    assert plan.depth_training_output == "results/models/fcrn_resnet18.pt"
    inputs = plan.facade_inputs("historic_front")
    assert inputs["weights_checked"] == BROUGHT_WEIGHTS_CHECK and inputs["campaign_sheet"] == "results/campaign/samples.tsv"
    assert "campaign_sheet" not in Plan(DEFAULTS, samples, (), nothing_there).facade_inputs("historic_front")
    oracle = configured(depth={"source": "ground_truth"}, segmentation={"source": "ground_truth"}, table1={"compare_sources": []})
    assert Plan(oracle, samples, (), nothing_there).brought_weights == {}
    shipped = Plan(DEFAULTS, samples, (), nothing_there).brought_weights  # the shipped models are checked like brought ones
    assert shipped == {"segmentation": SHIPPED_SEGMENTATION_IN_REPO, "depth": "resources/models/depth-relief-v1.pt"}


def test_per_facade_checks_leave_every_sheet_file_to_the_jobs(demo):
    samples, campaign = demo
    assert Plan(DEFAULTS, samples, campaign, nothing_there).pending_checks() == campaign
    pending = Plan(configured(input_checks="per_facade"), samples, (), nothing_there).pending_checks()
    assert "results/campaign/modern/oblique_right.jpg" in pending and "results/campaign/historic/survey.csv" in pending


def test_training_inputs_and_memory():
    plan = Plan(
        configured(depth={"train": {**DEFAULTS["depth"]["train"], "batch_size": 8}}), read_sample_sheet(REPO / "config" / "samples.tsv")
    )
    assert plan.train_depth_mem_mb() == 2800  # 1.5 x 950 MB x 8 / 4 = 2 850, to the hundred
    assert plan.depth_training_set() == "results/training/synthetic/index.csv"
    assert plan.segmentation_training_inputs() == {
        layout: f"results/training/{folder}/index.csv"
        for layout, folder in (("synthetic", "synthetic"), ("synthetic_variety", "variety"))
        if layout in DEFAULTS["segmentation"]["train"]["data"]
    }


def test_a_ground_truth_that_is_not_there_is_refused(demo):
    """A brought ground truth must exist; the campaign's own (the default) is simply absent without the campaign."""
    samples, _ = demo
    mistyped = configured(ground_truth="survey/ground_truht.csv", synthetic_campaign={"enabled": False})
    with pytest.raises(InputError, match=r"survey/ground_truht.csv: ground_truth: no such file"):
        Plan(mistyped, samples, (), nothing_there)
    without_campaign = configured(synthetic_campaign={"enabled": False})
    assert Plan(without_campaign, samples, (), nothing_there).table1_outputs() == []
    brought = configured(ground_truth="survey/truth.csv", synthetic_campaign={"enabled": False})
    assert Plan(brought, samples, (), lambda path: path == "survey/truth.csv").table1_outputs() == [
        "results/table1.csv",
        "results/table1.md",
    ]


def test_relief_training_asks_memory_for_its_decoded_views(tmp_path):
    (tmp_path / "images").mkdir()
    for name, size in (("a", (400, 300)), ("b", (12000, 12000))):  # b: a bilevel image, so that its file is small
        Image.new("1", size).save(tmp_path / "images" / f"{name}.png")
    index = tmp_path / "index.csv"
    pd.DataFrame({"id": ["a", "b"], "image": ["images/a.png", "images/b.png"]}).to_csv(index, index=False)
    assert relief_cache_mb(index) == pytest.approx((400 * 300 + 12000 * 12000) * 7 / 1e6)
    relief = configured(depth={"train": {**DEFAULTS["depth"]["train"], "target": "relief", "batch_size": 8}})
    plan = Plan(relief, read_sample_sheet(REPO / "config" / "samples.tsv"))
    assert plan.train_depth_mem_mb(str(index)) == 4100  # 1.5 x 950 MB x 8 / 4 + 1.2 x 1 008.8 MB, to the hundred
    assert plan.train_depth_mem_mb(str(tmp_path / "missing.csv")) == 2800  # a dry run before the set exists
    relative = Plan(
        configured(depth={"train": {**DEFAULTS["depth"]["train"], "batch_size": 8}}), read_sample_sheet(REPO / "config" / "samples.tsv")
    )
    assert relative.train_depth_mem_mb(str(index)) == 2800  # no views kept
