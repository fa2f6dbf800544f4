# facade3d: georeferenced, textured 3D facade models from photos and a survey.
import os

from snakemake.utils import min_version, validate

from facade3d.jobs import import_from_checkout

min_version("9.0")

# Every job imports facade3d from this checkout's src/, also inside a `--sdm conda`
# environment (environment.yml holds the dependencies, not facade3d itself).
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


rule all:
    default_target: True
    input:
        PLAN.all_outputs(),
