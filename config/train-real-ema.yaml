# A candidate for the shipped segmentation model: config/train-real.yaml's data and network with
# the learning rate held (no decay: the relief trainings over-fit while it fell, docs/models.md),
# a moving average of the weights validated and kept (ema_decay 0.999, about the last 10 epochs'
# steps), compiled (needs g++) and 80 epochs to fit a session on 2 CPU cores (about an hour):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-ema.yaml --cores 2
#
# It writes results/models/segmentation-real-ema.pt; docs/models.md says how it scored.
segmentation:
  weights: results/models/segmentation-real-ema.pt
  train:
    epochs: 80
    decay_share: 0
    ema_decay: 0.999
    compile: true
