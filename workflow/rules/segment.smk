# The facade segmentation network (Pix2Pix, or the same U-Net with cross-entropy), trained on
# the synthetic facades and the configured real labelled sets (their train/validation parts).
rule train_segmentation:
    input:
        **PLAN.segmentation_training_inputs(),
    output:
        weights=PLAN.segmentation_training_output,
    log:
        "logs/train_segmentation/train_segmentation.log",
    benchmark:
        "logs/benchmark/train_segmentation/train_segmentation.tsv"
    conda:
        "../../environment.yml"
    threads: 2
    resources:
        mem_mb=1500,
        runtime=240,
        gpu=0,
    params:
        data=PLAN.segmentation_training_data(),
        training=config["segmentation"]["train"],
        seed=config["seed"],
    script:
        "../scripts/train_segmentation.py"


# The facade's labels on its grid: labels.png (eTRIMS index), labels_rgb.png (palette), and
# labels_full.png at the rectified photo's size.
rule segment:
    input:
        unpack(of_facade(PLAN.segment_inputs)),
        rectified=rules.rectify.output.image,
        transform=rules.rectify.output.transform,
        depth_info=rules.depth.output.info,
    output:
        labels="results/{facade}/labels.png",
        preview=report(
            "results/{facade}/labels_rgb.png",
            caption="../report/labels.rst",
            category="Facades",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "segmentation"},
        ),
        full="results/{facade}/labels_full.png",
        info="results/{facade}/segment.json",
    log:
        "logs/segment/{facade}.log",
    benchmark:
        "logs/benchmark/segment/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    params:
        source=config["segmentation"]["source"],
        grid=config["grid"],
        reference_weights=config["segmentation"]["reference_weights"],
    script:
        "../scripts/segment.py"
