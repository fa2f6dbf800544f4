# The facade's heritage documentation, from one elevation frame (the registered wall's
# vertical plane): the orthophoto (RGBA, its georeferencing sidecar, a preview with a
# scale bar), the DXF elevation drawing in facade-plane metres and its PNG preview, and a CityJSON 2.0
# Building (LoD3, with Window and Door surfaces); openings take their surveyed
# outline's fitted shape where the survey has one.
rule heritage:
    input:
        mesh=rules.mesh.output.ply,
        diffuse=rules.mesh.output.diffuse,
        elements=rules.elements.output.table,
        cloud=rules.register.output.cloud,
        registration=rules.register.output.record,
        transform=rules.rectify.output.transform,
        survey=of_facade(PLAN.survey),
    output:
        orthophoto="results/{facade}/orthophoto.png",
        orthophoto_sidecar="results/{facade}/orthophoto.json",
        orthophoto_preview=report(
            "results/{facade}/orthophoto_preview.png",
            caption="../report/orthophoto.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "orthophoto"},
        ),
        dxf=report(
            "results/{facade}/elevation.dxf",
            caption="../report/drawing.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "DXF elevation drawing"},
        ),
        dxf_preview=report(
            "results/{facade}/elevation_preview.png",
            caption="../report/elevation_preview.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "DXF elevation drawing (preview)"},
        ),
        cityjson=report(
            "results/{facade}/facade.city.json",
            caption="../report/cityjson.rst",
            category="Heritage outputs",
            subcategory="{facade}",
            labels={"facade": "{facade}", "figure": "CityJSON LoD3"},
        ),
    log:
        "logs/heritage/{facade}.log",
    benchmark:
        "logs/benchmark/heritage/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=15,
    params:
        grid=config["grid"],
        options=config["heritage"],
        outline_codes=config["registration"]["outline_codes"],
        outline_link_m=config["registration"]["outline_link_m"],
    script:
        "../scripts/heritage.py"
