"""Train FCRN-Depth (rule train_depth)."""

import logging
from pathlib import Path

from facade3d.checkpoint import pick_device
from facade3d.depth.datasets import ConcatDepth, DepthAugment, TorchDepthDataset, load_make3d, load_nyu, load_synthetic
from facade3d.depth.fcrn import INPUT_SIZE, OUTPUT_SIZE
from facade3d.depth.network import TrainingSettings, train_fcrn
from facade3d.depth.relief_data import ReliefCrops, load_relief_set
from facade3d.logs import log_to
from facade3d.splits import split

log_to(snakemake.log[0])

options = snakemake.params.training
seed = snakemake.params.seed
settings = TrainingSettings(
    resnet_depth=options["resnet_depth"],
    target=options["target"],
    epochs=options["epochs"],
    batch_size=options["batch_size"],
    learning_rate=options["learning_rate"],
    decay_share=options["decay_share"],
    seed=seed,
    threads=snakemake.threads,
    relief_crop=tuple(options["relief_crop"]),
)
if options["target"] == "relief":
    root = Path(snakemake.input.training_set).parent
    parts = {part: load_relief_set(root, part) for part in ("train", "val")}  # test views are never used here
    data = {"relief": {part: views.sizes() for part, views in parts.items()}}
    train = ReliefCrops(parts["train"], augment=True, seed=seed, size=settings.relief_crop)
    validation = ReliefCrops(parts["val"], augment=False)
else:
    datasets = [load_synthetic(Path(snakemake.input.training_set).parent, rectified=options["rectified"])]
    if options["make3d"]:
        datasets.append(load_make3d(options["make3d"]))
    if options["nyu"]:
        datasets.append(load_nyu(options["nyu"]))
    splits = {dataset.layout: split(dataset.names, seed) for dataset in datasets}  # test parts are never used here
    data = {layout: {part: len(names) for part, names in parts.items()} for layout, parts in splits.items()}

    def part(name):
        return ConcatDepth([d.subset(splits[d.layout][name]) for d in datasets])

    train = TorchDepthDataset(part("train"), DepthAugment(INPUT_SIZE), seed=seed, size=INPUT_SIZE, target_size=OUTPUT_SIZE)
    validation = TorchDepthDataset(part("val"), None, size=INPUT_SIZE, target_size=OUTPUT_SIZE)
logging.getLogger("train_depth").info("training data: %s", data)
train_fcrn(train, validation, snakemake.output.weights, settings, {"datasets": data, "split_seed": seed}, pick_device(options["device"]))
