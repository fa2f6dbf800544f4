"""Façade elevation orthophoto: the textured mesh rendered orthographically onto the elevation frame.

One ray per pixel along -n from in front of the façade (open3d's
RaycastingScene, in frame coordinates, so float32 holds millimetres), the hit
triangle's barycentric coordinates interpolate the vertices' uv and the texture
is sampled bilinearly; pixels that hit nothing are transparent (RGBA PNG).

Why PNG + JSON and not GeoTIFF: a GeoTIFF (or world-file) geotransform maps
pixels to a horizontal (E, N) map plane; an elevation lies on a *vertical*
plane, whose pixels differ in H and along a slanted (E, N) line, which no
2-D geotransform can express (it would collapse every column's pixels onto
one map point). The sidecar JSON gives the full 3-D affine pixel -> (E, N, H)
in the campaign CRS, plus the world-file six numbers in façade-plane metres
(s, t), which place the image under the DXF elevation drawing.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..crs import LocalOrigin
from ..exchange import PNG_COMPRESSION, atomic_path, write_json
from .elevation_frame import ElevationFrame

log = logging.getLogger(__name__)

DEFAULT_GSD_M = 0.005
ROWS_PER_BLOCK = 128  # orthophoto rows cast and sampled at once
FORMAT = "facade3d-orthophoto/1"
SCALE_BARS_M = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)


@dataclass(frozen=True)
class Orthophoto:
    """image : (h, w, 4) uint8 RGBA; gsd_m : metres per pixel; extent_st : (s_min, t_min, s_max, t_max) metres
    of the image's outer edges on the frame; pixel (col, row) covers s in s_min + [col, col + 1] * gsd,
    t in t_max - [row + 1, row] * gsd."""

    image: np.ndarray
    frame: ElevationFrame
    gsd_m: float
    extent_st: tuple[float, float, float, float]

    def pixel_to_campaign(self, col: np.ndarray, row: np.ndarray) -> np.ndarray:
        """Continuous image coordinates (n,) col, row (0 at the top-left outer edge; pixel (i, j)'s centre is at i + 0.5, j + 0.5)
        -> (n, 3) campaign E, N, H on the plane."""
        col, row = np.asarray(col, dtype=np.float64).ravel(), np.asarray(row, dtype=np.float64).ravel()
        s = self.extent_st[0] + col * self.gsd_m
        t = self.extent_st[3] - row * self.gsd_m
        return self.frame.to_campaign(np.column_stack([s, t]))

    def sidecar(self, image_name: str) -> dict:
        """The JSON sidecar: plane, pixel -> CRS affine, size, world-file numbers in façade metres."""
        h, w = self.image.shape[:2]
        corner = self.pixel_to_campaign(0.0, 0.0)[0]
        column_step = self.gsd_m * self.frame.s_axis
        row_step = -self.gsd_m * self.frame.t_axis

        def enh(vector):
            return {"E": float(vector[0]), "N": float(vector[1]), "H": float(vector[2])}

        s_min, _, _, t_max = self.extent_st
        return {
            "format": FORMAT,
            "image": image_name,
            "crs": self.frame.crs,
            "width_px": int(w),
            "height_px": int(h),
            "metres_per_pixel": float(self.gsd_m),
            "frame": self.frame.as_dict(),
            "extent_st_m": {"s_min": self.extent_st[0], "t_min": self.extent_st[1], "s_max": self.extent_st[2], "t_max": self.extent_st[3]},
            "pixel_to_crs": {
                "top_left_corner": enh(corner),
                "column_step": enh(column_step),
                "row_step": enh(row_step),
                "formula": "E,N,H = top_left_corner + (col + 0.5) * column_step + (row + 0.5) * row_step for the centre of pixel (col, row)",
            },
            "world_file_st": {
                "lines": [self.gsd_m, 0.0, 0.0, -self.gsd_m, s_min + self.gsd_m / 2, t_max - self.gsd_m / 2],
                "note": (
                    "World-file (.pgw) numbers A, D, B, E, C, F in façade-plane metres (x = s along the façade, y = t up, origin at the "
                    "façade's bottom-left corner, as in the DXF elevation drawing). A GeoTIFF/world-file geotransform maps pixels to a "
                    "horizontal map plane and cannot hold a vertical façade plane, so the image is a PNG and the georeference to the "
                    "campaign CRS is pixel_to_crs above."
                ),
            },
            "transparent": "alpha 0 where no surface was hit",
        }


def render_orthophoto(
    vertices: np.ndarray,
    faces: np.ndarray,
    uv: np.ndarray,
    texture: np.ndarray,
    local_origin: LocalOrigin,
    frame: ElevationFrame,
    gsd_m: float = DEFAULT_GSD_M,
    extent_st: tuple[float, float, float, float] | None = None,
) -> Orthophoto:
    """Orthographic elevation of a textured mesh.

    vertices : (n, 3) float64, local metres (campaign minus ``local_origin``); faces : (m, 3) int;
    uv : (n, 2) float in [0, 1], origin top-left (glTF); texture : (th, tw, 3) uint8;
    gsd_m : metres per pixel; extent_st : (s_min, t_min, s_max, t_max) metres on the frame,
    default the façade rectangle (0, 0, width, height).
    """
    import open3d as o3d

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    uv = np.asarray(uv, dtype=np.float64)
    texture = np.asarray(texture)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        raise ValueError(f"vertices must be (n, 3) with n >= 3, got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0 or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError(f"faces must be (m, 3) indices into {len(vertices)} vertices, got {faces.shape}")
    if uv.shape != (len(vertices), 2):
        raise ValueError(f"uv must be (n, 2) for {len(vertices)} vertices, got {uv.shape}")
    if texture.ndim != 3 or texture.shape[2] != 3 or texture.dtype != np.uint8:
        raise ValueError(f"texture must be (h, w, 3) uint8, got {texture.dtype} {texture.shape}")
    if not gsd_m > 0:
        raise ValueError(f"ground sampling distance must be positive, got {gsd_m}")
    if extent_st is None:
        extent_st = (0.0, 0.0, frame.width_m, frame.height_m)
    s_min, t_min, s_max, t_max = (float(v) for v in extent_st)
    w, h = int(np.ceil((s_max - s_min) / gsd_m - 1e-9)), int(np.ceil((t_max - t_min) / gsd_m - 1e-9))
    if w <= 0 or h <= 0:
        raise ValueError(f"empty orthophoto extent {extent_st}")
    extent_st = (s_min, t_max - h * gsd_m, s_min + w * gsd_m, t_max)

    stn = frame.to_frame(local_origin.to_campaign(vertices))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(stn.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
    corner_uv = uv.astype(np.float32)[faces]  # (m, 3, 2): each hit reads its triangle's row, not three vertices'
    th, tw = texture.shape[:2]
    columns = (s_min + (np.arange(w) + 0.5) * gsd_m).astype(np.float32)
    above = stn[:, 2].max() + 1.0  # every ray starts in front of the whole mesh
    image = np.zeros((h * w, 4), dtype=np.uint8)
    hits_total = 0
    for top in range(0, h, ROWS_PER_BLOCK):  # a block of rows at a time: arrays that stay in cache
        rows = np.arange(top, min(h, top + ROWS_PER_BLOCK))
        rays = np.zeros((len(rows), w, 6), dtype=np.float32)
        rays[..., 0] = columns[None, :]
        rays[..., 1] = (t_max - (rows + 0.5) * gsd_m)[:, None]
        rays[..., 2] = above
        rays[..., 5] = -1.0
        cast = scene.cast_rays(o3d.core.Tensor(rays))
        triangle = cast["primitive_ids"].numpy().ravel()
        hit = np.flatnonzero(triangle != o3d.t.geometry.RaycastingScene.INVALID_ID)
        bary = cast["primitive_uvs"].numpy().reshape(-1, 2)[hit]  # float32
        corners = corner_uv[triangle[hit]]
        # open3d's barycentrics (b1, b2): hit point = (1 - b1 - b2) * v0 + b1 * v1 + b2 * v2
        uv_hit = corners[:, 0] * (1.0 - bary[:, :1] - bary[:, 1:]) + corners[:, 1] * bary[:, :1] + corners[:, 2] * bary[:, 1:]
        pixel = top * w + hit
        image[pixel, :3] = sample_bilinear(texture, uv_hit[:, 1] * th - 0.5, uv_hit[:, 0] * tw - 0.5)  # texture pixel centres
        image[pixel, 3] = 255
        hits_total += len(hit)
    image = image.reshape(h, w, 4)
    log.info("orthophoto %dx%d px at %.4f m/px: %.1f%% of pixels hit the mesh", w, h, gsd_m, 100.0 * hits_total / (h * w))
    return Orthophoto(image, frame, float(gsd_m), extent_st)


def sample_bilinear(texture: np.ndarray, rows: np.ndarray, cols: np.ndarray, block: int = 4096) -> np.ndarray:
    """Colours (n, 3) uint8 of ``texture`` (h, w, 3) uint8 at float pixel positions (n,), bilinear, the edge
    pixels repeated outside (OpenCV's ``remap``: fixed-point weights, within 1 level of exact). Its maps are
    at most 32767 on a side, so the positions go in ``block`` x ``block`` blocks."""
    colours = np.empty((len(rows), 3), dtype=np.uint8)
    for start in range(0, len(rows), block * block):
        part = slice(start, start + block * block)
        count = len(rows[part])
        maps = [np.pad(np.asarray(v[part], dtype=np.float32), (0, -count % block)).reshape(-1, block) for v in (cols, rows)]
        colours[part] = cv2.remap(texture, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(-1, 3)[:count]
    return colours


def write_orthophoto(png_path: str | PathLike[str], json_path: str | PathLike[str], ortho: Orthophoto) -> None:
    """RGBA PNG and its JSON sidecar (:meth:`Orthophoto.sidecar`), each written atomically."""
    with atomic_path(png_path) as tmp:
        Image.fromarray(ortho.image, mode="RGBA").save(tmp, format="PNG", compress_level=PNG_COMPRESSION)
    write_json(json_path, ortho.sidecar(Path(png_path).name))


def write_preview(path: str | PathLike[str], ortho: Orthophoto, title: str = "", max_size: int = 1600) -> None:
    """A downsized RGB preview on white, with a labelled scale bar (about a fifth of the width) below the image."""
    picture = Image.fromarray(ortho.image, mode="RGBA")
    factor = min(1.0, max_size / max(picture.size))
    size = (max(1, round(picture.width * factor)), max(1, round(picture.height * factor)))
    picture = picture.resize(size, Image.Resampling.LANCZOS)
    metres_per_px = ortho.gsd_m * ortho.image.shape[1] / size[0]
    bar_m = max([b for b in SCALE_BARS_M if b / metres_per_px <= size[0] / 4] or [SCALE_BARS_M[0]])
    bar_px = round(bar_m / metres_per_px)
    font_px = max(12, size[0] // 60)
    font = ImageFont.load_default(size=font_px)
    margin = font_px
    canvas = Image.new("RGB", (size[0] + 2 * margin, size[1] + 5 * font_px + margin), "white")
    canvas.paste(picture, (margin, margin), picture)
    draw = ImageDraw.Draw(canvas)
    x0, y0 = margin, size[1] + margin + font_px
    bar_h = max(4, font_px // 2)
    for k in range(4):  # alternating quarters
        a, b = x0 + round(k * bar_px / 4), x0 + round((k + 1) * bar_px / 4)
        draw.rectangle([a, y0, b, y0 + bar_h], fill="black" if k % 2 == 0 else "white", outline="black")
    label = f"{bar_m:g} m"
    draw.text((x0, y0 + bar_h + 2), "0", fill="black", font=font)
    draw.text((x0 + bar_px, y0 + bar_h + 2), label, fill="black", font=font, anchor="ma")
    caption = f"{title}  {ortho.gsd_m * 1000:g} mm/px  {ortho.frame.crs}".strip()
    draw.text((x0 + bar_px + 3 * font_px, y0), caption, fill="black", font=font)
    with atomic_path(path) as tmp:
        canvas.save(tmp, format="PNG", compress_level=PNG_COMPRESSION)
