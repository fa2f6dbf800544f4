# The synthetic demo campaign: photos, exact depth and labels, survey, control points, truth.
rule synth_campaign:
    input:
        recipe=config["synthetic_campaign"]["recipe"],
    output:
        campaign_report_outputs(),
    log:
        "logs/synth_campaign/campaign.log",
    conda:
        "../../environment.yml"
    threads: 2
    resources:
        mem_mb=3000,
        runtime=20,
    params:
        outdir=lambda wildcards, output: os.path.dirname(output[0]),
        crs=config["crs"],
        seed=config["seed"],
        width=config["synthetic_campaign"]["width"],
        height=config["synthetic_campaign"]["height"],
        supersample=config["synthetic_campaign"]["supersample"],
    script:
        "../scripts/synth_campaign.py"


# Randomized training facades with exact depth and labels for the networks.
rule synth_training_set:
    output:
        index=f"{TRAINING_DIR}/index.csv",
        images=directory(f"{TRAINING_DIR}/images"),
        depth=directory(f"{TRAINING_DIR}/depth"),
        labels=directory(f"{TRAINING_DIR}/labels"),
    log:
        "logs/synth_training_set/training_set.log",
    benchmark:
        "logs/benchmark/synth_training_set/training_set.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=750,
        runtime=30,
    params:
        outdir=lambda wildcards, output: os.path.dirname(output.index),
        facades=config["training_set"]["count"],
        width=config["training_set"]["width"],
        height=config["training_set"]["height"],
        seed=config["seed"],
    script:
        "../scripts/synth_training_set.py"


# Training facades in the generator recipe's styles (brick, timber, painted, ...), for the
# segmentation network when its data names synthetic_variety.
rule synth_variety_training_set:
    input:
        recipe=config["variety_training_set"]["recipe"],
    output:
        index=f"{VARIETY_TRAINING_DIR}/index.csv",
        images=directory(f"{VARIETY_TRAINING_DIR}/images"),
        depth=directory(f"{VARIETY_TRAINING_DIR}/depth"),
        labels=directory(f"{VARIETY_TRAINING_DIR}/labels"),
    log:
        "logs/synth_training_set/variety.log",
    benchmark:
        "logs/benchmark/synth_training_set/variety.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=750,
        runtime=30,
    params:
        outdir=lambda wildcards, output: os.path.dirname(output.index),
        facades=config["variety_training_set"]["count"],
        width=config["variety_training_set"]["width"],
        height=config["variety_training_set"]["height"],
        seed=config["seed"],
    script:
        "../scripts/synth_training_set.py"


# Rectified metric views with exact relief (both synthetic recipes, and the real labelled
# photos made 3D and textured with themselves), for a relief depth network.
rule relief_training_set:
    input:
        recipe=config["variety_training_set"]["recipe"],
    output:
        index=f"{RELIEF_TRAINING_DIR}/index.csv",
        images=directory(f"{RELIEF_TRAINING_DIR}/images"),
        relief=directory(f"{RELIEF_TRAINING_DIR}/relief"),
    log:
        "logs/relief_training_set/relief_training_set.log",
    benchmark:
        "logs/benchmark/relief_training_set/relief_training_set.tsv"
    conda:
        "../../environment.yml"
    threads: 2
    resources:
        mem_mb=3000,
        runtime=90,
    params:
        outdir=lambda wildcards, output: os.path.dirname(output.index),
        settings=config["relief_training_set"],
        data_root=config["data_root"],
    script:
        "../scripts/relief_training_set.py"
