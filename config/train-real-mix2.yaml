# A candidate that was not shipped (session 20): config/train-real.yaml's data, network, crops and
# schedule with LabelMeFacade's training photos three times per epoch and both synthetic recipes'
# twice (1 286 images an epoch instead of v1's 750), so that the street views gain weight without
# diluting the synthetic façades. Compiled (needs g++; about 1.2x faster steps):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-mix2.yaml --cores 2
#
# It writes results/models/segmentation-real-mix2.pt; docs/models.md says how it scored.
segmentation:
  weights: results/models/segmentation-real-mix2.pt
  train:
    repeat: {labelmefacade: 3, synthetic: 2, synthetic_variety: 2}
    compile: true
