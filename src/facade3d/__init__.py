"""facade3d: georeferenced, textured 3D facade models from photos and a survey.

The library holds all the logic of the Snakemake workflow; it knows nothing
of Snakemake. Modules by topic:

- :mod:`facade3d.classes`  class schemes and palettes (the one place for them)
- :mod:`facade3d.crs`      every coordinate-reference-system step (pyproj)
- :mod:`facade3d.camera`   the pinhole camera (OpenCV conventions)
- :mod:`facade3d.survey`   survey CSV reader
- :mod:`facade3d.gcp`      ODM-style ``gcp_list.txt`` reader and writer
- :mod:`facade3d.samples`  sample sheet and campaign input checks
- :mod:`facade3d.corners`  the facade corners of a sheet row
- :mod:`facade3d.errors`   the errors raised for bad input
- :mod:`facade3d.rectify`  rectification (given, automatic or survey corners; mosaics)
- :mod:`facade3d.resection` space resection of the photos and the survey's wall planes
- :mod:`facade3d.plane`    plane fits and in-plane axes the geometry stages share
- :mod:`facade3d.grid`     the façade grid the networks' outputs live on
- :mod:`facade3d.depth`    single-image depth (FCRN), relief on the wall plane (``depth.relief``), stereo, the scale fit
- :mod:`facade3d.segment`  façade segmentation (pix2pix / U-Net), training and evaluation
- :mod:`facade3d.splits`   fixed train / validation / test splits of every dataset
- :mod:`facade3d.training` what the trainings share: learning-rate schedule, resumable state
- :mod:`facade3d.checkpoint` network checkpoints: weights, provenance, checksums, shipped models
- :mod:`facade3d.models`   brought weights checked before the first façade job
- :mod:`facade3d.elements` element instances and protrusions
- :mod:`facade3d.openings` openings and raised features from the survey
- :mod:`facade3d.cloud`    the labelled point cloud
- :mod:`facade3d.features` feature identification and clearing
- :mod:`facade3d.georeference` registration on the survey's walls (method resection)
- :mod:`facade3d.register` the paper's similarity and point-to-surface refinement
- :mod:`facade3d.protrusion` protrusion refinement on the registered cloud
- :mod:`facade3d.mesh`     Delaunay mesh, textures, OBJ / glTF / PLY export
- :mod:`facade3d.deviation` deviation from the survey and the true mesh (distances, statistics, figures, files, summaries)
- :mod:`facade3d.table1`   the paper's Table 1
- :mod:`facade3d.heritage` elevation frame, orthophoto, DXF drawing, CityJSON (``heritage.accuracy``: against a synthetic truth, for benchmarks)
- :mod:`facade3d.report`   figures of the HTML report
- :mod:`facade3d.exchange` PLY, image and JSON writers (all or nothing)
- :mod:`facade3d.synth`    synthetic campaigns with exact ground truth (``synth.variety``: recipes drawn from a seed; ``synth.relief``: relief training views)
- :mod:`facade3d.fetch`    the public labelled datasets fetched into ``data_root``, verified
- :mod:`facade3d.cli`      the ``facade3d`` command
- :mod:`facade3d.jobs`, :mod:`facade3d.logs` what workflow jobs need from their environment, logging
- :mod:`facade3d.worker` the job worker: a local run's jobs forked from one process that imported their packages
"""

__version__ = "0.1.0"
