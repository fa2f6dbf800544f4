"""The campaign summary: deviations, registration outcomes, Table 1 (rule summary)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import json
from pathlib import Path

import pandas as pd

from facade3d.deviation.summary import campaign_summary, summary_markdown
from facade3d.exchange import write_json, write_text
from facade3d.logs import log_to

log_to(snakemake.log[0])


def by_facade(paths):
    """Each facade's record, by the facade ids the rule gives (in the order of its inputs)."""
    return {facade: json.loads(Path(p).read_text()) for facade, p in zip(snakemake.params.facades, paths, strict=True)}


summary = campaign_summary(by_facade(snakemake.input.deviations), by_facade(snakemake.input.registrations))
markdown = summary_markdown(summary)
tables = [p for p in snakemake.input.table1 if p.endswith(".csv")]
if tables:
    summary["table1"] = json.loads(pd.read_csv(tables[0]).to_json(orient="records"))
    markdown += "\n\n" + Path(tables[0]).with_suffix(".md").read_text()
write_json(snakemake.output.summary, summary)
write_text(snakemake.output.markdown, markdown)
