# The textured facade model: grid Delaunay (or Poisson) mesh of the registered cloud, hollow
# openings cut out, diffuse + normal maps; mesh.obj/.mtl, mesh.glb, mesh.ply, georef.json.
rule mesh:
    input:
        cloud=rules.register.output.cloud,
        registration=rules.register.output.record,
        elements=rules.elements.output.table,
        rectified=rules.rectify.output.image,
    output:
        obj="results/{facade}/mesh.obj",
        mtl="results/{facade}/mesh.mtl",
        glb="results/{facade}/mesh.glb",
        ply="results/{facade}/mesh.ply",
        diffuse="results/{facade}/diffuse.png",
        normal="results/{facade}/normal.png",
        georef="results/{facade}/georef.json",
        stats="results/{facade}/mesh.json",
    log:
        "logs/mesh/{facade}.log",
    benchmark:
        "logs/benchmark/mesh/{facade}.tsv"
    conda:
        "../../environment.yml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        grid=config["grid"],
        options=config["mesh"],
    script:
        "../scripts/mesh.py"
