"""facade3d: georeferenced, textured 3D facade models from photos and a survey.

The library holds all the logic of the Snakemake workflow; it knows nothing
of Snakemake. Modules by topic:

- :mod:`facade3d.classes`  class schemes and palettes (the one place for them)
- :mod:`facade3d.crs`      every coordinate-reference-system step (pyproj)
- :mod:`facade3d.camera`   the pinhole camera (OpenCV conventions)
- :mod:`facade3d.survey`   survey CSV reader
- :mod:`facade3d.gcp`      ODM-style ``gcp_list.txt`` reader and writer
- :mod:`facade3d.resection` space resection of the photos and the survey's wall planes
- :mod:`facade3d.georeference` registration on the survey's walls (method resection)
- :mod:`facade3d.register` the paper's similarity and point-to-surface refinement
- :mod:`facade3d.samples`  sample sheet and campaign input checks
- :mod:`facade3d.exchange` PLY and image writers
- :mod:`facade3d.synth`    synthetic campaigns with exact ground truth (``synth.variety``: recipes drawn from a seed)
"""

__version__ = "0.1.0"
