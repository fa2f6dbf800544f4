"""Rectification: facade sides isolated and perspective-corrected.

- :mod:`.homography`  corners -> upright rectangle, point mapping both ways, warping
- :mod:`.auto`        corners found from vanishing points when none are given
- :mod:`.mosaic`      several overlapping photos stitched into one view
"""

from .homography import Rectification, rectify_from_corners

__all__ = ["Rectification", "rectify_from_corners"]
