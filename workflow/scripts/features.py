"""Feature identification and clearing (rule features)."""

from facade3d.handover import hand_over

hand_over()  # the job runs in the workflow's worker when one is started (facade3d.worker)

from facade3d.classes import ETRIMS
from facade3d.cloud import read_cloud_ply, write_cloud_ply
from facade3d.exchange import write_json
from facade3d.features import FeatureSettings, identify_features
from facade3d.grid import FacadeGrid
from facade3d.logs import log_to

log_to(snakemake.log[0])

options = snakemake.params.options  # the config keys are FeatureSettings fields
settings = FeatureSettings(
    **{**options, "drop_classes": tuple(options["drop_classes"]), "feature_classes": tuple(options["feature_classes"])},
    seed=snakemake.params.seed,
)
grid = FacadeGrid.load(snakemake.input.transform, snakemake.input.depth_info)
mpp = grid.rectification.metres_per_pixel
if mpp is None:  # no real size: the facade plane in grid pixels of the rectified view's scale
    mpp = (1.0, 1.0)
cloud, summary = identify_features(read_cloud_ply(snakemake.input.cloud), ETRIMS, mpp, settings)
write_cloud_ply(
    snakemake.output.cloud,
    cloud,
    [
        f"facade {snakemake.wildcards.facade}",
        "frame as cloud_labelled.ply",
        "scalar_feature: identified feature region (1 = largest), 0 = none; feature points blue",
    ],
)
write_json(snakemake.output.summary, {**summary, "settings": settings.__dict__})
