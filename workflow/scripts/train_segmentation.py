"""Train the facade segmentation network (rule train_segmentation)."""

import logging

from facade3d.checkpoint import pick_device
from facade3d.classes import SCHEMES
from facade3d.logs import log_to
from facade3d.segment.datasets import load_split, training_records
from facade3d.segment.network import SegmentationSettings, train_segmentation
from facade3d.segment.train_data import CropAugment, SegmentationTensors, SquareAugment

log_to(snakemake.log[0])

options = dict(snakemake.params.training)
seed = snakemake.params.seed
data = snakemake.params.data
splits = {d["layout"]: load_split(d["layout"], d["root"], seed) for d in data}  # test parts are never used here
sizes = {layout: {part: len(records) for part, records in s.items()} for layout, s in splits.items()}
logging.getLogger("train_segmentation").info("training data: %s", sizes)
device = pick_device(options.pop("device"))
options.pop("data")
settings = SegmentationSettings(**options, seed=seed, threads=snakemake.threads)
scheme = SCHEMES[settings.scheme]
augment = SquareAugment() if settings.short_side is None else CropAugment()
train = SegmentationTensors(training_records(splits, settings.repeat), scheme, augment, seed=seed, short_side=settings.short_side)
validation = SegmentationTensors([r for s in splits.values() for r in s["val"]], scheme, short_side=settings.short_side)
train_segmentation(
    train,
    validation if len(validation) else None,
    snakemake.output.weights,
    settings,
    {"datasets": sizes, "repeat": settings.repeat, "split_seed": seed, "augment": repr(augment)},
    device,
)
