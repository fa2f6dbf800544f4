"""The report's 3D view of a façade: one self-contained HTML page (``viewer.html`` beside this module).

A small WebGL viewer written for this (no library, no network: it works from ``file://`` and inside the
report's frame): ``mesh.glb`` embedded as base64 and drawn with its photo texture, a toggle to the
deviation colours of ``deviation.ply`` (the same vertices), and the survey points near the model.
The model turns slowly in front of the façade until dragged; the wheel zooms.
"""

from __future__ import annotations

import base64
import json
import struct
from importlib.resources import files
from os import PathLike

import numpy as np
import pandas as pd

from .errors import InputError
from .exchange import atomic_path, read_plydata

#: Survey points farther than this (metres) outside the model's bounding box are not shown.
SURVEY_MARGIN_M = 1.0
#: Colours (RGB) of the survey points by code; other codes are white.
CODE_COLOURS = {"gcp": (255, 60, 60), "opening": (255, 220, 0), "ledge": (255, 0, 255), "corner": (0, 230, 255)}


def read_glb_json(glb: bytes, path: str | PathLike[str]) -> dict:
    """The JSON chunk of a GLB file's bytes; InputError naming the file when it is not a GLB."""
    if len(glb) < 20 or glb[:4] != b"glTF":
        raise InputError(path, "not a GLB (binary glTF) file")
    length = struct.unpack_from("<I", glb, 12)[0]
    return json.loads(glb[20 : 20 + length])


def glb_positions(glb: bytes, gltf: dict) -> np.ndarray:
    """(n, 3) float32 POSITION of the first mesh's first primitive (tightly packed, as facade3d writes it)."""
    accessor = gltf["accessors"][gltf["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    view = gltf["bufferViews"][accessor["bufferView"]]
    start = 20 + struct.unpack_from("<I", glb, 12)[0] + 8 + view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    return np.frombuffer(glb, dtype="<f4", count=3 * accessor["count"], offset=start).reshape(-1, 3)


def viewer_html(glb_path: str | PathLike[str], deviation_ply: str | PathLike[str], survey: pd.DataFrame | None, title: str) -> str:
    """The viewer page of a façade.

    glb_path : its ``mesh.glb`` (glTF Y up, metres minus ``asset.extras.local_origin``); deviation_ply : its
    ``deviation.ply`` (per-vertex colours of the same vertices, campaign minus the same origin, Z up);
    survey : ``read_survey`` table or None. InputError naming the file when the two models' vertices differ.
    """
    glb = open(glb_path, "rb").read()
    gltf = read_glb_json(glb, glb_path)
    positions = glb_positions(glb, gltf).astype(np.float64)
    deviation = read_plydata(deviation_ply)
    vertex = deviation["vertex"].data
    as_gltf = np.column_stack([vertex["x"], vertex["z"], -vertex["y"]]).astype(np.float64)  # local Z up -> glTF Y up
    if len(as_gltf) != len(positions) or np.abs(as_gltf - positions).max() > 1e-3:
        raise InputError(deviation_ply, f"its {len(as_gltf)} vertices are not those of {glb_path} ({len(positions)})")
    colours = np.column_stack([vertex["red"], vertex["green"], vertex["blue"]]).astype(np.uint8)
    legend = next((c.split(":", 1)[1].strip() for c in deviation.comments if c.startswith("colour:")), "deviation")
    origin = gltf["asset"].get("extras", {}).get("local_origin", {"E": 0.0, "N": 0.0, "H": 0.0})
    points, point_colours = np.zeros((0, 3)), np.zeros((0, 3), dtype=np.uint8)
    if survey is not None and len(survey):
        local = survey[["E", "N", "H"]].to_numpy(dtype=np.float64) - [origin["E"], origin["N"], origin["H"]]
        points = np.column_stack([local[:, 0], local[:, 2], -local[:, 1]])
        near = ((points >= positions.min(axis=0) - SURVEY_MARGIN_M) & (points <= positions.max(axis=0) + SURVEY_MARGIN_M)).all(axis=1)
        points = points[near]
        codes = survey["code"].astype(str).str.split(":").str[0].to_numpy()[near]
        point_colours = np.array([CODE_COLOURS.get(c, (255, 255, 255)) for c in codes], dtype=np.uint8).reshape(-1, 3)
    data = {
        "glb": base64.b64encode(glb).decode("ascii"),
        "deviation": base64.b64encode(colours.tobytes()).decode("ascii"),
        "legend": f"deviation: {legend}",
        "survey": {"positions": np.round(points, 4).ravel().tolist(), "colours": point_colours.ravel().tolist()},
    }
    template = files("facade3d").joinpath("viewer.html").read_text(encoding="utf-8")
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;")
    return template.replace("__TITLE__", f"{safe_title}: 3D model").replace("__DATA__", json.dumps(data).replace("</", "<\\/"))


def write_viewer(path: str | PathLike[str], *args, **kwargs) -> None:
    """Write :func:`viewer_html` (same arguments) to ``path``, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(viewer_html(*args, **kwargs), encoding="utf-8")
