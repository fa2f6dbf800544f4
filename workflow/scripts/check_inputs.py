"""Check one facade's inputs and summarise them (rule inputs)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

import pandas as pd

from facade3d.exchange import write_json
from facade3d.logs import log_to
from facade3d.samples import check_campaign, input_summary
from facade3d.synth.campaign import check_sheet_matches

log_to(snakemake.log[0])

row = snakemake.params.row
if "campaign_sheet" in snakemake.input.keys():
    generated = pd.read_csv(snakemake.input.campaign_sheet, sep="\t", dtype=str, keep_default_na=False)
    check_sheet_matches(row.astype(str).reset_index(drop=True), generated, snakemake.params.sheet)
check_campaign(row, snakemake.params.sheet, snakemake.params.crs, min_control_points=snakemake.params.min_control_points, decode=True)
write_json(snakemake.output.summary, input_summary(row.iloc[0], snakemake.params.crs))
