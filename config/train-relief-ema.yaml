# v1's recipe with a moving average of the weights (docs/models.md: a single-variable check of
# issue 18's epoch-to-epoch swings): FCRN-18 from random weights on v1's relief set, validated and
# kept as the exponential moving average of its weights and BatchNorm statistics over about the
# last 500 steps (ema_decay 0.998, ~2 epochs); the history also scores the network itself. About
# 10 min for the relief set and 1.5 min per epoch on 2 quiet CPU cores (needs g++ for compile):
#
#   snakemake train_depth --configfile config/train-relief.yaml config/train-relief-ema.yaml --cores 2
depth:
  weights: results/models/depth-relief-ema.pt
  train:
    ema_decay: 0.998
    compile: true
