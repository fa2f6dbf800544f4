# Training of the shipped relief model (docs/models.md: depth-relief-v1): FCRN-18 on metric façade
# views with exact relief (results/training/relief: both synthetic recipes and the CMP /
# LabelMeFacade photos made 3D), about 5.4 min per epoch on 2 CPU cores:
#
#   snakemake train_depth --configfile config/train-relief.yaml --cores 2
#
# then `facade3d ship-depth` (see docs/models.md) scores it on the test views and writes the
# shipped file with its provenance. Resumable: a stopped run continues from
# results/models/depth-relief.pt.partial (with these same settings), also on another machine.
#
# `compile: true` under train: trains through torch.compile, about 1.15x faster here at the same
# validation scores (docs/performance.md, needs g++), with another random stream for dropout than
# the shipped run; left off so that this file is the shipped model's recipe.
depth:
  weights: results/models/depth-relief.pt
  train:
    target: relief
    resnet_depth: 18
    epochs: 14
    batch_size: 8
    learning_rate: 0.0001
    decay_share: 0.3
    threads: 2
    relief_crop: [128, 160]
