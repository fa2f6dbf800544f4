# The sample sheet, the checks run before any job, and the input functions.
import os
import re

from facade3d.samples import (
    check_campaign,
    facade_id_regex,
    oracle_depth_path,
    oracle_labels_path,
    photo_memory_mb,
    read_sample_sheet,
    row_files,
    row_images,
    sheet_files,
)
from facade3d.checkpoint import is_own_model, training_output
from facade3d.gcp import MIN_CONTROL_POINTS, RESECTION_MIN_POINTS
from facade3d.segment.datasets import DATA_FOLDERS
from facade3d.synth.campaign import campaign_files, load_recipe

CAMPAIGN_DIR = "results/campaign"
TRAINING_DIR = "results/training/synthetic"
VARIETY_TRAINING_DIR = "results/training/variety"
RELIEF_TRAINING_DIR = "results/training/relief"

samples = read_sample_sheet(config["samples"])
validate(samples, "../../config/schemas/samples.schema.yaml", set_default=False)
# Each facade's row, looked up by id: input functions run once per job, and a dict
# lookup costs a fraction of samples.loc (measured: benchmarks/campaign.py dryrun).
ROWS = {facade: row for facade, row in samples.iterrows()}
RESECTION = config["registration"]["method"] == "resection"
# Training writes only the workflow's own models (under results/models/): a brought checkpoint is an input.
DEPTH_TRAINING_OUTPUT = training_output(
    config["depth"]["weights"],
    f"fcrn_resnet{config['depth']['train']['resnet_depth']}.pt",
    "depth.weights",
)
SEGMENTATION_TRAINING_OUTPUT = training_output(
    config["segmentation"]["weights"],
    f"segmentation_{config['segmentation']['train']['model']}_ngf{config['segmentation']['train']['ngf']}.pt",
    "segmentation.weights",
)

if config["synthetic_campaign"]["enabled"]:
    CAMPAIGN_FILES = [
        f"{CAMPAIGN_DIR}/{name}"
        for name in campaign_files(
            load_recipe(
                config["synthetic_campaign"]["recipe"],
                config["seed"],
                (
                    config["synthetic_campaign"]["width"],
                    config["synthetic_campaign"]["height"],
                ),
            )
        )
    ]
else:
    CAMPAIGN_FILES = []

# Files the synthetic campaign writes are checked by its rule; all others now
# (before_run), or each facade's by its inputs job (per_facade: one bad file stops
# only its facade, so --keep-going finishes the others).
check_campaign(
    samples,
    config["samples"],
    config["crs"],
    pending=(
        CAMPAIGN_FILES + sheet_files(samples)
        if config["input_checks"] == "per_facade"
        else CAMPAIGN_FILES
    ),
    min_control_points=RESECTION_MIN_POINTS if RESECTION else MIN_CONTROL_POINTS,
)


wildcard_constraints:
    facade=facade_id_regex(),
    source="network|stereo|ground_truth",


def campaign_outputs():
    return CAMPAIGN_FILES


def campaign_report_outputs():
    """The campaign's files, photos and label previews marked for the HTML report."""
    marked = []
    for path in CAMPAIGN_FILES:
        name = os.path.basename(path)
        scene = os.path.basename(os.path.dirname(path))
        if name.endswith(".jpg") and not name.endswith("_right.jpg"):
            path = report(
                path,
                caption="../report/campaign_photo.rst",
                category="Demo campaign",
                labels={"scene": scene, "file": name},
            )
        elif name.endswith("_labels_rgb.png"):
            path = report(
                path,
                caption="../report/campaign_labels.rst",
                category="Demo campaign",
                labels={"scene": scene, "file": name},
            )
        marked.append(path)
    return marked


# Peak RSS of FCRN training at batch 4 (benchmarks/depth.py speed), MB, by ResNet depth.
FCRN_TRAINING_RSS_MB = {18: 950, 34: 1170, 50: 2710}


def train_depth_mem_mb(wildcards):
    """Memory request of train_depth: the measured peak for the configured encoder,
    scaled with the batch size, plus half again."""
    train = config["depth"]["train"]
    peak = FCRN_TRAINING_RSS_MB[train["resnet_depth"]] * max(
        1.0, train["batch_size"] / 4
    )
    return int(round(1.5 * peak, -2))


def training_set_outputs():
    if config["training_set"]["enabled"]:
        return [f"{TRAINING_DIR}/index.csv"]
    return []


MOSAIC_FACADES = [f for f in samples.index if len(row_images(ROWS[f])) > 1]


def brought_weights():
    """The network weights the configuration brings (outside results/models/), by role."""
    depth_sources = {config["depth"]["source"], *config["table1"]["compare_sources"]}
    wanted = {
        "segmentation": config["segmentation"]["source"] == "network",
        "depth": "network" in depth_sources,
    }
    return {
        role: config[role]["weights"]
        for role, used in wanted.items()
        if used and not is_own_model(config[role]["weights"])
    }


BROUGHT_WEIGHTS = brought_weights()
BROUGHT_WEIGHTS_CHECK = "results/models/brought_weights.json"


def facade_inputs(wildcards):
    """The files a facade row names (photos, survey, control points, stereo partner,
    reference mesh), the campaign's sheet when the campaign rule writes them, and the
    check of brought weights (so no facade starts on unusable ones)."""
    files = row_files(ROWS[wildcards.facade])
    if any(image in CAMPAIGN_FILES for image in files["images"]):
        files["campaign_sheet"] = f"{CAMPAIGN_DIR}/samples.tsv"
    if BROUGHT_WEIGHTS:
        files["weights_checked"] = BROUGHT_WEIGHTS_CHECK
    return files


def rectify_inputs(wildcards):
    """The image the corners refer to (the photo, or the mosaic of several), once the
    facade's inputs are checked."""
    checked = {
        "inputs": f"results/{wildcards.facade}/inputs.json",
        "gcp": ROWS[wildcards.facade]["gcp"],
    }
    if wildcards.facade in MOSAIC_FACADES:
        return {
            **checked,
            "image": f"results/{wildcards.facade}/mosaic.png",
            "mosaic": f"results/{wildcards.facade}/mosaic.json",
        }
    return {**checked, "image": row_images(ROWS[wildcards.facade])[0]}


def corner_inputs(wildcards):
    """The resection, whose surveyed wall outline gives the corners of a row without them (method resection)."""
    if RESECTION and not ROWS[wildcards.facade]["corners"]:
        return {"resection": f"results/{wildcards.facade}/resection.json"}
    return {}


def depth_inputs(wildcards):
    """What the configured depth source reads, plus the control points for the scale fit."""
    row = ROWS[wildcards.facade]
    photos = row_images(row)
    files = {
        "rectified": rules.rectify.output.image,
        "transform": rules.rectify.output.transform,
        "gcp": row["gcp"],
        "photos": photos,
    }
    source = depth_source(wildcards)
    if source == "network":
        files["weights"] = config["depth"]["weights"]
        if RESECTION:  # its blunders stay out of the scale fit
            files["resection"] = f"results/{wildcards.facade}/resection.json"
    elif source == "stereo":
        if not row["stereo_image"]:
            raise ValueError(
                f"depth source 'stereo' needs a stereo_image for facade {wildcards.facade!r}"
            )
        files["stereo_image"] = row["stereo_image"]
    else:
        files["oracle"] = [str(oracle_depth_path(p)) for p in photos]
    return files


def segment_inputs(wildcards):
    """The rectified photo and the network, or the exact labels beside each photo (the oracle)."""
    inputs = {
        "rectified": rules.rectify.output.image,
        "transform": rules.rectify.output.transform,
        "depth_info": rules.depth.output.info,
    }
    if config["segmentation"]["source"] == "network":
        inputs["weights"] = config["segmentation"]["weights"]
    else:
        photos = row_images(ROWS[wildcards.facade])
        inputs["oracle"] = [str(oracle_labels_path(p)) for p in photos]
    return inputs


def has_labels(facade):
    """Whether the configured segmentation source can label this facade (the network labels
    every facade; the oracle needs the exact labels beside the photo: the synthetic
    campaign's, or a user's)."""
    if config["segmentation"]["source"] == "network":
        return True
    label_files = [str(oracle_labels_path(p)) for p in row_images(ROWS[facade])]
    return all(f in CAMPAIGN_FILES or os.path.exists(f) for f in label_files)


def segmentation_training_data():
    """(layout, folder) of each dataset the segmentation network trains on."""
    folders = {"synthetic": TRAINING_DIR, "synthetic_variety": VARIETY_TRAINING_DIR}
    folders.update(
        {
            layout: os.path.join(config["data_root"], folder)
            for layout, folder in DATA_FOLDERS.items()
        }
    )
    return [
        {"layout": layout, "root": folders[layout]}
        for layout in config["segmentation"]["train"]["data"]
    ]


def segmentation_training_inputs(wildcards):
    """The synthetic training indexes of the synthetic sets used (real sets are read in place)."""
    used = config["segmentation"]["train"]["data"]
    indexes = {
        "synthetic": f"{TRAINING_DIR}/index.csv",
        "synthetic_variety": f"{VARIETY_TRAINING_DIR}/index.csv",
    }
    return {layout: index for layout, index in indexes.items() if layout in used}


FACADE_PRODUCTS = [
    "mesh.glb",
    "deviation.json",
    "orthophoto.png",
    "elevation.dxf",
    "facade.city.json",
    "cloud_registered.las",
    "registration.png",
    "elevation_preview.png",
    "viewer.html",
]


def facade_outputs():
    """Each facade's products (model, heritage outputs) where it can be labelled, else its depth."""
    outputs = []
    for f in samples.index:
        if has_labels(f):
            outputs += [f"results/{f}/{name}" for name in FACADE_PRODUCTS]
        else:
            outputs.append(f"results/{f}/depth.npy")
    return outputs


def depth_source(wildcards):
    """The depth source of a job: the configured one, or the compared one in its path."""
    return getattr(wildcards, "source", config["depth"]["source"])


def source_available(source):
    """Whether every facade has what a depth source reads (a stereo partner, the exact depth)."""
    if source == "stereo":
        return all(samples["stereo_image"] != "")
    if source == "ground_truth":
        paths = [str(oracle_depth_path(row_images(ROWS[f])[0])) for f in samples.index]
        return all(p in CAMPAIGN_FILES or os.path.exists(p) for p in paths)
    return True


def table1_sources():
    """The configured depth source first, then the compared ones every facade has."""
    main = config["depth"]["source"]
    return [main] + [
        s
        for s in config["table1"]["compare_sources"]
        if s != main and source_available(s)
    ]


def table1_inputs(wildcards):
    """The ground truth, and every facade's elements.csv for each depth source of Table 1, by source
    (table1 runs only where there is a ground truth, see table1_outputs)."""
    main = config["depth"]["source"]
    by_source = {
        source: [
            (
                f"results/{f}/elements.csv"
                if source == main
                else f"results/{f}/compare/{source}/elements.csv"
            )
            for f in samples.index
        ]
        for source in table1_sources()
    }
    return {"truth": config["ground_truth"], **by_source}


def table1_outputs():
    """Table 1, when there is a ground truth (brought, or made by the campaign rule) and labels."""
    truth = config["ground_truth"]
    known = truth and (truth in CAMPAIGN_FILES or os.path.exists(truth))
    if known and all(has_labels(f) for f in samples.index):
        return ["results/table1.csv", "results/table1.md"]
    return []


def evaluate_inputs(wildcards):
    row = ROWS[wildcards.facade]
    inputs = {
        "mesh": f"results/{wildcards.facade}/mesh.ply",
        "transform": rules.rectify.output.transform,
        "survey": row["survey"],
    }
    if row["reference_mesh"]:
        inputs["reference"] = row["reference_mesh"]
    return inputs


def summary_outputs():
    """The campaign summary, when any facade gets a model."""
    return ["results/summary.json"] if any(has_labels(f) for f in samples.index) else []


def resect_inputs(wildcards):
    """The photos (their sizes and EXIF), control points and survey, once the facade's inputs are checked."""
    row = ROWS[wildcards.facade]
    return {
        "inputs": f"results/{wildcards.facade}/inputs.json",
        "photos": row_images(row),
        "gcp": row["gcp"],
        "survey": row["survey"],
    }


def survey_geometry_inputs(wildcards):
    """The resection and the survey, for the stages that use the survey's wall (method resection)."""
    if not RESECTION:
        return {}
    return {
        "resection": f"results/{wildcards.facade}/resection.json",
        "survey": ROWS[wildcards.facade]["survey"],
    }


def register_inputs(wildcards):
    row = ROWS[wildcards.facade]
    return {
        "cloud": f"results/{wildcards.facade}/cloud_features.ply",
        "elements": rules.elements.output.table,
        "depth": rules.depth.output.depth,
        "depth_info": rules.depth.output.info,
        "transform": rules.rectify.output.transform,
        "rectified": rules.rectify.output.image,
        "gcp": row["gcp"],
        "survey": row["survey"],
        **survey_geometry_inputs(wildcards),
    }


def mosaic_pattern():
    """Wildcard pattern matching only the facades whose row lists several photos."""
    return "|".join(re.escape(f) for f in MOSAIC_FACADES) or "(?!)"
