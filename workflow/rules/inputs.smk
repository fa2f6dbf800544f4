# Brought network weights, checked once before any facade job: kind, checksum, provenance,
# architecture (a depth model given as segmentation weights stops the run here).
rule check_weights:
    input:
        **PLAN.brought_weights,
    output:
        report=BROUGHT_WEIGHTS_CHECK,
    log:
        "logs/check_weights/check_weights.log",
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        reference_segmentation=config["segmentation"]["reference_weights"],
    script:
        "../scripts/check_weights.py"


# Per facade: the checked inputs and what they hold (image size, corners, survey and control points).
rule inputs:
    input:
        unpack(of_facade(PLAN.facade_inputs)),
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
        row=of_facade(PLAN.sheet_row),
        sheet=config["samples"],
        crs=config["crs"],
        min_control_points=PLAN.min_control_points,
    script:
        "../scripts/check_inputs.py"
