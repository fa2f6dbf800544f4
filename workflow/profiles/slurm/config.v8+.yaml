# SLURM runs: `snakemake --profile workflow/profiles/slurm` (snakemake-executor-plugin-slurm).
# Every job is submitted with sbatch; finished jobs are found with sacct (slurmdbd accounting),
# or squeue with `slurm-status-command: squeue` where accounting is off.
# Tested on a real one-node cluster: tests/test_slurm.py and tests/cluster/README.md.
executor: slurm

# Most jobs in the queue (submitted or running) at once.
jobs: 50

# Every rule declares its own threads, mem_mb and runtime (workflow/rules/*.smk); these are
# the fallbacks for a rule that does not. mem_mb includes Snakemake itself, which runs
# inside every job (~300 MB): below ~400 MB a job is killed where memory is enforced.
default-resources:
  # Minutes (sbatch --time).
  runtime: 10
  # Megabytes (sbatch --mem).
  mem_mb: 1000
  # Unset: the cluster's default partition (sinfo's `*`) and the account sacctmgr gives
  # you. Set them here when your site needs them:
  # slurm_partition: batch
  # slurm_account: my_project

# Each facade's short per-stage jobs (seconds each; every SLURM job costs ~5 s of
# Snakemake start-up inside it, plus queueing) run together as one SLURM job per facade.
# A group starts once its outside inputs (the campaign, the trained weights) exist and
# asks for the largest threads/mem_mb of its jobs.
groups:
  inputs: facade
  rectify: facade
  mosaic: facade
  depth: facade
  depth_compare: facade
  segment: facade
  elements: facade
  elements_compare: facade
  cloud: facade
  features: facade
  register: facade

# GPUs for the training rules: train_depth declares gpu=0 (CPU). To train on a GPU node,
# uncomment; `gpu: 1` becomes `sbatch --gpus=1` (`gpu_model: a100` makes it
# `--gpus=a100:1`; or `gres: "gpu:1"` for `--gres=gpu:1`, never both). torch then picks
# the GPU (config: depth.train.device: auto). Same for train_segmentation when it lands.
# set-resources:
#   train_depth:
#     gpu: 1
#     slurm_partition: gpu
#     # cpus_per_gpu: 8
#     # slurm_extra: "'--qos=gpu'"

# Seconds to wait for an output to appear on the shared file system after its job ended.
latency-wait: 60
# Retry a failed job once (node failure, preemption); a real error fails twice.
retries: 1
# First sacct/squeue check this many seconds after a submission (the plugin's default is
# 40); later checks back off by 10 s while nothing finished. Small: the jobs here are short.
slurm-init-seconds-before-status-checks: 5
# Redo jobs whose output an interrupted run left half-written.
rerun-incomplete: true
printshellcmds: true
show-failed-logs: true
