# The sample sheet, the checks run before any job, and the input functions
# (the plan of facade3d.targets: what each facade gets and each stage reads).
import os

from facade3d.samples import (
    check_campaign,
    facade_id_regex,
    photo_memory_mb,
    read_sample_sheet,
)
from facade3d.targets import (
    BROUGHT_WEIGHTS_CHECK,
    RELIEF_TRAINING_DIR,
    TRAINING_DIR,
    VARIETY_TRAINING_DIR,
    Plan,
    campaign_files,
)

samples = read_sample_sheet(config["samples"])
validate(samples, "../../config/schemas/samples.schema.yaml", set_default=False)
PLAN = Plan(config, samples, campaign_files(config))
# Files the synthetic campaign writes are checked by its rule; all others now
# (before_run), or each facade's by its inputs job (per_facade).
check_campaign(
    samples,
    config["samples"],
    config["crs"],
    pending=PLAN.pending_checks(),
    min_control_points=PLAN.min_control_points,
)


wildcard_constraints:
    facade=facade_id_regex(),
    source="network|stereo|ground_truth",


def of_facade(method):
    """An input function calling the plan's ``method`` with the job's facade."""
    return lambda wildcards: method(wildcards.facade)


def depth_source(wildcards):
    """The depth source of a job: the configured one, or the compared one in its path."""
    return getattr(wildcards, "source", config["depth"]["source"])


def depth_inputs(wildcards):
    return PLAN.depth_inputs(wildcards.facade, depth_source(wildcards))


def campaign_report_outputs():
    """The campaign's files, photos and label previews marked for the HTML report."""
    marked = []
    for path in PLAN.campaign:
        name = os.path.basename(path)
        scene = os.path.basename(os.path.dirname(path))
        if name.endswith(".jpg") and not name.endswith("_right.jpg"):
            path = report(
                path,
                caption="../report/campaign_photo.rst",
                category="Demo campaign",
                labels={"scene": scene, "file": name},
            )
        elif name.endswith("_labels_rgb.png"):
            path = report(
                path,
                caption="../report/campaign_labels.rst",
                category="Demo campaign",
                labels={"scene": scene, "file": name},
            )
        marked.append(path)
    return marked
