# The report's 3D view of each facade: one self-contained page (WebGL, works from file://)
# with mesh.glb and its texture, the deviation colours and the survey points.
rule viewer:
    input:
        glb=rules.mesh.output.glb,
        deviation=rules.evaluate.output.ply,
        survey=of_facade(PLAN.survey),
    output:
        html=report(
            "results/{facade}/viewer.html",
            caption="../report/viewer.rst",
            category="Facades",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "3D model"},
        ),
    log:
        "logs/viewer/{facade}.log",
    benchmark:
        "logs/benchmark/viewer/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/viewer.py"
