"""The facade grid: the rectified view sampled at the networks' resolution (256x256 in
the paper), with the camera rays that back-project it.

Rectification is a homography of the photo, so a rectified (or grid) pixel is not
a pinhole pixel: its ray is K^-1 S^-1 H^-1 p, with H the grid homography (source
frame -> grid), S the reference photo's homography into the source frame
(identity for a single photo; for a mosaic, the first photo's shift) and K that
photo's calibration. Depth values everywhere are z along the reference camera's
optical axis, so a grid point is depth x ray (camera frame, metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rectify import Rectification


@dataclass(frozen=True)
class FacadeGrid:
    """rectification : the view resized to the grid; intrinsics : (3, 3) K of ``reference`` photo."""

    rectification: Rectification
    intrinsics: np.ndarray
    reference: str

    @classmethod
    def of(cls, rectification: Rectification, width: int, height: int, intrinsics: np.ndarray, reference: str) -> FacadeGrid:
        return cls(rectification.resized(width, height), np.asarray(intrinsics, dtype=np.float64), reference)

    @classmethod
    def load(cls, rectify_json, depth_json) -> FacadeGrid:
        """The grid a depth stage used (its ``depth.json``) over a rectification (``rectify.json``)."""
        import json

        return cls.from_info(Rectification.load(rectify_json), json.loads(open(depth_json, encoding="utf-8").read()))

    @classmethod
    def from_info(cls, rectification: Rectification, info: dict) -> FacadeGrid:
        """The grid of a depth stage's record (``depth.json``, read) over the full-size ``rectification``."""
        return cls.of(rectification, *info["grid"], np.array(info["intrinsics"]), info["reference_photo"])

    @property
    def shape(self) -> tuple[int, int]:
        return self.rectification.height, self.rectification.width

    def rays(self, pixels: np.ndarray | None = None) -> np.ndarray:
        """Camera-frame rays with z = 1: of every grid pixel (h, w, 3), or of ``pixels`` (n, 2)."""
        if pixels is None:
            v, u = np.mgrid[0 : self.shape[0], 0 : self.shape[1]]
            points = np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
        else:
            points = np.asarray(pixels, dtype=np.float64)
        photo = self.rectification.rectified_to_photo(self.reference, points)
        rays = np.column_stack([photo, np.ones(len(photo))]) @ np.linalg.inv(self.intrinsics).T
        rays /= rays[:, 2:3]
        return rays.reshape(*self.shape, 3) if pixels is None else rays

    def back_project(self, depth: np.ndarray) -> np.ndarray:
        """Depth (h, w) metres along the optical axis -> camera-frame points (h, w, 3)."""
        depth = np.asarray(depth, dtype=np.float64)
        if depth.shape != self.shape:
            raise ValueError(f"depth is {depth.shape}, the grid is {self.shape}")
        return depth[..., None] * self.rays()

    def from_photo(self, photo: str, pixels: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) of an original photo -> grid pixels (n, 2)."""
        return self.rectification.photo_to_rectified(photo, pixels)

    def resample_depth(self, photo_depth: np.ndarray, max_jump: float = 0.002) -> np.ndarray:
        """A depth map (h, w) of the reference photo sampled at the grid pixels' exact positions.

        Inverse depth is interpolated bilinearly, which is exact on planes (1/z is
        affine in the image); where the four neighbours differ by more than
        ``max_jump`` (relative), i.e. across a depth edge, the nearest one is taken.
        NaN (no surface) propagates only through the nearest neighbour.
        """
        depth = np.asarray(photo_depth, dtype=np.float64)
        height, width = depth.shape
        xy = self._photo_positions()
        x0 = np.clip(np.floor(xy[:, 0]).astype(int), 0, width - 2)
        y0 = np.clip(np.floor(xy[:, 1]).astype(int), 0, height - 2)
        fx, fy = np.clip(xy[:, 0] - x0, 0, 1), np.clip(xy[:, 1] - y0, 0, 1)
        corners = np.stack([depth[y0, x0], depth[y0, x0 + 1], depth[y0 + 1, x0], depth[y0 + 1, x0 + 1]], axis=1)
        weights = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            smooth = np.isfinite(corners).all(axis=1) & (np.ptp(corners, axis=1) <= max_jump * np.min(corners, axis=1))
            bilinear = 1.0 / np.sum(weights / corners, axis=1)
        out = np.where(smooth, bilinear, self.resample(depth).ravel())
        return out.reshape(self.shape).astype(np.float32)

    def resample(self, photo_map: np.ndarray, fill: float = np.nan) -> np.ndarray:
        """A map (h, w, ...) in the reference photo's frame (labels, a photo) at the grid pixels
        (nearest photo pixel; ``fill`` outside the photo)."""
        photo_map = np.asarray(photo_map)
        height, width = photo_map.shape[:2]
        xy = np.rint(self._photo_positions()).astype(int)
        inside = (xy[:, 0] >= 0) & (xy[:, 0] < width) & (xy[:, 1] >= 0) & (xy[:, 1] < height)
        out = np.full(
            (len(xy),) + photo_map.shape[2:],
            fill,
            dtype=np.result_type(photo_map.dtype, np.min_scalar_type(fill) if np.isfinite(fill) else np.float32),
        )
        out[inside] = photo_map[xy[inside, 1], xy[inside, 0]]
        return out.reshape(self.shape + photo_map.shape[2:])

    def _photo_positions(self) -> np.ndarray:
        """Reference-photo pixel positions (h*w, 2) of the grid pixels, row by row."""
        v, u = np.mgrid[0 : self.shape[0], 0 : self.shape[1]]
        return self.rectification.rectified_to_photo(self.reference, np.column_stack([u.ravel(), v.ravel()]).astype(np.float64))
