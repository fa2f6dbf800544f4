"""Render the randomized training facades (rules synth_training_set, synth_variety_training_set)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.logs import log_to
from facade3d.synth.campaign import read_generator
from facade3d.synth.training import generate_training_set

log_to(snakemake.log[0])

generate_training_set(
    snakemake.params.outdir,
    count=snakemake.params.facades,
    width=snakemake.params.width,
    height=snakemake.params.height,
    seed=snakemake.params.seed,
    generator=read_generator(snakemake.input.recipe) if "recipe" in snakemake.input.keys() else None,
)
