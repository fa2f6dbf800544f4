"""Files other tools open: binary PLY (plyfile; one reader, one writer), PNG/JPEG images, JSON.

Every writer writes to a temporary file beside the target and renames it, so
a failure never leaves a finished-looking, half-written output.

PLY property names. CloudCompare's command line loads only ``scalar_*`` vertex
properties as scalar fields and drops the rest, so the per-vertex attributes of
:data:`PLY_SCALAR_PROPERTIES` are stored as ``scalar_<name>`` in every PLY the
project writes (the clouds, ``mesh.ply``, ``deviation.ply``) while the arrays in
memory keep the plain names: writers pass their vertex arrays through
:func:`with_ply_names`, and :func:`read_ply` gives the plain names back (also
reading files written with the plain names).
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
from PIL import Image

from .crs import LocalOrigin
from .errors import InputError


def sha256_file(path: str | PathLike[str]) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


#: Per-vertex attributes stored as ``scalar_<name>`` PLY properties (see the module docstring).
PLY_SCALAR_PROPERTIES = ("class", "instance", "feature", "hollow", "u", "v")
PLY_SCALAR_PREFIX = "scalar_"


def with_ply_names(vertex: np.ndarray) -> np.ndarray:
    """The structured vertex array with the fields of :data:`PLY_SCALAR_PROPERTIES` renamed ``scalar_<name>`` (a view)."""
    from numpy.lib import recfunctions

    return recfunctions.rename_fields(vertex, {name: PLY_SCALAR_PREFIX + name for name in PLY_SCALAR_PROPERTIES})


def _with_memory_names(vertex: np.ndarray) -> np.ndarray:
    """The inverse of :func:`with_ply_names`: ``scalar_<name>`` properties of :data:`PLY_SCALAR_PROPERTIES` back to ``<name>``."""
    from numpy.lib import recfunctions

    return recfunctions.rename_fields(vertex, {PLY_SCALAR_PREFIX + name: name for name in PLY_SCALAR_PROPERTIES})


@contextmanager
def atomic_path(path: str | PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success, delete it on error.

    Temporaries of ``path`` left by a killed earlier write (SIGKILL runs no cleanup) are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f".{glob.escape(path.name)}.*{glob.escape(path.suffix)}"):
        stale.unlink(missing_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(handle)
    os.chmod(temporary, 0o666 & ~_umask())
    try:
        yield Path(temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: str | PathLike[str], data: dict) -> None:
    """Pretty, key-sorted JSON (stable bytes for the same data)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def write_text(path: str | PathLike[str], text: str) -> None:
    """A UTF-8 text file (markdown tables), written atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_csv_columns(path: str | PathLike[str], columns: dict[str, np.ndarray], float_format: str = "%.6f") -> None:
    """A CSV of equal-length integer or float columns (floats by ``float_format``, NaN empty): byte for byte what
    ``pandas.DataFrame.to_csv(index=False, float_format=..., lineterminator="\\n")`` writes, in about a third of
    its time (one formatting per row instead of one per value); written atomically."""
    values = [np.asarray(column) for column in columns.values()]
    if len({len(column) for column in values}) > 1:
        raise ValueError(f"columns of different lengths: {[len(column) for column in values]}")
    kinds = [column.dtype.kind for column in values]
    if not set(kinds) <= {"i", "u", "f"}:
        raise ValueError(f"only integer and float columns can be written, got dtypes {[str(c.dtype) for c in values]}")
    formats = ["%d" if kind in "iu" else float_format for kind in kinds]
    row_format = ",".join(formats)
    rows = [row_format % row for row in zip(*(column.tolist() for column in values))]
    gaps = np.zeros(len(rows), dtype=bool)
    for column, kind in zip(values, kinds):
        if kind == "f":
            gaps |= np.isnan(column)
    for i in np.flatnonzero(gaps):  # a row with a NaN, value by value
        rows[i] = ",".join("" if kind == "f" and np.isnan(c[i]) else f % c[i] for f, c, kind in zip(formats, values, kinds))
    with atomic_path(path) as tmp:
        tmp.write_text(",".join(columns) + "\n" + "".join(row + "\n" for row in rows), encoding="utf-8")


def read_rgb(path: str | PathLike[str]) -> np.ndarray:
    """An image file as (h, w, 3) uint8 RGB; ValueError naming the file when it is not an image.

    EXIF orientation is not applied: pixel coordinates (corners, control points)
    refer to the stored pixel grid, as in OpenCV and ODM.
    """
    try:
        with Image.open(path) as image:
            return np.array(image.convert("RGB"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a readable image ({exc})") from None


#: EXIF FocalPlaneResolutionUnit -> millimetres (2 inch, the standard's default; 3 cm; 4 mm; 5 um).
EXIF_RESOLUTION_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


def read_exif_focal_px(path: str | PathLike[str]) -> float | None:
    """Focal length in pixels from EXIF, or None when the file has none.

    FocalLengthIn35mmFilm first: the 35 mm frame's 36 mm side is the image's longer side
    (as OpenSfM reads it), so a photo stored upright (portrait pixels, no EXIF rotation
    left) gets the same focal length as the landscape original. Else FocalLength (mm)
    times FocalPlaneXResolution (pixels per FocalPlaneResolutionUnit), which cameras
    that write no 35 mm equivalent (many DSLRs) give; it holds for the sensor's own
    pixel grid, not for a resized copy.
    """
    try:
        with Image.open(path) as image:
            details = image.getexif().get_ifd(0x8769)
            longer = max(image.size)
    except OSError:
        return None
    focal_35mm = details.get(0xA405)
    if focal_35mm:
        return float(focal_35mm) / 36.0 * longer
    focal_mm, pixels_per_unit = details.get(0x920A), details.get(0xA20E)
    unit_mm = EXIF_RESOLUTION_UNIT_MM.get(details.get(0xA210, 2))
    if focal_mm and pixels_per_unit and unit_mm:
        return float(focal_mm) * float(pixels_per_unit) / unit_mm
    return None


#: zlib level of every PNG the project writes with Pillow: level 6 (Pillow's default) takes about 3x as long
#: for files 3-12 % smaller (a 5 Mpx orthophoto: 1.9 s against 0.6 s, 5.3 against 6.0 MB).
PNG_COMPRESSION = 3


def write_png(path: str | PathLike[str], image: np.ndarray) -> None:
    """uint8 (h, w) or (h, w, 3), or uint16 (h, w) array -> PNG."""
    image = np.asarray(image)
    if image.dtype != np.uint8 and not (image.dtype == np.uint16 and image.ndim == 2):
        raise ValueError(f"PNG writer expects uint8 or 2-D uint16, got {image.dtype} {image.shape}")
    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG", compress_level=PNG_COMPRESSION)


def write_jpeg(path: str | PathLike[str], image: np.ndarray, focal_px: float | None = None, quality: int = 95) -> None:
    """uint8 (h, w, 3) -> JPEG; with ``focal_px``, EXIF FocalLength for a 36 mm-wide sensor along the longer side."""
    picture = Image.fromarray(np.asarray(image, dtype=np.uint8))
    exif = Image.Exif()
    exif[0x010F] = "facade3d"
    exif[0x0110] = "synthetic pinhole"
    if focal_px is not None:
        focal_mm = focal_px * 36.0 / max(picture.size)
        details = exif.get_ifd(0x8769)
        details[0x920A] = round(focal_mm, 3)
        details[0xA405] = int(round(focal_mm))
    with atomic_path(path) as tmp:
        picture.save(tmp, format="JPEG", quality=quality, exif=exif)


def write_npy(path: str | PathLike[str], array: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.save(handle, array)


def write_labelled_mesh_ply(
    path: str | PathLike[str],
    vertices: np.ndarray,
    triangles: np.ndarray,
    classes: np.ndarray,
    comments: list[str] = (),
) -> None:
    """Binary PLY: double x, y, z vertices and faces with a uchar ``class`` property.

    vertices : (n, 3) float64 (campaign coordinates may be ~10^6 m: kept in double)
    triangles : (m, 3) int; classes : (m,) uint8 class index.
    """
    from plyfile import PlyData, PlyElement

    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must be (n, 3), got {vertices.shape}")
    if triangles.ndim != 2 or triangles.shape[1] != 3 or len(classes) != len(triangles):
        raise ValueError(f"triangles must be (m, 3) with m classes, got {triangles.shape} and {len(classes)}")
    vertex = np.empty(len(vertices), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])
    vertex["x"], vertex["y"], vertex["z"] = vertices.T
    face = np.empty(len(triangles), dtype=[("vertex_indices", "i4", (3,)), ("class", "u1")])
    face["vertex_indices"] = triangles
    face["class"] = classes
    data = PlyData([PlyElement.describe(vertex, "vertex"), PlyElement.describe(face, "face")], text=False, comments=list(comments))
    write_ply(path, data)


def ply_bytes(data) -> bytes:
    """A binary ``plyfile.PlyData`` as plyfile writes it, each element packed by numpy in one array.

    plyfile writes list properties row by row (about 0.4 s per 10^5 triangles); here every list
    property must be a fixed-length subarray field (``("vertex_indices", "i4", (3,))``).
    """
    from plyfile import PlyListProperty

    if data.text:
        raise ValueError("ply_bytes writes binary PLY only")
    parts = [data.header.encode("ascii") + b"\n"]
    for element in data:
        fields, columns = [], []
        for k, prop in enumerate(element.properties):
            column = element.data[prop.name]
            if isinstance(prop, PlyListProperty):
                if column.ndim != 2:
                    raise ValueError(f"list property {element.name}.{prop.name} must be a fixed-length subarray field")
                count_type, value_type = prop.list_dtype(data.byte_order)
                fields += [(f"count{k}", count_type), (f"values{k}", value_type, column.shape[1:])]
                columns += [column.shape[1], column]
            else:
                fields.append((f"value{k}", prop.dtype(data.byte_order)))
                columns.append(column)
        packed = np.empty(len(element.data), dtype=fields)
        for name, column in zip(packed.dtype.names, columns, strict=True):
            packed[name] = column
        parts.append(packed.tobytes())
    return b"".join(parts)


def write_ply(path: str | PathLike[str], data) -> None:
    """A binary ``plyfile.PlyData`` written atomically (:func:`ply_bytes`)."""
    body = ply_bytes(data)
    with atomic_path(path) as tmp:
        tmp.write_bytes(body)


def read_training_index(root: str | PathLike[str], files: tuple[str, ...]) -> tuple[Path, list[dict]]:
    """The rows of a training set's ``index.csv`` (:func:`facade3d.synth.training.generate_training_set`):
    ids unique and non-empty, and every file column in ``files`` naming an existing file under ``root``.
    Returns the index's path and its rows (str values); InputError naming the file and row otherwise."""
    import pandas as pd

    from .errors import InputError

    index_path = Path(root) / "index.csv"
    if not index_path.is_file():
        raise InputError(index_path, "index not found")
    try:
        index = pd.read_csv(index_path, dtype=str, keep_default_na=False)
    except (OSError, ValueError) as exc:
        raise InputError(index_path, f"not a readable CSV file ({exc})") from None
    missing = [column for column in ("id", *files) if column not in index.columns]
    if missing:
        raise InputError(index_path, f"missing column(s): {', '.join(missing)}")
    if index.empty:
        raise InputError(index_path, "no rows")
    rows, seen = index.to_dict("records"), {}
    for i, row in enumerate(rows):
        where = f"row {i + 1}"
        if not row["id"] or row["id"] in seen:
            raise InputError(index_path, f"id {row['id']!r} is empty or duplicates {seen.get(row['id'])}", row=where)
        seen[row["id"]] = where
        for column in files:
            if not row[column] or not (Path(root) / row[column]).is_file():
                raise InputError(index_path, f"{column} file {row[column]!r} does not exist", row=where)
    return index_path, rows


@dataclass(frozen=True)
class PlyModel:
    """A PLY read for evaluation: vertices (n, 3) float64, triangles (t, 3) or None, the vertex
    array (fields by their in-memory names: ``class``, not ``scalar_class``), and the ``crs`` and
    ``local_origin`` of its comments (None when absent)."""

    vertices: np.ndarray
    triangles: np.ndarray | None
    fields: np.ndarray
    crs: str | None
    origin: LocalOrigin | None


#: The names PLY writers give a face's list of vertex indices (plyfile, Blender, MeshLab, CloudCompare: the first).
PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


def read_plydata(path: str | PathLike[str]):
    """``plyfile.PlyData`` of a PLY file, binary triangles read at once as a (t, 3) field (plyfile's
    ``known_list_len``; a text PLY's faces stay one array per face). InputError naming the file when
    it is missing or not a PLY, or when a binary file's faces are not all triangles."""
    from plyfile import PlyData, PlyElementParseError, PlyParseError

    try:
        return PlyData.read(str(path), known_list_len={"face": dict.fromkeys(PLY_FACE_LISTS, 3)})
    except FileNotFoundError:
        raise InputError(path, "file not found") from None
    except PlyElementParseError as exc:
        if exc.message == "unexpected list length":
            raise InputError(path, f"faces are not all triangles (face index {exc.row} is not)") from None
        raise InputError(path, f"not a readable PLY ({exc})") from None
    except (PlyParseError, ValueError, EOFError) as exc:
        raise InputError(path, f"not a readable PLY ({exc})") from None


def read_ply(path: str | PathLike[str]) -> PlyModel:
    """A model, cloud or true mesh PLY (plyfile); InputError naming the file when it is not one."""
    data = read_plydata(path)
    if "vertex" not in data or not {"x", "y", "z"} <= set(data["vertex"].data.dtype.names):
        raise InputError(path, "no vertex element with x, y, z")
    names = data["vertex"].data.dtype.names
    both = [name for name in PLY_SCALAR_PROPERTIES if name in names and PLY_SCALAR_PREFIX + name in names]
    if both:
        raise InputError(path, f"vertex properties {', '.join(both)} appear both plain and as {PLY_SCALAR_PREFIX}<name>")
    fields = _with_memory_names(data["vertex"].data)
    vertices = np.column_stack([np.asarray(fields[k], dtype=np.float64) for k in "xyz"])
    triangles = None
    if "face" in data and len(data["face"].data):
        lists = [name for name in PLY_FACE_LISTS if name in data["face"].data.dtype.names]
        if not lists:
            raise InputError(path, f"faces have no list of vertex indices (a property named {' or '.join(PLY_FACE_LISTS)})")
        faces = data["face"].data[lists[0]]  # (t, 3) as binary triangles are read, else one array per face
        try:
            triangles = (np.vstack(faces) if faces.dtype == object else faces).astype(np.int64)
        except ValueError:
            raise InputError(path, "faces are not all triangles") from None
        if triangles.shape[1] != 3:
            raise InputError(path, f"faces have {triangles.shape[1]} vertices; triangles expected")
    crs, origin = None, None
    for comment in data.comments:
        key, _, value = comment.partition(" ")
        if key == "crs":
            crs = value.strip()
        elif key == "local_origin":
            try:
                offset = tuple(float(v) for v in value.split())
            except ValueError:
                offset = ()
            if len(offset) != 3:
                raise InputError(path, f"malformed comment {comment!r}: expected 'local_origin E N H'")
            origin = LocalOrigin(offset)
    return PlyModel(vertices, triangles, fields, crs, origin)
