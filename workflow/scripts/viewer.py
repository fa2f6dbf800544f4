"""The 3D view of one facade for the report (rule viewer)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.logs import log_to
from facade3d.survey import read_survey
from facade3d.viewer import write_viewer

log_to(snakemake.log[0])

inputs = snakemake.input
write_viewer(snakemake.output.html, inputs.glb, inputs.deviation, read_survey(inputs.survey), snakemake.wildcards.facade)
