"""Coordinate reference systems and local origins; every CRS step goes through pyproj.

Survey coordinates in a national grid are around 10^6 m: float32 keeps only
~0.1 m there. Wherever coordinates are stored as float32 they are relative to a
:class:`LocalOrigin`, which is recorded beside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pyproj import CRS, Transformer
from pyproj.exceptions import CRSError

#: The CRS of the paper and of the demo campaign: GGRS87 / Greek Grid.
DEFAULT_CRS = "EPSG:2100"


def parse_crs(text: str) -> CRS:
    """CRS from an ``EPSG:nnnn`` code, a PROJ string or WKT; ValueError when pyproj does not know it."""
    text = str(text).strip()
    if not text:
        raise ValueError("empty CRS")
    try:
        return CRS.from_user_input(text)
    except CRSError as exc:
        raise ValueError(f"unknown CRS {text!r} (pyproj: {exc})") from None


def crs_label(crs: CRS) -> str:
    """``EPSG:nnnn`` when the CRS has an EPSG code, else its PROJ string."""
    code = crs.to_epsg()
    return f"EPSG:{code}" if code is not None else crs.to_proj4()


def geographic_position(crs: CRS, easting: float, northing: float) -> tuple[float, float]:
    """(longitude, latitude) in degrees (WGS 84) of a point given in projected ``crs``."""
    to_wgs84 = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    lon, lat = to_wgs84.transform(easting, northing)
    return float(lon), float(lat)


def transform_points(points: np.ndarray, source: CRS, target: CRS) -> np.ndarray:
    """(n, 3) E, N, H from ``source`` to ``target`` (pyproj; heights pass through between 2D CRSs)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if source == target:
        return points.copy()
    x, y, z = Transformer.from_crs(source, target, always_xy=True).transform(points[:, 0], points[:, 1], points[:, 2])
    return np.column_stack([x, y, z])


def outside_area_of_use(crs: CRS, points: np.ndarray, margin_deg: float = 1.0) -> str | None:
    """Why points (n, 2+) given in ``crs`` lie outside its area of use (pyproj's, widened by ``margin_deg``), or None:
    numbers of another CRS (lon/lat given as metres, or metres given as degrees) are found here."""
    area = crs.area_of_use
    if area is None:
        return None
    points = np.asarray(points, dtype=np.float64).reshape(len(points), -1)
    centre = np.median(points[:, :2], axis=0)
    # x, y as everywhere here (always_xy): longitude first in a geographic CRS
    lon, lat = centre if crs.is_geographic else Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(*centre)
    west, south, east, north = area.bounds
    where = f"{crs_label(crs)}'s area of use ({area.name.split('.')[0]}: longitude {west:g} to {east:g}, latitude {south:g} to {north:g})"
    if not (np.isfinite(lon) and np.isfinite(lat) and abs(lat) <= 90):
        return f"do not lie on the Earth in {crs_label(crs)} (their centre is {centre[0]:.6g}, {centre[1]:.6g}), far outside {where}"
    inside_lon = west - margin_deg <= lon <= east + margin_deg if west <= east else not east + margin_deg < lon < west - margin_deg
    if inside_lon and south - margin_deg <= lat <= north + margin_deg:
        return None
    degrees = not crs.is_geographic and abs(centre[0]) <= 180 and abs(centre[1]) <= 90
    return f"lie at longitude {lon:.3f}, latitude {lat:.3f}, outside {where}" + (
        f"; their numbers ({centre[0]:.6g}, {centre[1]:.6g}) look like degrees" if degrees else ""
    )


def grid_scale_factor(crs: CRS, easting: float, northing: float) -> float:
    """Point scale factor k of projected ``crs`` at a point: ground distance = grid distance / k.

    ValueError for a CRS that is not projected (distances need metres).
    """
    if not crs.is_projected:
        raise ValueError(f"{crs_label(crs)} is not a projected CRS; survey coordinates must be in metres")
    from pyproj import Proj

    lon, lat = geographic_position(crs, easting, northing)
    factors = Proj(crs).get_factors(lon, lat)
    return float(np.sqrt(factors.meridional_scale * factors.parallel_scale))


@dataclass(frozen=True)
class LocalOrigin:
    """Offset subtracted from campaign coordinates (E, N, H) before storing them as float32.

    ``offset`` : (3,) float, metres in the campaign CRS.
    """

    offset: tuple[float, float, float]

    @classmethod
    def around(cls, points: np.ndarray, step: float = 100.0) -> LocalOrigin:
        """Origin at the points' minimum rounded down to ``step`` metres (readable offsets)."""
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise ValueError(f"points must be (n, 3) with n > 0, got {points.shape}")
        low = np.floor(points.min(axis=0) / step) * step
        return cls(tuple(float(v) for v in low))

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """Campaign coordinates (n, 3) float64 -> local coordinates (n, 3) float64."""
        return np.asarray(points, dtype=np.float64) - np.asarray(self.offset)

    def to_campaign(self, points: np.ndarray) -> np.ndarray:
        """Local coordinates (n, 3) -> campaign coordinates (n, 3) float64."""
        return np.asarray(points, dtype=np.float64) + np.asarray(self.offset)

    def as_dict(self) -> dict[str, float]:
        return {"E": self.offset[0], "N": self.offset[1], "H": self.offset[2]}
