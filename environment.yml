# The facade3d environment for conda users: `conda env create -f environment.yml`.
# Python and pip come from conda-forge; every package comes from PyPI with the exact
# pins of pyproject.toml (tests/test_environment.py keeps the two lists equal), so
# conda and pip users run the same builds. Workflow jobs (also `--sdm conda` ones) import
# facade3d from the checkout's src/ (the Snakefile puts it on PYTHONPATH); for the
# `facade3d` command: `pip install -e . --no-deps`.
name: facade3d
channels:
  - conda-forge
  - nodefaults
dependencies:
  - python=3.11
  - pip
  - pip:
      - numpy==2.4.6
      - scipy==1.17.1
      - pandas==3.1.2
      - pyproj==3.7.2
      - pillow==13.0.0
      - matplotlib==3.11.2
      - opencv-python-headless==5.1.0.95
      - open3d-cpu==0.20.0; sys_platform == 'linux' and platform_machine == 'x86_64'
      - open3d==0.20.0; sys_platform != 'linux' or platform_machine != 'x86_64'
      - pymeshlab==2025.7.post1
      - torch==2.13.0
      - snakemake[reports]==9.27.1
      - pyyaml==6.0.4
      - jsonschema==4.26.0
      - plyfile==1.1.5
      - mapbox-earcut==2.1.0
      - shapely==2.2.0
      - tabulate==0.10.0
      - laspy==2.7.0
      - trimesh==4.12.2
      - pygltflib==1.16.5
      - ezdxf==1.4.5
      - cjio==0.10.1
      - snakemake-executor-plugin-slurm==2.8.0
      - threadpoolctl==3.8.0
      - pytest==9.2.0
      - snakefmt==2.1.0
      - ruff==0.17.7
