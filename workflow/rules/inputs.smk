# Per facade: the checked inputs and what they hold (image size, corners, survey and control points).
rule inputs:
    input:
        unpack(facade_inputs),
    output:
        summary="results/{facade}/inputs.json",
    log:
        "logs/inputs/{facade}.log",
    benchmark:
        "logs/benchmark/inputs/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        row=lambda wildcards: samples.loc[[wildcards.facade]],
        sheet=config["samples"],
        crs=config["crs"],
        min_control_points=RESECTION_MIN_POINTS if RESECTION else MIN_CONTROL_POINTS,
    script:
        "../scripts/check_inputs.py"
