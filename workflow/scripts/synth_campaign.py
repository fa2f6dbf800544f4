"""Build the synthetic demo campaign (rule synth_campaign)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.logs import log_to
from facade3d.synth.campaign import CampaignSettings, generate_campaign

log_to(snakemake.log[0])

settings = CampaignSettings(
    width=snakemake.params.width,
    height=snakemake.params.height,
    seed=snakemake.params.seed,
    supersample=snakemake.params.supersample,
)
generate_campaign(snakemake.input.recipe, snakemake.params.outdir, settings)
