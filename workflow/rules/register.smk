# The cloud georeferenced on the survey: similarity from control points, then the
# terminating point-to-surface refinement and the protrusions: cloud_registered.ply/.las, registration.json.
rule register:
    input:
        unpack(register_inputs),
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
        row=lambda wildcards: ROWS[wildcards.facade],
        crs=config["crs"],
        options=config["registration"],
    script:
        "../scripts/register.py"
