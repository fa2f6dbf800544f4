# The paper's configuration: FCRN with a ResNet-50 encoder, trained long on a large
# synthetic set (plus real RGB-D when you point make3d/nyu at a folder), and Pix2Pix at
# the reference's width on the real labelled facades. Meant for a GPU or a long run:
#   .venv/bin/snakemake --cores all --configfile config/paper.yaml
depth:
  weights: results/models/fcrn_resnet50.pt
  train:
    resnet_depth: 50
    epochs: 60
    batch_size: 16
    learning_rate: 0.0001
training_set:
  count: 5000
  width: 640
  height: 480
segmentation:
  weights: results/models/segmentation_pix2pix_ngf64.pt
  train:
    model: pix2pix
    ngf: 64
    ndf: 64
    epochs: 200
    data: [synthetic, labelmefacade, cmp]
