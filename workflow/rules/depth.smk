# FCRN-Depth trained on the synthetic facades (and real RGB-D sets when configured).
rule train_depth:
    input:
        training_set=PLAN.depth_training_set(),
        init_from=config["depth"]["train"]["init_from"] or [],
    output:
        weights=PLAN.depth_training_output,
    log:
        "logs/train_depth/train_depth.log",
    conda:
        "../../environment.yml"
    threads: config["depth"]["train"]["threads"]
    resources:
        mem_mb=lambda wildcards, input: PLAN.train_depth_mem_mb(input.training_set),
        runtime=240,
        gpu=0,
    params:
        training=config["depth"]["train"],
        seed=config["seed"],
    script:
        "../scripts/train_depth.py"


# The facade's depth on its grid: depth.npy (metres), depth.png preview, depth.json.
rule depth:
    input:
        unpack(depth_inputs),
        rectified=rules.rectify.output.image,
        transform=rules.rectify.output.transform,
    output:
        depth="results/{facade}/depth.npy",
        preview=report(
            "results/{facade}/depth.png",
            caption="../report/depth.rst",
            category="Facades",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "depth"},
        ),
        info="results/{facade}/depth.json",
    log:
        "logs/depth/{facade}.log",
    benchmark:
        "logs/benchmark/depth/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 2
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        row=of_facade(PLAN.row),
        source=depth_source,
        grid=config["grid"],
        scale_fit=config["depth"]["scale_fit"],
        default_focal_factor=config["camera"]["default_focal_factor"],
    script:
        "../scripts/depth.py"


# The same depth from the other sources compared in Table 1 (table1.compare_sources).
use rule depth as depth_compare with:
    output:
        depth="results/{facade}/compare/{source}/depth.npy",
        preview="results/{facade}/compare/{source}/depth.png",
        info="results/{facade}/compare/{source}/depth.json",
    log:
        "logs/depth_compare/{facade}_{source}.log",
    benchmark:
        "logs/benchmark/depth_compare/{facade}_{source}.tsv"
