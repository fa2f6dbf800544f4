# Training of segmentation-v1 (the shipped model before v2; v2 adds config/train-real-wide.yaml) on real
# labelled façades plus both synthetic recipes, on 2 CPU cores (about 80 min):
#
#   snakemake train_segmentation --configfile config/train-real.yaml --cores 2
#
# then `facade3d ship-segmentation` (see docs/models.md) scores it on every test split and
# writes the shipped file with its provenance. Resumable: a stopped run continues from
# results/models/segmentation-real.pt.partial.
#
# `compile: true` under train: trains through torch.compile, about 1.2x faster here at the same
# validation scores (docs/performance.md, needs g++), with another random stream for dropout than
# the shipped run; left off so that this file is the shipped model's recipe.
segmentation:
  weights: results/models/segmentation-real.pt
  train:
    model: unet_ce
    ngf: 16
    epochs: 100
    batch_size: 8
    learning_rate: 0.0005
    beta1: 0.9
    decay_share: 0.5
    class_weighting: median_frequency
    short_side: 288
    data: [cmp, labelmefacade, ruemonge, synthetic, synthetic_variety]
