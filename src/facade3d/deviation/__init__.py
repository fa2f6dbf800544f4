"""Deviation of a facade model from the survey (the paper's evaluation) and from a true mesh.

- :mod:`.distances`  distance to the survey, signed distance to a true mesh, the survey-only baseline
- :mod:`.stats`      count, mean, RMS, median, 95th percentile, maximum
- :mod:`.evaluation` one facade: the model and the baseline measured, its deviation.json record
- :mod:`.figures`    the colour scale, histograms and maps
- :mod:`.files`      deviation.csv, .ply and the pictures of a facade
- :mod:`.summary`    the campaign summary and configurations side by side
"""
