"""Facade segmentation.

- :mod:`.datasets`   loaders of the labelled facade sets (CMP, LabelMeFacade, RueMonge, synthetic) and their fixed splits
- :mod:`.train_data` the torch dataset, joint image/label augmentation (square or native-aspect crops), class weights
- :mod:`.pix2pix`    U-Net-256 generator (reference state-dict layout) and 70x70 PatchGAN
- :mod:`.network`    training (pix2pix or cross-entropy), checkpoints, prediction (square or tiles)
- :mod:`.metrics`    confusion matrix, pixel accuracy, IoU (numbers in, numbers out)
- :mod:`.evaluation` a network's scores on labelled facades and on every fixed test split
"""
