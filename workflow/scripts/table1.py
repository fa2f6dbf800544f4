"""The paper's Table 1 from every facade's elements (rule table1)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import pandas as pd

from facade3d.exchange import atomic_path
from facade3d.logs import log_to
from facade3d.table1 import match_elements, table1_markdown, unmatched_estimates

log_to(snakemake.log[0])

truth = pd.read_csv(snakemake.input.truth)
matched, spurious = [], []
for source in snakemake.params.sources:
    estimates = pd.concat([pd.read_csv(p) for p in snakemake.input[source]], ignore_index=True)
    matched.append(match_elements(estimates, truth, source))
    spurious.append(unmatched_estimates(estimates, matched[-1]).assign(source=source))
matched = pd.concat(matched, ignore_index=True)
with atomic_path(snakemake.output.table) as tmp:
    matched.to_csv(tmp, index=False, lineterminator="\n", float_format="%.4f")
with atomic_path(snakemake.output.markdown) as tmp:
    tmp.write_text(table1_markdown(matched, pd.concat(spurious, ignore_index=True)), encoding="utf-8")
