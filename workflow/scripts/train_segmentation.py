"""Train the facade segmentation network (rule train_segmentation)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.checkpoint import pick_device
from facade3d.logs import log_to
from facade3d.segment.network import SegmentationSettings, train_segmentation, training_tensors

log_to(snakemake.log[0])

options = dict(snakemake.params.training)
device = pick_device(options.pop("device"))
options.pop("data")
settings = SegmentationSettings(**options, seed=snakemake.params.seed, threads=snakemake.threads)
train, validation, record = training_tensors({d["layout"]: d["root"] for d in snakemake.params.data}, settings)
train_segmentation(train, validation, snakemake.output.weights, settings, record, device)
