# Element instances (blobs, fitted rectangles, polygons) and their protrusions: elements.csv.
rule elements:
    input:
        unpack(of_facade(PLAN.survey_geometry_inputs)),
        labels=rules.segment.output.labels,
        depth=rules.depth.output.depth,
        depth_info=rules.depth.output.info,
        transform=rules.rectify.output.transform,
        rectified=rules.rectify.output.image,
    output:
        table="results/{facade}/elements.csv",
        instances="results/{facade}/instances.png",
    log:
        "logs/elements/{facade}.log",
    benchmark:
        "logs/benchmark/elements/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        options=config["elements"],
        registration=config["registration"],
    script:
        "../scripts/elements.py"


# The labelled point cloud, one point per grid pixel with depth: cloud_labelled.ply.
rule cloud:
    input:
        labels=rules.segment.output.labels,
        instances=rules.elements.output.instances,
        depth=rules.depth.output.depth,
        depth_info=rules.depth.output.info,
        transform=rules.rectify.output.transform,
    output:
        cloud="results/{facade}/cloud_labelled.ply",
    log:
        "logs/cloud/{facade}.log",
    benchmark:
        "logs/benchmark/cloud/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/cloud.py"


# Elements measured on the depth of each compared source.
use rule elements as elements_compare with:
    input:
        unpack(of_facade(PLAN.survey_geometry_inputs)),
        labels=rules.segment.output.labels,
        depth=rules.depth_compare.output.depth,
        depth_info=rules.depth_compare.output.info,
        transform=rules.rectify.output.transform,
        rectified=rules.rectify.output.image,
    output:
        table="results/{facade}/compare/{source}/elements.csv",
        instances="results/{facade}/compare/{source}/instances.png",
    log:
        "logs/elements_compare/{facade}_{source}.log",
    benchmark:
        "logs/benchmark/elements_compare/{facade}_{source}.tsv"


# The paper's Table 1: every facade's protrusions against the ground truth, per depth source.
rule table1:
    input:
        unpack(lambda wildcards: PLAN.table1_inputs()),
    output:
        table="results/table1.csv",
        markdown=report(
            "results/table1.md", caption="../report/table1.rst", category="Table 1"
        ),
    log:
        "logs/table1/table1.log",
    benchmark:
        "logs/benchmark/table1/table1.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        sources=PLAN.table1_sources,
    script:
        "../scripts/table1.py"


# Feature identification and clearing (outliers, alpha shapes): cloud_features.ply.
rule features:
    input:
        cloud=rules.cloud.output.cloud,
        depth_info=rules.depth.output.info,
        transform=rules.rectify.output.transform,
    output:
        cloud="results/{facade}/cloud_features.ply",
        summary="results/{facade}/features.json",
    log:
        "logs/features/{facade}.log",
    benchmark:
        "logs/benchmark/features/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        options=config["features"],
        seed=config["seed"],
    script:
        "../scripts/features.py"
