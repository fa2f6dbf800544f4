# v1's recipe trained longer with the moving average of config/train-relief-ema.yaml (docs/models.md,
# not shipped: it over-fits after epoch 16): 24 epochs, the learning rate falling over the last 30 %. About
# 10 min for the relief set and 36 min of training on 2 quiet CPU cores (needs g++ for compile):
#
#   snakemake train_depth --configfile config/train-relief.yaml config/train-relief-ema.yaml config/train-relief-long.yaml --cores 2
depth:
  weights: results/models/depth-relief-long.pt
  train:
    epochs: 24
