# A candidate that was not shipped (session 19): config/train-real.yaml's data, network,
# crops and schedule with LabelMeFacade's 90 training photos three times per epoch (930 images
# an epoch instead of 750): v1 calls 60 % of the windows in its own LabelMeFacade training photos
# building, where CMP's and the synthetic façades' windows it fits. Compiled (needs g++; about
# 1.2x faster steps):
#
#   snakemake train_segmentation --configfile config/train-real.yaml config/train-real-labelme3.yaml --cores 2
#
# It writes results/models/segmentation-real-labelme3.pt; docs/models.md says how it scored.
segmentation:
  weights: results/models/segmentation-real-labelme3.pt
  train:
    repeat: {labelmefacade: 3}
    compile: true
