# The camera resected from the control points and the wall planes fitted to the survey:
# resection.json (poses, planes, every control point's errors or the reason it is unused).
rule resect:
    input:
        unpack(of_facade(PLAN.resect_inputs)),
    output:
        record="results/{facade}/resection.json",
    log:
        "logs/resect/{facade}.log",
    benchmark:
        "logs/benchmark/resect/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        row=of_facade(PLAN.row),
        crs=config["crs"],
        options=config["registration"]["resection"],
        seed=config["seed"],
        default_focal_factor=config["camera"]["default_focal_factor"],
    script:
        "../scripts/resect.py"


# The cloud georeferenced on the survey: wall pixels on the resected camera's rays cut with the
# survey's wall planes and the depth's relief (method resection), or the paper's similarity from
# control points with the point-to-surface refinement (method similarity): cloud_registered.ply/.las,
# registration.json.
rule register:
    input:
        unpack(of_facade(PLAN.register_inputs)),
        cloud=rules.features.output.cloud,
        elements=rules.elements.output.table,
        depth=rules.depth.output.depth,
        depth_info=rules.depth.output.info,
        transform=rules.rectify.output.transform,
        rectified=rules.rectify.output.image,
    output:
        cloud="results/{facade}/cloud_registered.ply",
        las="results/{facade}/cloud_registered.las",
        record=report(
            "results/{facade}/registration.json",
            caption="../report/registration.rst",
            category="Registration",
            labels={"facade": "{facade}", "figure": "record"},
        ),
        plot=report(
            "results/{facade}/registration.png",
            caption="../report/registration.rst",
            category="Registration",
            labels={"facade": "{facade}", "figure": "errors and iterations"},
        ),
    log:
        "logs/register/{facade}.log",
    benchmark:
        "logs/benchmark/register/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        row=of_facade(PLAN.row),
        crs=config["crs"],
        options={k: v for k, v in config["registration"].items() if k != "resection"},
        seed=config["seed"],
        hollow_depth_m=config["elements"]["hollow_depth_m"],
    script:
        "../scripts/register.py"
