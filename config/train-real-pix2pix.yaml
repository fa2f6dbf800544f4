# The paper's Pix2Pix (U-Net-256 generator + 70x70 PatchGAN, GAN + 100 x L1, Adam 2e-4, beta1 0.5)
# on config/train-real.yaml's data and native-aspect crops, at the shipped U-Net's width (ngf 16,
# ndf 16), for a comparison with the cross-entropy U-Net on the same splits: one pix2pix step
# costs about 6 cross-entropy steps on 2 CPU cores, so 15 epochs take about 40 minutes:
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-pix2pix.yaml --cores 2
#
# It writes results/models/segmentation-real-pix2pix.pt; docs/models.md says how it compared.
segmentation:
  weights: results/models/segmentation-real-pix2pix.pt
  train:
    model: pix2pix
    ngf: 16
    ndf: 16
    epochs: 15
    learning_rate: 0.0002
    beta1: 0.5
    decay_share: 0
    class_weighting: none
