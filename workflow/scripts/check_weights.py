"""Check the brought network weights before any facade runs (rule check_weights)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.exchange import write_json
from facade3d.logs import log_to
from facade3d.models import check_brought_weights

log_to(snakemake.log[0])

weights = {role: snakemake.input[role] for role in ("segmentation", "depth") if role in snakemake.input.keys()}
checked = check_brought_weights(**weights, reference_segmentation=snakemake.params.reference_segmentation)
write_json(snakemake.output.report, checked)
