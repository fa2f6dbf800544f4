# The view-slope relief candidate of docs/models.md (not shipped: on unseen façades its doors are
# better than v1's, its windows worse). FCRN-18 with view slopes, started from v1's weights, on a
# relief set whose photos made 3D draw a depth per opening on half of the façades and doors up to
# 1.2 m deep. About 10 min for the relief set and 5 min per epoch on 2 CPU cores:
#
#   snakemake train_depth --configfile config/train-relief.yaml config/train-relief-slopes.yaml --cores 2
#
# It rewrites results/training/relief (other settings than v1's set) and needs g++ for compile
# (set compile: false without it: the same network, another random stream for dropout).
# From random weights (init_from: "") the view-slope network stayed at the flat wall's score for
# 7 epochs, hence the warm start.
relief_training_set:
  recess_m: {door: [0.1, 1.2], shop: [0.1, 0.8]}
  per_opening_share: 0.5
depth:
  train:
    view_slopes: true
    init_from: resources/models/depth-relief-v1.pt
    epochs: 6
    compile: true
