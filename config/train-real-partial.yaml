# A candidate that was not shipped (session 21): config/train-real.yaml's data, network, crops and schedule, with
# LabelMeFacade's *building* labels read in its training part as "building, window or door".
# LabelMeFacade outlines some of a street view's windows and doors and paints the rest of the
# wall building (often whole upper floors), so plain cross-entropy teaches the network to call
# unlabelled windows wall on exactly the photos users bring. Its validation and test parts keep
# the labels as drawn. Compiled (needs g++; about 1.2x faster steps):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-partial.yaml --cores 2
#
# It writes results/models/segmentation-real-partial.pt. It found twice LabelMeFacade's labelled
# windows but called much else window (window IoU 0.178 against v1's 0.237): docs/models.md.
segmentation:
  weights: results/models/segmentation-real-partial.pt
  train:
    partial_labels: {labelmefacade: {building: [building, window, door]}}
    compile: true
