# Deviation of the model from the survey (the paper's nearest-survey-point measure) and,
# where a reference mesh is known, the signed distance to it; the survey-only baseline beside it.
rule evaluate:
    input:
        unpack(of_facade(PLAN.evaluate_inputs)),
        mesh=rules.mesh.output.ply,
        transform=rules.rectify.output.transform,
    output:
        csv="results/{facade}/deviation.csv",
        ply="results/{facade}/deviation.ply",
        histogram=report(
            "results/{facade}/deviation_hist.png",
            caption="../report/deviation_hist.rst",
            category="Deviation",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "histograms"},
        ),
        map=report(
            "results/{facade}/deviation_map.png",
            caption="../report/deviation_map.rst",
            category="Deviation",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "map"},
        ),
        record="results/{facade}/deviation.json",
    log:
        "logs/evaluate/{facade}.log",
    benchmark:
        "logs/benchmark/evaluate/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1500,
        runtime=10,
    params:
        grid=config["grid"],
        options=config["deviation"],
    script:
        "../scripts/evaluate.py"


# The campaign at a glance: every facade's deviation and registration outcome, and Table 1.
rule summary:
    input:
        unpack(lambda wildcards: PLAN.summary_inputs()),
    output:
        summary="results/summary.json",
        markdown=report(
            "results/summary.md", caption="../report/summary.rst", category="Summary"
        ),
    log:
        "logs/summary/summary.log",
    benchmark:
        "logs/benchmark/summary/summary.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        facades=PLAN.labelled,
    script:
        "../scripts/summary.py"
