"""Pinhole camera in OpenCV's convention.

Camera axes: x right, y down, z forward (depth). Pixel centres sit on integer
coordinates; the default principal point is ((W-1)/2, (H-1)/2). World
coordinates are local metres (see :class:`facade3d.crs.LocalOrigin`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera.

    width, height : int, pixels
    focal_px : float, focal length in pixels (square pixels)
    cx, cy : float, principal point in pixels
    rotation : (3, 3) float, world -> camera rotation
    center : (3,) float, camera centre in world metres
    """

    width: int
    height: int
    focal_px: float
    cx: float
    cy: float
    rotation: np.ndarray
    center: np.ndarray

    def __post_init__(self) -> None:
        rotation = np.asarray(self.rotation, dtype=np.float64)
        center = np.asarray(self.center, dtype=np.float64)
        if rotation.shape != (3, 3):
            raise ValueError(f"rotation must be (3, 3), got {rotation.shape}")
        if center.shape != (3,):
            raise ValueError(f"center must be (3,), got {center.shape}")
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9):
            raise ValueError("rotation is not orthonormal")
        if self.width <= 0 or self.height <= 0 or self.focal_px <= 0:
            raise ValueError(f"bad camera size {self.width}x{self.height} or focal {self.focal_px}")
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "center", center)

    @classmethod
    def look_at(
        cls,
        eye: np.ndarray,
        target: np.ndarray,
        width: int,
        height: int,
        focal_px: float,
        up: np.ndarray = (0.0, 0.0, 1.0),
    ) -> PinholeCamera:
        """Camera at ``eye`` looking at ``target`` with world ``up`` appearing upwards."""
        eye = np.asarray(eye, dtype=np.float64)
        forward = np.asarray(target, dtype=np.float64) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("look_at: viewing direction is parallel to up")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])
        return cls(width, height, float(focal_px), (width - 1) / 2.0, (height - 1) / 2.0, rotation, eye)

    @property
    def intrinsics(self) -> np.ndarray:
        """(3, 3) calibration matrix K."""
        return np.array([[self.focal_px, 0.0, self.cx], [0.0, self.focal_px, self.cy], [0.0, 0.0, 1.0]])

    def shifted(self, right_m: float) -> PinholeCamera:
        """The same camera moved ``right_m`` metres along its own x axis (a stereo partner)."""
        return PinholeCamera(
            self.width, self.height, self.focal_px, self.cx, self.cy, self.rotation, self.center + right_m * self.rotation[0]
        )

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (n, 3) -> camera coordinates (n, 3)."""
        return (np.atleast_2d(np.asarray(points, dtype=np.float64)) - self.center) @ self.rotation.T

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (n, 3) -> pixels (n, 2) and depth along the optical axis (n,), metres."""
        cam = self.to_camera(points)
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = self.focal_px * cam[:, :2] / z[:, None] + np.array([self.cx, self.cy])
        return uv, z

    def pixel_rays(self, step: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Unit ray directions (h, w, 3) in world and their z-component scale (h, w).

        ``step`` < 1 supersamples: rays are laid on a grid of ``1/step`` per pixel,
        centred on the pixel centres. Depth along the axis = t_hit * scale.
        """
        n = int(round(1.0 / step))
        offsets = (np.arange(n) - (n - 1) / 2.0) / n
        us = (np.arange(self.width)[:, None] + offsets[None, :]).ravel()
        vs = (np.arange(self.height)[:, None] + offsets[None, :]).ravel()
        u, v = np.meshgrid(us, vs)
        cam = np.stack([(u - self.cx) / self.focal_px, (v - self.cy) / self.focal_px, np.ones_like(u)], axis=-1)
        norm = np.linalg.norm(cam, axis=-1)
        directions = (cam / norm[..., None]) @ self.rotation
        return directions, 1.0 / norm

    def back_project(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) with depth along the axis (n,) -> world points (n, 3)."""
        pixels = np.asarray(pixels, dtype=np.float64)
        depth = np.asarray(depth, dtype=np.float64)
        cam = np.column_stack([(pixels[:, 0] - self.cx) / self.focal_px * depth, (pixels[:, 1] - self.cy) / self.focal_px * depth, depth])
        return cam @ self.rotation + self.center

    def as_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "focal_px": self.focal_px,
            "cx": self.cx,
            "cy": self.cy,
            "K": self.intrinsics.tolist(),
            "rotation_world_to_camera": self.rotation.tolist(),
            "center": self.center.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> PinholeCamera:
        return cls(
            int(data["width"]),
            int(data["height"]),
            float(data["focal_px"]),
            float(data["cx"]),
            float(data["cy"]),
            np.array(data["rotation_world_to_camera"]),
            np.array(data["center"]),
        )


#: ``intrinsics_for``'s source of a focal length read from EXIF (the resection may override it).
EXIF_FOCAL_SOURCE = "EXIF"


def intrinsics_for(
    width: int,
    height: int,
    focal_px: float | None = None,
    cx: float | None = None,
    cy: float | None = None,
    exif_focal_px: float | None = None,
    default_focal_factor: float = 1.2,
) -> tuple[np.ndarray, str]:
    """Calibration matrix K (3, 3) of a photo and where its focal length came from.

    Focal length: the sample sheet's ``focal_px``, else EXIF, else
    ``default_focal_factor`` x the longer image side (1.2 ~ a 50 mm-equivalent
    lens on a 3:2 frame ... a typical phone is 0.8-1.0). Principal point: the
    sheet's, else the image centre ((W-1)/2, (H-1)/2).
    """
    if focal_px is not None and np.isfinite(focal_px):
        focal, source = float(focal_px), "sample sheet"
    elif exif_focal_px is not None:
        focal, source = float(exif_focal_px), EXIF_FOCAL_SOURCE
    else:
        focal, source = default_focal_factor * max(width, height), f"default ({default_focal_factor} x longer side)"
    cx = (width - 1) / 2.0 if cx is None or not np.isfinite(cx) else float(cx)
    cy = (height - 1) / 2.0 if cy is None or not np.isfinite(cy) else float(cy)
    return np.array([[focal, 0.0, cx], [0.0, focal, cy], [0.0, 0.0, 1.0]]), source
