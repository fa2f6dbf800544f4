# Several overlapping photos of one facade stitched into one view (rows listing photos with ';').
rule mosaic:
    input:
        images=of_facade(PLAN.photos),
    output:
        image="results/{facade}/mosaic.png",
        transforms="results/{facade}/mosaic.json",
    log:
        "logs/mosaic/{facade}.log",
    benchmark:
        "logs/benchmark/mosaic/{facade}.tsv"
    wildcard_constraints:
        facade=PLAN.mosaic_pattern(),
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=lambda wildcards, input: photo_memory_mb(
            input.images, floor_mb=4000, headroom=3.0
        ),
        runtime=10,
    params:
        seed=config["seed"],
    script:
        "../scripts/mosaic.py"


# The facade side isolated and perspective-corrected: rectified.png and its homography.
rule rectify:
    input:
        unpack(of_facade(PLAN.rectify_inputs)),
    output:
        image=report(
            "results/{facade}/rectified.png",
            caption="../report/rectified.rst",
            category="Facades",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "rectified photo"},
        ),
        transform="results/{facade}/rectify.json",
    log:
        "logs/rectify/{facade}.log",
    benchmark:
        "logs/benchmark/rectify/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=lambda wildcards, input: photo_memory_mb([input.image]),
        runtime=5,
    params:
        row=of_facade(PLAN.row),
        max_size=config["rectify"]["max_size"],
        min_confidence=config["rectify"]["auto_min_confidence"],
        seed=config["seed"],
        default_focal_factor=config["camera"]["default_focal_factor"],
    script:
        "../scripts/rectify.py"
