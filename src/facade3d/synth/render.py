"""Ray-cast rendering of a labelled mesh: photo, exact depth and exact labels (open3d).

Depth is the distance along the camera's optical axis (z in OpenCV's camera
frame), metres, float32; pixels whose ray hits nothing (sky) are NaN and
labelled ``sky``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import PinholeCamera
from ..classes import ETRIMS
from .geometry import LabelledMesh
from .texture import material

SKY = ETRIMS.index("sky")
#: Linear radiance of the sky at the horizon (and of every ray that meets nothing level with it).
SKY_HORIZON = np.array([0.75, 0.82, 0.90])


def sunlit(scene, points: np.ndarray, normals: np.ndarray, sun: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """Which of the surface ``points`` (n, 3) facing the ``sun`` direction (mask ``facing``) see it past
    every triangle of the open3d ``scene`` (shadow rays start 2 mm off the surface along ``normals``)."""
    import open3d as o3d

    lit = np.zeros(len(points), dtype=bool)
    if facing.any():
        origins = points[facing] + 2e-3 * normals[facing]
        rays = np.hstack([origins, np.broadcast_to(sun, origins.shape)]).astype(np.float32)
        occluded = scene.test_occlusions(o3d.core.Tensor(rays)).numpy().astype(bool)
        lit[np.flatnonzero(facing)[~occluded]] = True
    return lit


def to_srgb(exposed: np.ndarray, rng: np.random.Generator, noise_sigma: float = 1.5) -> np.ndarray:
    """Exposed linear radiance (..., 3) -> 8-bit sRGB with seeded sensor noise."""
    value = np.clip(exposed, 0.0, 1.0) ** (1 / 2.2) * 255.0
    value += rng.normal(0.0, noise_sigma, value.shape)
    return np.clip(np.rint(value), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Lighting:
    """Sun direction (azimuth from east counter-clockwise, elevation, degrees) and light levels."""

    sun_azimuth_deg: float = 200.0
    sun_elevation_deg: float = 40.0
    sun: float = 1.0
    ambient: float = 0.32
    exposure: float = 1.25

    @property
    def direction(self) -> np.ndarray:
        az, el = np.radians(self.sun_azimuth_deg), np.radians(self.sun_elevation_deg)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


@dataclass(frozen=True)
class Rendering:
    """photo : (h, w, 3) uint8 sRGB; depth : (h, w) float32 metres (NaN = no surface);
    labels : (h, w) uint8 ETRIMS index."""

    photo: np.ndarray
    depth: np.ndarray
    labels: np.ndarray


class Renderer:
    """Holds the ray-casting scene of one mesh; renders it from any camera."""

    def __init__(self, mesh: LabelledMesh, lighting: Lighting = Lighting(), seed: int = 0) -> None:
        import open3d as o3d

        self._o3c = o3d.core
        self.mesh = mesh
        self.lighting = lighting
        self.seed = int(seed)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
        self._materials = [material(name) for name in mesh.materials]

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rays (n, 3) + (n, 3) -> distance t (n,) (inf on miss), triangle id (n,), unit normal (n, 3)."""
        rays = np.hstack([np.broadcast_to(origins, directions.shape), directions]).astype(np.float32)
        hit = self.scene.cast_rays(self._o3c.Tensor(rays))
        t = hit["t_hit"].numpy().astype(np.float64)
        ids = hit["primitive_ids"].numpy().astype(np.int64)
        normals = hit["primitive_normals"].numpy().astype(np.float64)
        return t, ids, normals

    def render(self, camera: PinholeCamera, supersample: int = 1, noise_sigma: float = 1.5, noise_seed: int = 0) -> Rendering:
        """Photo (``supersample``^2 rays per pixel), depth and labels (one ray per pixel centre).

        ``noise_seed`` seeds the sensor noise (give each photo its own)."""
        directions, scale = camera.pixel_rays()
        t, ids, normals = self.cast(camera.center, directions.reshape(-1, 3))
        hits = np.isfinite(t)
        depth = np.full(t.shape, np.nan, dtype=np.float32)
        depth[hits] = (t[hits] * scale.ravel()[hits]).astype(np.float32)
        labels = np.full(t.shape, SKY, dtype=np.uint8)
        labels[hits] = self.mesh.classes[ids[hits]]
        if supersample > 1:
            fine, _ = camera.pixel_rays(step=1.0 / supersample)
            fine = fine.reshape(-1, 3)
            radiance = self.radiance(camera.center, fine, *self.cast(camera.center, fine))
            n = supersample
            radiance = radiance.reshape(camera.height, n, camera.width, n, 3).mean(axis=(1, 3))
        else:
            radiance = self.radiance(camera.center, directions.reshape(-1, 3), t, ids, normals).reshape(camera.height, camera.width, 3)
        photo = self._expose(radiance, camera, noise_sigma, noise_seed)
        shape = (camera.height, camera.width)
        return Rendering(photo, depth.reshape(shape), labels.reshape(shape))

    def radiance(self, center: np.ndarray, directions: np.ndarray, t: np.ndarray, ids: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Linear radiance (n, 3) of each ray."""
        out = np.empty((len(t), 3))
        hits = np.isfinite(t)
        elevation = np.clip(directions[~hits, 2], 0.0, 1.0)[:, None]
        out[~hits] = (1 - elevation) * SKY_HORIZON + elevation * np.array([0.35, 0.52, 0.80])
        if not hits.any():
            return out
        d = directions[hits]
        points = center + t[hits, None] * d
        tri = ids[hits]
        n = normals[hits]
        n[np.einsum("ij,ij->i", n, d) > 0] *= -1
        frames = self.mesh.frames[tri]
        rel = points - frames[:, 0:3]
        u_axis, v_axis = frames[:, 3:6], frames[:, 6:9]
        uv = np.column_stack([np.einsum("ij,ij->i", rel, u_axis), np.einsum("ij,ij->i", rel, v_axis)])
        albedo = np.empty((len(tri), 3))
        slope = np.zeros((len(tri), 2))
        for index, function in enumerate(self._materials):
            mine = self.mesh.material_ids[tri] == index
            if mine.any():
                albedo[mine], slope[mine] = function(uv[mine], frames[mine, 9:11], self.seed)
        shading = n - slope[:, :1] * u_axis - slope[:, 1:] * v_axis
        shading /= np.linalg.norm(shading, axis=1, keepdims=True)
        sun = self.lighting.direction
        lambert = np.clip(shading @ sun, 0.0, None)
        lit = sunlit(self.scene, points, n, sun, lambert > 0)
        sky_light = self.lighting.ambient * (0.75 + 0.25 * shading[:, 2])
        out[hits] = albedo * (sky_light + self.lighting.sun * lambert * lit)[:, None]
        return out

    def _expose(self, radiance: np.ndarray, camera: PinholeCamera, noise_sigma: float, noise_seed: int) -> np.ndarray:
        """Linear radiance -> 8-bit sRGB with vignetting and seeded sensor noise."""
        v, u = np.mgrid[0 : camera.height, 0 : camera.width]
        r2 = ((u - camera.cx) ** 2 + (v - camera.cy) ** 2) / camera.focal_px**2
        vignette = 1.0 / (1.0 + 0.15 * r2) ** 2
        return to_srgb(radiance * self.lighting.exposure * vignette[..., None], np.random.default_rng([self.seed, noise_seed]), noise_sigma)
