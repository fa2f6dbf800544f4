# v1's recipe with the moving average held at the full rate, on three times the views (docs/models.md:
# issue 18's over-fitting check; run, not shipped: it over-fits after epoch 5 and scores worse on the
# photos): 1 500 demo-recipe and 2 100 generalization-recipe façades (v1: 500 / 700) and 9 training
# views of each real photo made 3D (v1: 3), each with its own drawn relief, camera and sun; validation
# and test views as many per photo as v1's.
# About 14 min for the relief set and 3.4-5 min per epoch after the first, compiling one (8 min), on
# 2 CPU cores (needs g++ for compile):
#
#   snakemake train_depth --configfile config/train-relief.yaml config/train-relief-ema.yaml config/train-relief-views.yaml --cores 2
#
# It rewrites results/training/relief (other settings than v1's set).
relief_training_set:
  synthetic: 1500
  variety: 2100
  views: {train: 9, val: 1, test: 1}
depth:
  weights: results/models/depth-relief-views.pt
  train:
    epochs: 12
    decay_share: 0
