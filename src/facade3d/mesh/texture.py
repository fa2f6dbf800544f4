"""Texture maps of the facade mesh and its texture coordinates.

The rectified photo covers the same facade rectangle as the grid: grid pixel
(u, v) covers the image area [u, u + 1] x W / grid_w by [v, v + 1] x H / grid_h,
so a vertex at grid pixel (u, v) (centres on integers) has the normalised image
position ((u + 0.5) / grid_w, (v + 0.5) / grid_h) from the image's top-left corner.

- glTF puts the texture-coordinate origin at the image's **top-left** (t down):
  that position as it is.
- OBJ and PLY (and OpenGL) put it at the **bottom-left** (t up): t = 1 - position.

``diffuse.png`` is the rectified photo (capped to ``max_size`` on its longer side,
aspect kept; a power of two is not needed by glTF 2.0 or the tools we target).
``normal.png`` is a tangent-space normal map made from the photo: height =
``normal_strength`` x grey level (0..1, in texels), optionally Gaussian-blurred,
Sobel gradients, n = (-dh/dx, +dh/dy_down, 1) normalised, i.e. the **OpenGL
convention** (+X right, +Y up in texture space, +Z out of the surface), which glTF,
Blender, Unity and three.js expect (DirectX-style maps, as Unreal uses, have the
green channel flipped). Encoded (n + 1) / 2 x 255: a flat surface is
(128, 128, 255) and blue never drops below 128. Brightness as height is a visual
cue, not a measurement (light mortar reads as raised).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ORIGINS = ("top-left", "bottom-left")


@dataclass(frozen=True)
class TextureSettings:
    """Texture settings (the ``mesh.texture`` config section)."""

    max_size: int = 4096
    normal_strength: float = 8.0
    normal_blur_px: float = 1.0

    def __post_init__(self) -> None:
        if self.max_size < 16:
            raise ValueError(f"texture max_size must be >= 16 px, got {self.max_size}")
        if self.normal_strength <= 0:
            raise ValueError(f"normal_strength must be > 0, got {self.normal_strength}")
        if self.normal_blur_px < 0:
            raise ValueError(f"normal_blur_px must be >= 0, got {self.normal_blur_px}")


def diffuse_texture(image: np.ndarray, max_size: int) -> np.ndarray:
    """The rectified photo (h, w, 3) uint8, shrunk (area average) so its longer side is at most ``max_size``."""
    import cv2

    image = _rgb(image)
    height, width = image.shape[:2]
    scale = max_size / max(height, width)
    if scale >= 1.0:
        return image
    size = (max(1, round(width * scale)), max(1, round(height * scale)))
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


def normal_map(image: np.ndarray, strength: float, blur_px: float) -> np.ndarray:
    """Tangent-space normal map (h, w, 3) uint8 (OpenGL convention, +Y up) from an RGB image (h, w, 3) uint8."""
    import cv2

    grey = cv2.cvtColor(_rgb(image), cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    if blur_px > 0:
        grey = cv2.GaussianBlur(grey, (0, 0), blur_px)
    height = strength * grey
    dx = cv2.Sobel(height, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE) / 8.0  # per texel
    dy_down = cv2.Sobel(height, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE) / 8.0
    normal = np.dstack([-dx, dy_down, np.ones_like(dx)])  # +Y up = against the image rows
    normal /= np.linalg.norm(normal, axis=2, keepdims=True)
    return np.clip(np.rint((normal + 1.0) * 0.5 * 255.0), 0, 255).astype(np.uint8)


def texture_coordinates(grid_uv: np.ndarray, grid_shape: tuple[int, int], origin: str) -> np.ndarray:
    """Texture coordinates (n, 2) in [0, 1] of grid pixels (n, 2) on a (grid_h, grid_w) grid;
    ``origin`` ``top-left`` (glTF) or ``bottom-left`` (OBJ, PLY)."""
    if origin not in ORIGINS:
        raise ValueError(f"texture origin must be one of {', '.join(ORIGINS)}, got {origin!r}")
    grid_uv = np.asarray(grid_uv, dtype=np.float64)
    grid_h, grid_w = grid_shape
    st = (grid_uv + 0.5) / np.array([grid_w, grid_h], dtype=np.float64)
    if origin == "bottom-left":
        st[:, 1] = 1.0 - st[:, 1]
    return st


def vertex_colours(image: np.ndarray, grid_uv: np.ndarray, grid_shape: tuple[int, int]) -> np.ndarray:
    """RGB (n, 3) uint8 of each vertex: the image averaged over grid pixels (area), sampled
    bilinearly at the vertices' grid pixels (n, 2)."""
    import cv2
    from scipy.ndimage import map_coordinates

    grid_h, grid_w = grid_shape
    cells = cv2.resize(_rgb(image), (grid_w, grid_h), interpolation=cv2.INTER_AREA).astype(np.float64)
    grid_uv = np.asarray(grid_uv, dtype=np.float64)
    rows, cols = grid_uv[:, 1], grid_uv[:, 0]
    channels = [map_coordinates(cells[..., k], [rows, cols], order=1, mode="nearest") for k in range(3)]
    return np.clip(np.rint(np.column_stack(channels)), 0, 255).astype(np.uint8)


def _rgb(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an RGB image (h, w, 3) uint8, got {image.dtype} {image.shape}")
    return image
