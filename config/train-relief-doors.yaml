# The view-slope candidate's training data without its view slopes (docs/models.md: a single-variable
# check, not shipped): FCRN-18, image only, started from v1's weights, on a relief set whose photos
# made 3D draw a depth per opening on half of the façades and doors up to 1.2 m deep. About 5 min for
# the relief set and 1.5 min per epoch on 2 quiet CPU cores (the first epoch compiles: 3 min):
#
#   snakemake train_depth --configfile config/train-relief.yaml config/train-relief-doors.yaml --cores 2
#
# It rewrites results/training/relief (other settings than v1's set) and needs g++ for compile.
relief_training_set:
  recess_m: {door: [0.1, 1.2], shop: [0.1, 0.8]}
  per_opening_share: 0.5
depth:
  weights: results/models/depth-relief-doors.pt
  train:
    init_from: resources/models/depth-relief-v1.pt
    epochs: 6
    compile: true
