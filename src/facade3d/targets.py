"""What the workflow plans for a campaign: the façades, their final products, each stage's inputs.

:class:`Plan` holds the sample sheet and the configuration the Snakefile reads (plain
dicts, no Snakemake); the rules' input functions call its methods with the ``facade``
wildcard. Paths are relative to the working directory. Everything a method needs from
the file system (which oracle files exist) is looked up once, when the plan is made:
Snakemake calls input functions once per job.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Collection

import pandas as pd

from .checkpoint import is_own_model, training_output
from .errors import InputError
from .gcp import MIN_CONTROL_POINTS, RESECTION_MIN_POINTS
from .samples import oracle_depth_path, oracle_labels_path, row_files, row_images, sheet_files
from .segment.datasets import DATA_FOLDERS

CAMPAIGN_DIR = "results/campaign"
#: The synthetic campaign's ground truth (the default ``ground_truth``: there only when the campaign runs).
CAMPAIGN_GROUND_TRUTH = f"{CAMPAIGN_DIR}/ground_truth.csv"
TRAINING_DIR = "results/training/synthetic"
VARIETY_TRAINING_DIR = "results/training/variety"
RELIEF_TRAINING_DIR = "results/training/relief"
BROUGHT_WEIGHTS_CHECK = "results/models/brought_weights.json"
#: Each labelled façade's final products under ``results/<facade>/``.
FACADE_PRODUCTS = (
    "mesh.glb",
    "deviation.json",
    "orthophoto.png",
    "elevation.dxf",
    "facade.city.json",
    "cloud_registered.las",
    "registration.png",
    "elevation_preview.png",
    "viewer.html",
)
#: Peak RSS of FCRN training at batch 4 (benchmarks/depth.py speed), MB, by ResNet depth.
FCRN_TRAINING_RSS_MB = {18: 950, 34: 1170, 50: 2710}


def relief_cache_mb(index: str | os.PathLike[str]) -> float:
    """Megabytes of the relief set under ``index`` (its index.csv) decoded, as the depth training keeps
    its views (:class:`facade3d.depth.relief_data.ReliefCrops` with ``cache``): 3 bytes of colour and 4
    of float32 relief per pixel of every view. Image sizes come from the files' headers."""
    from PIL import Image

    root = os.path.dirname(index)
    pixels = 0
    for name in pd.read_csv(index, usecols=["image"])["image"]:
        with Image.open(os.path.join(root, name)) as image:
            pixels += image.width * image.height
    return pixels * 7 / 1e6


def campaign_files(config: dict) -> list[str]:
    """The files the synthetic campaign rule writes (none when it is off)."""
    settings = config["synthetic_campaign"]
    if not settings["enabled"]:
        return []
    from .synth.campaign import campaign_files as names
    from .synth.campaign import load_recipe

    recipe = load_recipe(settings["recipe"], config["seed"], (settings["width"], settings["height"]))
    return [f"{CAMPAIGN_DIR}/{name}" for name in names(recipe)]


def brought_weights(config: dict) -> dict[str, str]:
    """The network weights the configuration brings (outside results/models/), by role."""
    wanted = {
        "segmentation": config["segmentation"]["source"] == "network",
        "depth": "network" in {config["depth"]["source"], *config["table1"]["compare_sources"]},
    }
    return {role: config[role]["weights"] for role, used in wanted.items() if used and not is_own_model(config[role]["weights"])}


class Plan:
    """The jobs a configuration plans for a checked sample sheet.

    config : the validated workflow configuration (``config/config.yaml`` and overrides).
    samples : the sheet of :func:`facade3d.samples.read_sample_sheet`, indexed by façade.
    campaign : the files the synthetic campaign rule writes (:func:`campaign_files`).
    exists : whether a file is there (``os.path.exists``; a test passes its own).
    """

    def __init__(self, config: dict, samples: pd.DataFrame, campaign: Collection[str] = (), exists: Callable[[str], bool] = os.path.exists):
        self.config = config
        self.samples = samples
        self.facades = list(samples.index)
        self.rows = {facade: row for facade, row in samples.iterrows()}
        self._position = {facade: i for i, facade in enumerate(self.facades)}
        self.campaign = list(campaign)
        self.resection = config["registration"]["method"] == "resection"
        self.min_control_points = RESECTION_MIN_POINTS if self.resection else MIN_CONTROL_POINTS
        # Training writes only the workflow's own models (under results/models/): a brought checkpoint is an input.
        depth, segmentation = config["depth"], config["segmentation"]
        self.depth_training_output = training_output(depth["weights"], f"fcrn_resnet{depth['train']['resnet_depth']}.pt", "depth.weights")
        self.segmentation_training_output = training_output(
            segmentation["weights"],
            f"segmentation_{segmentation['train']['model']}_ngf{segmentation['train']['ngf']}.pt",
            "segmentation.weights",
        )
        self.brought_weights = brought_weights(config)
        self._images = {facade: row_images(row) for facade, row in self.rows.items()}
        self.mosaic_facades = [f for f in self.facades if len(self._images[f]) > 1]
        self._made = set(self.campaign)
        self._exists = exists
        self._seen: dict[str, bool] = {}
        self.labelled = [f for f in self.facades if self._can_label(f)]
        self.table1_sources = [depth["source"]] + [
            s for s in config["table1"]["compare_sources"] if s != depth["source"] and self._source_available(s)
        ]
        truth = config["ground_truth"]
        if truth and truth != CAMPAIGN_GROUND_TRUTH and not self._there(truth):
            raise InputError(truth, 'ground_truth: no such file (set ground_truth: "" when there is none)')
        self._table1 = bool(truth) and self._there(truth) and len(self.labelled) == len(self.facades)

    # Campaign-wide targets.

    def pending_checks(self) -> list[str]:
        """The files :func:`facade3d.samples.check_campaign` leaves to the jobs: the synthetic campaign's
        (its rule checks them), and with ``input_checks: per_facade`` every file of the sheet (each
        façade's ``inputs`` job checks its own, so one bad file stops only its façade)."""
        if self.config["input_checks"] == "per_facade":
            return self.campaign + sheet_files(self.samples)
        return self.campaign

    def training_set_outputs(self) -> list[str]:
        return [f"{TRAINING_DIR}/index.csv"] if self.config["training_set"]["enabled"] else []

    def facade_outputs(self) -> list[str]:
        """Each façade's products (model, heritage outputs) where it can be labelled, else its depth."""
        labelled = set(self.labelled)
        outputs = []
        for f in self.facades:
            if f in labelled:
                outputs += [f"results/{f}/{name}" for name in FACADE_PRODUCTS]
            else:
                outputs.append(f"results/{f}/depth.npy")
        return outputs

    def table1_outputs(self) -> list[str]:
        """Table 1, when there is a ground truth (brought, or made by the campaign rule) and every façade has labels."""
        return ["results/table1.csv", "results/table1.md"] if self._table1 else []

    def summary_outputs(self) -> list[str]:
        """The campaign summary, when any façade gets a model."""
        return ["results/summary.json"] if self.labelled else []

    def all_outputs(self) -> list[str]:
        """Every final target of the default run (``rule all``)."""
        return [
            *self.campaign,
            *self.training_set_outputs(),
            *(f"results/{f}/inputs.json" for f in self.facades),
            *self.facade_outputs(),
            *self.table1_outputs(),
            *self.summary_outputs(),
        ]

    def table1_inputs(self) -> dict[str, str | list[str]]:
        """The ground truth, and every façade's elements.csv for each depth source of Table 1, by source."""
        main = self.config["depth"]["source"]
        by_source = {
            source: [f"results/{f}/elements.csv" if source == main else f"results/{f}/compare/{source}/elements.csv" for f in self.facades]
            for source in self.table1_sources
        }
        return {"truth": self.config["ground_truth"], **by_source}

    def summary_inputs(self) -> dict[str, list[str]]:
        """Every labelled façade's deviation and registration records, and Table 1 when it is made."""
        return {
            "deviations": [f"results/{f}/deviation.json" for f in self.labelled],
            "registrations": [f"results/{f}/registration.json" for f in self.labelled],
            "table1": self.table1_outputs(),
        }

    def mosaic_pattern(self) -> str:
        """Wildcard pattern matching only the façades whose row lists several photos."""
        return "|".join(re.escape(f) for f in self.mosaic_facades) or "(?!)"

    def train_depth_mem_mb(self, training_set: str | None = None) -> int:
        """Memory request of train_depth: the measured peak for the configured encoder, scaled with the
        batch size, plus half again; for a relief target also the decoded views the training keeps
        (:func:`relief_cache_mb` of ``training_set``, the set's index, once it exists)."""
        train = self.config["depth"]["train"]
        network = 1.5 * FCRN_TRAINING_RSS_MB[train["resnet_depth"]] * max(1.0, train["batch_size"] / 4)
        relief = train["target"] == "relief" and training_set is not None and os.path.isfile(training_set)
        return int(round(network + (1.2 * relief_cache_mb(training_set) if relief else 0), -2))

    def depth_training_set(self) -> str:
        """The training set's index of the configured depth target."""
        relief = self.config["depth"]["train"]["target"] == "relief"
        return f"{RELIEF_TRAINING_DIR if relief else TRAINING_DIR}/index.csv"

    def segmentation_training_data(self) -> list[dict[str, str]]:
        """(layout, folder) of each dataset the segmentation network trains on."""
        folders = {"synthetic": TRAINING_DIR, "synthetic_variety": VARIETY_TRAINING_DIR}
        folders.update({layout: os.path.join(self.config["data_root"], folder) for layout, folder in DATA_FOLDERS.items()})
        return [{"layout": layout, "root": folders[layout]} for layout in self.config["segmentation"]["train"]["data"]]

    def segmentation_training_inputs(self) -> dict[str, str]:
        """The synthetic training indexes of the synthetic sets used (real sets are read in place)."""
        indexes = {"synthetic": f"{TRAINING_DIR}/index.csv", "synthetic_variety": f"{VARIETY_TRAINING_DIR}/index.csv"}
        used = self.config["segmentation"]["train"]["data"]
        return {layout: index for layout, index in indexes.items() if layout in used}

    # Per-façade inputs (the input functions).

    def row(self, facade: str) -> pd.Series:
        """The façade's sheet row."""
        return self.rows[facade]

    def sheet_row(self, facade: str) -> pd.DataFrame:
        """The façade's row as a sheet of one row (what :func:`facade3d.samples.check_campaign` reads)."""
        i = self._position[facade]
        return self.samples.iloc[i : i + 1]

    def photos(self, facade: str) -> list[str]:
        """The façade's photos (several for a mosaic)."""
        return self._images[facade]

    def survey(self, facade: str) -> str:
        """The façade's survey CSV."""
        return self.rows[facade]["survey"]

    def facade_inputs(self, facade: str) -> dict[str, str | list[str]]:
        """The files a row names (photos, survey, control points, stereo partner, reference mesh), the
        campaign's sheet when the campaign rule writes them, and the check of brought weights (so no
        façade starts on unusable ones)."""
        files = row_files(self.rows[facade])
        if any(image in self._made for image in files["images"]):
            files["campaign_sheet"] = f"{CAMPAIGN_DIR}/samples.tsv"
        if self.brought_weights:
            files["weights_checked"] = BROUGHT_WEIGHTS_CHECK
        return files

    def rectify_inputs(self, facade: str) -> dict[str, str]:
        """The image the corners refer to (the photo, or the mosaic of several), the control points, the
        checked inputs, and the resection where the row has no corners (method resection: the
        surveyed wall outline gives them)."""
        inputs = {"inputs": f"results/{facade}/inputs.json", "gcp": self.rows[facade]["gcp"]}
        if facade in self.mosaic_facades:
            inputs.update(image=f"results/{facade}/mosaic.png", mosaic=f"results/{facade}/mosaic.json")
        else:
            inputs["image"] = self._images[facade][0]
        if self.resection and not self.rows[facade]["corners"]:
            inputs["resection"] = f"results/{facade}/resection.json"
        return inputs

    def depth_inputs(self, facade: str, source: str) -> dict[str, str | list[str]]:
        """What the depth ``source`` reads, and the photos and control points (the scale fit)."""
        row = self.rows[facade]
        photos = self._images[facade]
        files = {"gcp": row["gcp"], "photos": photos}
        if source == "network":
            files["weights"] = self.config["depth"]["weights"]
            if self.resection:  # its blunders stay out of the scale fit
                files["resection"] = f"results/{facade}/resection.json"
        elif source == "stereo":
            if not row["stereo_image"]:
                raise ValueError(f"depth source 'stereo' needs a stereo_image for facade {facade!r}")
            files["stereo_image"] = row["stereo_image"]
        else:
            files["oracle"] = [str(oracle_depth_path(p)) for p in photos]
        return files

    def segment_inputs(self, facade: str) -> dict[str, str | list[str]]:
        """The network, or the exact labels beside each photo (the oracle)."""
        if self.config["segmentation"]["source"] == "network":
            return {"weights": self.config["segmentation"]["weights"]}
        return {"oracle": [str(oracle_labels_path(p)) for p in self._images[facade]]}

    def resect_inputs(self, facade: str) -> dict[str, str | list[str]]:
        """The photos (their sizes and EXIF), control points and survey, once the façade's inputs are checked."""
        row = self.rows[facade]
        return {"inputs": f"results/{facade}/inputs.json", "photos": self._images[facade], "gcp": row["gcp"], "survey": row["survey"]}

    def survey_geometry_inputs(self, facade: str) -> dict[str, str]:
        """The resection and the survey, for the stages that use the survey's wall (method resection)."""
        if not self.resection:
            return {}
        return {"resection": f"results/{facade}/resection.json", "survey": self.rows[facade]["survey"]}

    def register_inputs(self, facade: str) -> dict[str, str]:
        """The control points and the survey, and the resection (method resection)."""
        row = self.rows[facade]
        return {"gcp": row["gcp"], "survey": row["survey"], **self.survey_geometry_inputs(facade)}

    def evaluate_inputs(self, facade: str) -> dict[str, str]:
        """The survey, and the reference mesh where the row names one."""
        row = self.rows[facade]
        inputs = {"survey": row["survey"]}
        if row["reference_mesh"]:
            inputs["reference"] = row["reference_mesh"]
        return inputs

    # What the plan looks up once.

    def _there(self, path) -> bool:
        """Whether a file is there or made by the campaign rule (each path looked up once)."""
        path = str(path)
        if path not in self._seen:
            self._seen[path] = path in self._made or self._exists(path)
        return self._seen[path]

    def _can_label(self, facade: str) -> bool:
        """Whether the segmentation source labels the façade: the network every one; the oracle where
        the exact labels lie beside its photos (the synthetic campaign's, or a user's)."""
        if self.config["segmentation"]["source"] == "network":
            return True
        return all(self._there(oracle_labels_path(p)) for p in self._images[facade])

    def _source_available(self, source: str) -> bool:
        """Whether every façade has what a depth source reads (a stereo partner, the exact depth)."""
        if source == "stereo":
            return all(self.samples["stereo_image"] != "")
        if source == "ground_truth":
            return all(self._there(oracle_depth_path(self._images[f][0])) for f in self.facades)
        return True
