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

# Each facade's short per-stage jobs (seconds each, while every SLURM job costs 5-15 s:
# Snakemake starts twice inside it, plus queueing and status checks) run together as one
# SLURM job per facade (`inputs`, which nothing downstream reads, as a second one). A group
# starts once its outside inputs (the campaign, the trained weights) exist and asks for
# what its jobs need at the same time (rectify ... heritage: 2 CPUs, 4000 MB).
groups:
  inputs: facade
  resect: facade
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
  mesh: facade
  evaluate: facade
  heritage: facade

# GPUs for the training rules: train_depth and train_segmentation declare gpu=0 (CPU). To train on a GPU node,
# uncomment (set-resources wins over the rule's resources). `gpu: 1` becomes
# `sbatch --gpus=1`, with `gpu_model: a100` `--gpus=a100:1`; `gres: "gpu:1"` gives
# `--gres=gpu:1` instead (never both). torch then picks the GPU (config:
# depth.train.device and segmentation.train.device: auto).
# slurm_extra takes other sbatch flags (quoted twice); --qos, --gpus, --partition, --mem,
# --time and the like are refused there: they have their own keys (qos: slurm-qos).
# set-resources:
#   train_depth:
#     gpu: 1
#     slurm_partition: gpu
#     # cpus_per_gpu: 8
#     # slurm_extra: "'--exclusive'"
#   train_segmentation:
#     gpu: 1
#     slurm_partition: gpu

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
