"""Ground control points in OpenDroneMap's ``gcp_list.txt`` convention.

Format: the first non-comment line is the CRS (``EPSG:2100`` or a PROJ string);
then one point per line, whitespace separated::

    geo_x geo_y geo_z im_x im_y image_name [gcp_name] [role]

Pixel coordinates are in the original photo's stored pixel grid (EXIF orientation is
not applied). ``role`` is our extension (ODM ignores extra columns): ``control`` (the
default when absent) or ``check``. A name with spaces is quoted: ``"north wall.jpg"``
(shell-style quotes; ODM itself cannot read such names).
Check points are never used for fitting, only for the accuracy report.
Lines starting with ``#`` and blank lines are ignored.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from os import PathLike

import numpy as np
from pyproj import CRS

from .crs import crs_label, parse_crs
from .errors import InputError

ROLES = ("control", "check")
MIN_CONTROL_POINTS = 3  # the paper's similarity (registration.method: similarity)
RESECTION_MIN_POINTS = 4  # a space resection, per photo (registration.method: resection)


@dataclass(frozen=True)
class GroundControlPoint:
    """One observation of a control point in one image (geo in metres, pixels in the original photo)."""

    name: str
    geo: tuple[float, float, float]
    pixel: tuple[float, float]
    image: str
    role: str = "control"


@dataclass(frozen=True)
class GcpList:
    """A parsed ``gcp_list.txt``."""

    crs: CRS
    points: tuple[GroundControlPoint, ...]

    def for_image(self, image_name: str) -> tuple[GroundControlPoint, ...]:
        return tuple(p for p in self.points if p.image == image_name)

    def controls(self, image_name: str | None = None) -> tuple[GroundControlPoint, ...]:
        points = self.points if image_name is None else self.for_image(image_name)
        return tuple(p for p in points if p.role == "control")

    def checks(self, image_name: str | None = None) -> tuple[GroundControlPoint, ...]:
        points = self.points if image_name is None else self.for_image(image_name)
        return tuple(p for p in points if p.role == "check")


def read_gcp_list(path: str | PathLike[str]) -> GcpList:
    """Parse and check a ``gcp_list.txt``; :class:`InputError` names the line and the problem."""
    try:
        with open(path, encoding="utf-8") as handle:
            lines = handle.read().splitlines()
    except FileNotFoundError:
        raise InputError(path, "control point file not found") from None
    except UnicodeDecodeError:
        raise InputError(path, "not a UTF-8 text file") from None
    numbered = [(i + 1, line.strip()) for i, line in enumerate(lines)]
    numbered = [(n, line) for n, line in numbered if line and not line.startswith("#")]
    if not numbered:
        raise InputError(path, "empty file; the first line must be the CRS, e.g. EPSG:2100")
    header_line, header = numbered[0]
    try:
        crs = parse_crs(header)
    except ValueError as exc:
        raise InputError(path, f"bad header: {exc}; the first line must be the CRS, e.g. EPSG:2100", row=f"line {header_line}") from None
    points = []
    seen: set[tuple[str, str]] = set()
    for number, line in numbered[1:]:
        where = f"line {number}"
        try:
            fields = shlex.split(line)
        except ValueError as exc:
            raise InputError(path, f'unbalanced quotes ({exc}); quote a name with spaces as "my photo.jpg"', row=where) from None
        if len(fields) < 6:
            raise InputError(
                path, f"expected 'geo_x geo_y geo_z im_x im_y image_name [gcp_name] [role]', got {len(fields)} field(s)", row=where
            )
        try:
            values = [float(v) for v in fields[:5]]
        except ValueError:
            raise InputError(path, f"non-numeric coordinate in {' '.join(fields[:5])!r}", row=where) from None
        if not all(np.isfinite(values)):
            raise InputError(path, "coordinates must be finite", row=where)
        name = fields[6] if len(fields) > 6 else f"line{number}"
        role = fields[7].lower() if len(fields) > 7 else "control"
        if role not in ROLES:
            hint = f' (a photo name with spaces is quoted: "{" ".join(fields[5:7])}")' if "." not in fields[5] else ""
            raise InputError(path, f"role {fields[7]!r} is not one of {', '.join(ROLES)}{hint}", row=where)
        key = (name, fields[5])
        if key in seen:
            raise InputError(path, f"point {name!r} listed twice for image {fields[5]!r}", row=where)
        seen.add(key)
        points.append(GroundControlPoint(name, tuple(values[:3]), tuple(values[3:5]), fields[5], role))
    controls = [p for p in points if p.role == "control"]
    if len(controls) < MIN_CONTROL_POINTS:
        raise InputError(path, f"{len(controls)} control point(s); at least {MIN_CONTROL_POINTS} are needed (check points do not count)")
    return GcpList(crs, tuple(points))


def write_gcp_list(path: str | PathLike[str], gcps: GcpList) -> None:
    """Write ``gcps`` in the ODM convention (millimetres for geo, 1/100 px for pixels)."""
    lines = [crs_label(gcps.crs)]
    for p in gcps.points:
        fields = [
            f"{p.geo[0]:.4f}",
            f"{p.geo[1]:.4f}",
            f"{p.geo[2]:.4f}",
            f"{p.pixel[0]:.2f}",
            f"{p.pixel[1]:.2f}",
            shlex.quote(p.image),
            shlex.quote(p.name),
        ]
        if p.role != "control":
            fields.append(p.role)
        lines.append(" ".join(fields))
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        handle.write("\n".join(lines) + "\n")


#: The least share of the facade's width and height in the photo that its control points must span.
MIN_SPREAD = 0.25


def control_geometry_problem(
    world: np.ndarray, pixels: np.ndarray, names: list[str], minimum: int, facade_px: tuple[float, float] | None = None
) -> str | None:
    """Why control points (n, 3) seen at pixels (n, 2) cannot fix a camera, or None: too few, on one line,
    seen on one line (the wall edge-on), or, given the facade's (width, height) in the photo ``facade_px``,
    bunched in a part of it (under ``MIN_SPREAD`` of either). Each reason says what to add."""
    world, pixels = np.asarray(world, dtype=np.float64).reshape(-1, 3), np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(world) < minimum:
        return (
            f"{len(world)} usable control point(s) ({', '.join(names) or 'none'}); at least {minimum} are needed, "
            "spread over the facade (add points near its corners)"
        )
    spread = np.linalg.svd(world - world.mean(axis=0), compute_uv=False)
    if spread[1] < 0.02 * spread[0]:
        return (
            f"the control points {', '.join(names)} lie on one line ({spread[0] / np.sqrt(len(world)):.2f} m long, "
            f"{spread[1] / np.sqrt(len(world)) * 100:.1f} cm off it): add points above or below that line"
        )
    seen = np.linalg.svd(pixels - pixels.mean(axis=0), compute_uv=False)
    if seen[1] < 0.01 * seen[0]:
        return (
            f"the control points {', '.join(names)} appear on one line in the photo (the wall is seen edge-on, or the points "
            "lie in one plane with the camera): use a photo taken from in front of the wall"
        )
    if facade_px is not None:
        share = np.ptp(pixels, axis=0) / np.asarray(facade_px, dtype=np.float64)
        if share.min() < MIN_SPREAD:
            return (
                f"the control points {', '.join(names)} span {share[0]:.0%} of the facade's width and {share[1]:.0%} of its "
                f"height in the photo (at least {MIN_SPREAD:.0%} of each): add points near its other corners"
            )
    return None


def sort_by_use(
    gcps: GcpList, sizes: dict[str, tuple[int, int] | None]
) -> tuple[dict[str, dict[str, list[GroundControlPoint]]], list[dict]]:
    """The points of a row's photos by photo and role, and every other point of the file with the reason it is not used.

    sizes : photo file name -> (width, height), or None where the photo is not known yet (its points are kept).
    A point of another photo, or at a pixel outside its photo, is unused: ``{name, photo, role, reason}``.
    """
    observed: dict[str, dict[str, list[GroundControlPoint]]] = {name: {role: [] for role in ROLES} for name in sizes}
    unused: list[dict] = []
    for point in gcps.points:
        entry = {"name": point.name, "photo": point.image, "role": point.role}
        if point.image not in sizes:
            unused.append({**entry, "reason": f"photo {point.image} is not one of this facade's ({', '.join(sizes)})"})
            continue
        size, (x, y) = sizes[point.image], point.pixel
        if size is not None and not (-0.5 <= x <= size[0] - 0.5 and -0.5 <= y <= size[1] - 0.5):
            unused.append({**entry, "reason": f"pixel ({x:.1f}, {y:.1f}) outside the photo ({size[0]}x{size[1]})"})
            continue
        observed[point.image][point.role].append(point)
    return observed, unused
