# Oracle mode: the synthetic campaign's exact depth and labels, so the geometry stages
# are measured apart from the networks.
#   .venv/bin/snakemake --cores all --configfile config/oracle.yaml
depth:
  source: ground_truth
segmentation:
  source: ground_truth
