"""Facade segmentation: dataset loaders (the networks land with the segmentation stage)."""
