"""The homography from four facade corners to an upright rectangle.

Pixel centres sit on integers (OpenCV). The facade rectangle's corners map to
the *outer edges* of the output: TL -> (-0.5, -0.5), BR -> (W - 0.5, H - 0.5),
so pixel (i, j) of the rectified image covers facade metres
[i * mpp_x, (i + 1) * mpp_x] from the left edge and the same from the top.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from os import PathLike

import cv2
import numpy as np

from ..corners import parse_corners
from ..exchange import write_json


@dataclass(frozen=True)
class Rectification:
    """A rectified view.

    homography : (3, 3) source-frame pixels (the photo, or the mosaic) -> rectified pixels
    width, height : output size in pixels
    corners : (4, 2) the corners used, in the original photo (TL, TR, BR, BL)
    metres_per_pixel : (mpp_x, mpp_y) when the facade's real size is known, else None
    method : "corners" (given), "auto" (vanishing points) ...
    confidence : 1.0 for given corners, the estimator's value otherwise
    sources : photo file name -> (3, 3) homography photo pixels -> source frame
    """

    homography: np.ndarray
    width: int
    height: int
    corners: np.ndarray
    metres_per_pixel: tuple[float, float] | None
    method: str = "corners"
    confidence: float = 1.0
    details: dict | None = None
    sources: dict[str, np.ndarray] | None = None

    @property
    def inverse(self) -> np.ndarray:
        """(3, 3) rectified pixels -> original photo pixels."""
        return np.linalg.inv(self.homography)

    def to_rectified(self, points: np.ndarray) -> np.ndarray:
        """Original photo pixels (n, 2) -> rectified pixels (n, 2)."""
        return _apply(self.homography, points)

    def to_original(self, points: np.ndarray) -> np.ndarray:
        """Rectified pixels (n, 2) -> original photo pixels (n, 2)."""
        return _apply(self.inverse, points)

    def photo_to_rectified(self, photo: str, points: np.ndarray) -> np.ndarray:
        """Pixels (n, 2) of the original photo named ``photo`` -> rectified pixels."""
        return _apply(self.homography @ self._source(photo), points)

    def rectified_to_photo(self, photo: str, points: np.ndarray) -> np.ndarray:
        """Rectified pixels (n, 2) -> pixels of the original photo named ``photo``."""
        return _apply(np.linalg.inv(self.homography @ self._source(photo)), points)

    def _source(self, photo: str) -> np.ndarray:
        if photo not in (self.sources or {}):
            raise ValueError(f"photo {photo!r} is not part of this view; photos: {', '.join(self.sources or {}) or 'none'}")
        return self.sources[photo]

    def warp(self, image: np.ndarray, nearest: bool = False, fill: float = 0) -> np.ndarray:
        """Warp a photo (bilinear) or a label/depth map (``nearest``) into the rectified frame."""
        image = np.asarray(image)
        flags = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        return cv2.warpPerspective(
            image, self.homography, (self.width, self.height), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=fill
        )

    def resized(self, width: int, height: int) -> Rectification:
        """The same facade rectangle on a ``width`` x ``height`` grid (e.g. the networks' 256x256)."""
        if width < 1 or height < 1:
            raise ValueError(f"grid size must be positive, got {width}x{height}")
        a, b = width / self.width, height / self.height
        scaling = np.array([[a, 0.0, 0.5 * a - 0.5], [0.0, b, 0.5 * b - 0.5], [0.0, 0.0, 1.0]])
        mpp = None if self.metres_per_pixel is None else (self.metres_per_pixel[0] / a, self.metres_per_pixel[1] / b)
        return Rectification(
            scaling @ self.homography, width, height, self.corners, mpp, self.method, self.confidence, self.details, self.sources
        )

    def as_dict(self) -> dict:
        return {
            "method": self.method,
            "confidence": self.confidence,
            "corners": self.corners.tolist(),
            "homography": self.homography.tolist(),
            "homography_inverse": self.inverse.tolist(),
            "width": self.width,
            "height": self.height,
            "metres_per_pixel": None if self.metres_per_pixel is None else list(self.metres_per_pixel),
            "pixel_convention": "pixel centres on integers; facade corners map to (-0.5, -0.5) and (W - 0.5, H - 0.5)",
            "details": self.details or {},
            "sources": {name: h.tolist() for name, h in (self.sources or {}).items()},
        }

    def save(self, path: str | PathLike[str]) -> None:
        write_json(path, self.as_dict())

    @classmethod
    def load(cls, path: str | PathLike[str]) -> Rectification:
        data = json.loads(open(path, encoding="utf-8").read())
        mpp = data["metres_per_pixel"]
        return cls(
            np.array(data["homography"]),
            int(data["width"]),
            int(data["height"]),
            np.array(data["corners"]),
            None if mpp is None else (float(mpp[0]), float(mpp[1])),
            data["method"],
            float(data["confidence"]),
            data.get("details") or {},
            {name: np.array(h) for name, h in data.get("sources", {}).items()},
        )


def _apply(homography: np.ndarray, points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must be (n, 2), got {points.shape}")
    mapped = np.column_stack([points, np.ones(len(points))]) @ homography.T
    return mapped[:, :2] / mapped[:, 2:3]


def output_size(corners: np.ndarray, size_m: tuple[float, float] | None, max_size: int) -> tuple[int, int, tuple[float, float] | None]:
    """(width, height, metres_per_pixel) of the rectified image.

    Without a real size: the mean lengths of opposite edges of the corner
    quadrilateral. With one: the same resolution (pixels per metre from the
    longer of those mean lengths) applied to the real aspect ratio. Either way
    the larger side is at most ``max_size``.
    """
    edges = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    natural_w, natural_h = (edges[0] + edges[2]) / 2, (edges[1] + edges[3]) / 2
    if size_m is None:
        scale = min(1.0, max_size / max(natural_w, natural_h))
        width, height = max(1, round(natural_w * scale)), max(1, round(natural_h * scale))
        return width, height, None
    width_m, height_m = size_m
    per_metre = max(natural_w / width_m, natural_h / height_m)
    per_metre = min(per_metre, max_size / max(width_m, height_m))
    width, height = max(1, round(width_m * per_metre)), max(1, round(height_m * per_metre))
    return width, height, (width_m / width, height_m / height)


def rectify_from_corners(
    corners,
    size_m: tuple[float, float] | None = None,
    max_size: int = 2048,
    method: str = "corners",
    confidence: float = 1.0,
    details: dict | None = None,
    sources: dict[str, np.ndarray] | None = None,
) -> Rectification:
    """Rectification of the quadrilateral ``corners`` ((4, 2) array or the sheet's ``x,y;...`` text).

    ``sources`` maps each photo's file name to its homography into the frame the
    corners are given in (identity for a single photo, the stitching for a mosaic).
    """
    if isinstance(corners, str):
        corners = parse_corners(corners)
        if corners is None:
            raise ValueError("no corners given")
    corners = np.asarray(corners, dtype=np.float64)
    if corners.shape != (4, 2):
        raise ValueError(f"corners must be (4, 2), got {corners.shape}")
    if max_size < 2:
        raise ValueError(f"max_size must be >= 2, got {max_size}")
    width, height, mpp = output_size(corners, size_m, max_size)
    target = np.array([[-0.5, -0.5], [width - 0.5, -0.5], [width - 0.5, height - 0.5], [-0.5, height - 0.5]])
    homography, _ = cv2.findHomography(corners, target, 0)
    if homography is None:
        raise ValueError(f"corners {corners.tolist()} do not define a homography")
    return Rectification(homography, width, height, corners, mpp, method, confidence, details, dict(sources or {}))
