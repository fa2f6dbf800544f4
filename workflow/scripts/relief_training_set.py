"""Render the relief training set (rule relief_training_set)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.logs import log_to
from facade3d.synth.campaign import read_generator
from facade3d.synth.relief import generate_relief_set

log_to(snakemake.log[0])

settings = snakemake.params.settings
generate_relief_set(
    snakemake.params.outdir,
    snakemake.params.data_root if settings["real"] else None,
    seed=settings["seed"],
    synthetic=settings["synthetic"],
    variety=settings["variety"],
    generator=read_generator(snakemake.input.recipe),
    photo_views=settings["views"],
    real=tuple(settings["real"]),
    processes=snakemake.threads,
    photo_relief={"recess_m": settings["recess_m"], "per_opening_share": settings["per_opening_share"]},
)
