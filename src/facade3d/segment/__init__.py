"""Facade segmentation.

- :mod:`.datasets`   loaders of the labelled facade sets (CMP, LabelMeFacade, RueMonge, synthetic) and their fixed splits
- :mod:`.train_data` the torch dataset and joint image/label augmentation
- :mod:`.pix2pix`    U-Net-256 generator (reference state-dict layout) and 70x70 PatchGAN
- :mod:`.network`    training (pix2pix or cross-entropy), checkpoints, prediction
- :mod:`.metrics`    pixel accuracy, IoU, confusion matrix, colour MSE
"""
