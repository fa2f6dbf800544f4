"""Element instances and protrusions (rule elements)."""

import numpy as np
from PIL import Image

from facade3d.classes import ETRIMS
from facade3d.elements import elements_table, find_elements, with_protrusions
from facade3d.exchange import atomic_path, write_png
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to

log_to(snakemake.log[0])

options = snakemake.params.options
grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
labels = np.array(Image.open(snakemake.input.labels))
points = grid.back_project(np.load(snakemake.input.depth))
elements, instances = find_elements(labels, ETRIMS, options["classes"], options["min_area_px"])
elements = with_protrusions(elements, instances, points, labels == ETRIMS.index("building"), options["band_px"], options["robust"])
table = elements_table(snakemake.wildcards.facade, elements, grid.rectification.metres_per_pixel, grid.shape, "median" if options["robust"] else "mean",
                       options["hollow_depth_m"])
with atomic_path(snakemake.output.table) as tmp:
    table.to_csv(tmp, index=False, lineterminator="\n")
write_png(snakemake.output.instances, instances.astype(np.uint16))
