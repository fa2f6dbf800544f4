"""The facade's labels on its grid (rule segment): the network on the rectified photo, or the exact labels."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.exchange import read_rgb, write_json, write_png
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to
from facade3d.segment.network import load_segmenter, predict_labels, upsample_labels

log_to(snakemake.log[0])

rectified = read_rgb(snakemake.input.rectified)
if snakemake.params.source == "network":
    model, checkpoint = load_segmenter(snakemake.input.weights, {"scheme": ETRIMS.name}, reference=snakemake.params.reference_weights)
    labels = predict_labels(model, rectified)  # the stretched rectified facade at 256x256, the paper's grid
    width, height = snakemake.params.grid
    labels = upsample_labels(labels, (height, width)) if labels.shape != (height, width) else labels
    info = {
        "source": "network",
        "weights": snakemake.input.weights,
        "sha256": checkpoint["sha256"],
        "architecture": checkpoint["architecture"],
    }
else:
    grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
    labels = grid.resample(np.array(Image.open(snakemake.input.oracle[0])), fill=ETRIMS.index("various")).astype(np.uint8)
    info = {"source": "ground_truth", "labels": list(snakemake.input.oracle)}
write_png(snakemake.output.labels, labels)
write_png(snakemake.output.preview, ETRIMS.colorize(labels))
write_png(snakemake.output.full, upsample_labels(labels, rectified.shape[:2]))
counts = np.bincount(labels.ravel(), minlength=len(ETRIMS.names))
write_json(
    snakemake.output.info,
    {
        **info,
        "scheme": ETRIMS.name,
        "grid": list(labels.shape[::-1]),
        "class_share": {name: round(float(c) / labels.size, 4) for name, c in zip(ETRIMS.names, counts)},
    },
)
