# Training of the shipped segmentation model (resources/models/segmentation-v2.pt):
# config/train-real.yaml's data, crops and schedule with a wider U-Net, ngf 22 instead of 16
# (6.4 M parameters against 3.4 M, 12.9 MB in float16 storage, under the 15 MB a shipped model
# may take), its forward pass in bfloat16 so that an epoch costs about what v1's fp32 one did
# (about 56 min on 2 cores):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-wide.yaml --cores 2
#
# bf16 needs a CPU that computes it (AVX512-BF16 or AMX) and is refused elsewhere: there, delete
# the precision line (fp32, about 1.5x the time). It writes results/models/segmentation-real-wide.pt;
# docs/models.md says how it scored and how `facade3d ship-segmentation` shipped it.
segmentation:
  weights: results/models/segmentation-real-wide.pt
  train:
    ngf: 22
    precision: bf16
