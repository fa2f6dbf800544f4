"""Train FCRN-Depth (rule train_depth)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from pathlib import Path

from facade3d.checkpoint import pick_device
from facade3d.depth.network import TrainingSettings, train_fcrn, training_datasets
from facade3d.logs import log_to

log_to(snakemake.log[0])

options = snakemake.params.training
settings = TrainingSettings(
    resnet_depth=options["resnet_depth"],
    target=options["target"],
    epochs=options["epochs"],
    batch_size=options["batch_size"],
    learning_rate=options["learning_rate"],
    decay_share=options["decay_share"],
    seed=snakemake.params.seed,
    threads=snakemake.threads,
    relief_crop=tuple(options["relief_crop"]),
    compile=options["compile"],
    view_slopes=options["view_slopes"],
    init_from=options["init_from"],
    ema_decay=options["ema_decay"],
    precision=options["precision"],
)
train, validation, record = training_datasets(
    Path(snakemake.input.training_set).parent, settings, options["rectified"], options["make3d"], options["nyu"]
)
train_fcrn(train, validation, snakemake.output.weights, settings, record, pick_device(options["device"]))
