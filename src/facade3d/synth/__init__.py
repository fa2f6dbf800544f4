"""Synthetic survey campaigns with exact ground truth.

- :mod:`.geometry`  facades with openings and ledges -> labelled triangle mesh
- :mod:`.texture`   procedural materials (stone, plaster, glass, ...)
- :mod:`.render`    ray-cast photos, exact depth and label maps (open3d)
- :mod:`.campaign`  the demo campaign (historic + modern case studies) from a recipe
- :mod:`.training`  randomized facades for training the networks
"""
