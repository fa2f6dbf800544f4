"""The facade's labels on its grid (rule segment)."""

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.exchange import write_png
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to

log_to(snakemake.log[0])

grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
labels = grid.resample(np.array(Image.open(snakemake.input.oracle[0])), fill=ETRIMS.index("various")).astype(np.uint8)
write_png(snakemake.output.labels, labels)
write_png(snakemake.output.preview, ETRIMS.colorize(labels))
