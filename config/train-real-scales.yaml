# A candidate for the shipped segmentation model: config/train-real.yaml's data, network and
# schedule with the native-aspect crops drawn at a wider scale range (0.5-1.5 instead of
# 0.75-1.33: street photos' windows are about 13 px at the 288 px short side, CMP's 21 px,
# the synthetic façades' 50 px), compiled (needs g++; about 1.2x faster steps):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-scales.yaml --cores 2
#
# It writes results/models/segmentation-real-scales.pt; docs/models.md says how it scored.
segmentation:
  weights: results/models/segmentation-real-scales.pt
  train:
    crop_scale: [0.5, 1.5]
    compile: true
