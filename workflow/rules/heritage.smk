# The facade's elevation orthophoto on its vertical plane: orthophoto.png (RGBA), its
# georeferencing sidecar, and a preview with a scale bar.
rule orthophoto:
    input:
        mesh=rules.mesh.output.ply,
        diffuse=rules.mesh.output.diffuse,
        cloud=rules.register.output.cloud,
        registration=rules.register.output.record,
        transform=rules.rectify.output.transform,
    output:
        image="results/{facade}/orthophoto.png",
        sidecar="results/{facade}/orthophoto.json",
        preview=report(
            "results/{facade}/orthophoto_preview.png",
            caption="../report/orthophoto.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "orthophoto"},
        ),
    log:
        "logs/orthophoto/{facade}.log",
    benchmark:
        "logs/benchmark/orthophoto/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        grid=config["grid"],
        options=config["heritage"],
    script:
        "../scripts/orthophoto.py"


# The DXF elevation drawing in facade-plane metres: outline, openings, ledges, survey points.
rule drawing:
    input:
        elements=rules.elements.output.table,
        cloud=rules.register.output.cloud,
        registration=rules.register.output.record,
        transform=rules.rectify.output.transform,
        survey=lambda wildcards: samples.loc[wildcards.facade, "survey"],
    output:
        dxf=report(
            "results/{facade}/elevation.dxf",
            caption="../report/drawing.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "DXF elevation drawing"},
        ),
    log:
        "logs/drawing/{facade}.log",
    benchmark:
        "logs/benchmark/drawing/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        grid=config["grid"],
        options=config["heritage"],
    script:
        "../scripts/drawing.py"


# The facade as a CityJSON 2.0 Building, LoD3 with Window and Door surfaces.
rule cityjson:
    input:
        elements=rules.elements.output.table,
        cloud=rules.register.output.cloud,
        registration=rules.register.output.record,
        transform=rules.rectify.output.transform,
    output:
        cityjson=report(
            "results/{facade}/facade.city.json",
            caption="../report/cityjson.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "CityJSON LoD3"},
        ),
    log:
        "logs/cityjson/{facade}.log",
    benchmark:
        "logs/benchmark/cityjson/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        grid=config["grid"],
        options=config["heritage"],
    script:
        "../scripts/cityjson.py"
