# facade3d: georeferenced, textured 3D facade models from photos and a survey.
import os
import sys

from snakemake.utils import min_version, validate

# The workflow and every job import facade3d from this checkout's src/ (not another facade3d
# installed in the environment), also inside a `--sdm conda` environment (environment.yml
# holds the dependencies, not facade3d itself).
sys.path.insert(0, os.path.join(workflow.basedir, "src"))
from facade3d import worker
from facade3d.jobs import import_from_checkout

min_version("9.0")

import_from_checkout(os.path.join(workflow.basedir, "src"))


configfile: "config/config.yaml"


validate(config, "config/schemas/config.schema.yaml")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/synth.smk"
include: "workflow/rules/inputs.smk"
include: "workflow/rules/rectify.smk"
include: "workflow/rules/depth.smk"
include: "workflow/rules/segment.smk"
include: "workflow/rules/elements.smk"
include: "workflow/rules/register.smk"
include: "workflow/rules/mesh.smk"
include: "workflow/rules/heritage.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/report.smk"


# A local run's jobs run as children of one worker that imported their packages once
# (config `worker`, facade3d.worker); jobs that start before it listens run on their own,
# and so do cluster jobs and jobs in `--sdm` environments, whose interpreter is another.
onstart:
    if (
        config["worker"]
        and workflow.local_exec
        and not workflow.deployment_settings.deployment_method
    ):
        worker.start(os.path.join(workflow.basedir, "workflow", "scripts"))


onsuccess:
    worker.stop()


onerror:
    worker.stop()


rule all:
    default_target: True
    input:
        PLAN.all_outputs(),
