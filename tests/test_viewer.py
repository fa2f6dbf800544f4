"""The report's 3D viewer: the page's data from mesh.glb, deviation.ply and the survey; drawn in headless Chromium."""

import base64
import json
import re
import shutil
import warnings

import numpy as np
import pandas as pd
import pytest
from conftest import browser_required, chromium, console_errors
from PIL import Image
from plyfile import PlyData, PlyElement
from test_mesh import grid_cloud
from test_mesh_export import ORIGIN, quadrant_photo

from facade3d.errors import InputError
from facade3d.mesh import MeshFiles, build_mesh, export_mesh
from facade3d.viewer import viewer_html, write_viewer

BACKGROUND = (32, 36, 42)  # the page's and the canvas's clear colour


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """mesh.glb of a small recessed wall, its deviation.ply (red left half, blue right) and a survey (one point far off)."""
    cloud = grid_cloud(recess=(20, 35, 10, 25, 0.5))
    cloud["x"] += 80.0
    cloud["y"] += 40.0
    mesh = build_mesh(cloud, (40, 60))
    outdir = tmp_path_factory.mktemp("viewer")
    files = MeshFiles.in_directory(outdir)
    export_mesh(mesh, quadrant_photo(), ORIGIN, "EPSG:2100", files)
    vertex = np.empty(len(mesh.vertices), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    vertex["x"], vertex["y"], vertex["z"] = mesh.vertices.T
    left = mesh.vertices[:, 0] < np.median(mesh.vertices[:, 0])
    vertex["red"], vertex["blue"] = np.where(left, 255, 0), np.where(left, 0, 255)
    vertex["green"] = 0
    comments = ["colour: |distance_to_survey_m| blue < green < yellow < red from 0 to 0.1000 m (red beyond)"]
    PlyData([PlyElement.describe(vertex, "vertex")], comments=comments).write(str(outdir / "deviation.ply"))
    corners = mesh.vertices[[0, -1]] + ORIGIN.offset
    survey = pd.DataFrame(
        {
            "id": ["P1", "P2", "P3"],
            "E": [corners[0, 0], corners[1, 0], corners[0, 0] + 50.0],
            "N": [corners[0, 1], corners[1, 1], corners[0, 1]],
            "H": [corners[0, 2], corners[1, 2], corners[0, 2]],
            "code": ["gcp", "opening:door", "wall"],
        }
    )
    return files.glb, outdir / "deviation.ply", survey, mesh


def page_data(html: str) -> dict:
    return json.loads(re.search(r'<script type="application/json" id="data">(.*?)</script>', html, re.S).group(1))


def test_the_page_carries_the_glb_the_deviation_colours_and_the_survey_near_the_model(model):
    glb, deviation, survey, mesh = model
    html = viewer_html(glb, deviation, survey, "front <1>")
    assert "http" not in re.sub(r'<script type="application/json".*?</script>', "", html, flags=re.S)  # nothing fetched
    assert "front &lt;1&gt;: 3D model" in html.replace(">:", "&gt;:")
    data = page_data(html)
    assert base64.b64decode(data["glb"]) == glb.read_bytes()
    colours = np.frombuffer(base64.b64decode(data["deviation"]), np.uint8).reshape(-1, 3)
    assert len(colours) == len(mesh.vertices) and {tuple(c) for c in colours} == {(255, 0, 0), (0, 0, 255)}
    assert data["legend"] == "deviation: |distance_to_survey_m| blue < green < yellow < red from 0 to 0.1000 m (red beyond)"
    positions = np.array(data["survey"]["positions"]).reshape(-1, 3)
    assert len(positions) == 2  # the point 50 m off is left out
    local = mesh.vertices[[0, -1]]
    assert np.allclose(positions, np.column_stack([local[:, 0], local[:, 2], -local[:, 1]]), atol=1e-3)  # glTF Y up
    assert data["survey"]["colours"] == [255, 60, 60, 255, 220, 0]  # gcp red, opening yellow


def test_a_deviation_of_another_mesh_is_refused(model, tmp_path):
    glb, deviation, survey, _ = model
    ply = PlyData.read(str(deviation))
    PlyData([PlyElement.describe(ply["vertex"].data[:-1], "vertex")]).write(str(tmp_path / "other.ply"))
    with pytest.raises(InputError, match="other.ply.*not those of"):
        viewer_html(glb, tmp_path / "other.ply", survey, "front")
    (tmp_path / "bad.glb").write_bytes(b"not a glb at all")
    with pytest.raises(InputError, match="bad.glb.*not a GLB"):
        viewer_html(tmp_path / "bad.glb", deviation, survey, "front")


def test_the_viewer_draws_the_textured_model_and_its_deviation_in_chromium(model, tmp_path):
    if not shutil.which("chromium"):
        assert not browser_required(), "FACADE3D_BROWSER_TEST is set but chromium is not installed"
        warnings.warn(pytest.PytestWarning("chromium is not installed: the viewer's headless-browser check did not run"), stacklevel=1)
        return
    glb, deviation, survey, _ = model
    write_viewer(tmp_path / "viewer.html", glb, deviation, survey, "front")
    url = (tmp_path / "viewer.html").as_uri()
    dom = chromium(url, "--dump-dom")
    assert dom.returncode == 0 and 'data-state="drawn"' in dom.stdout, re.findall(r'<span id="status">[^<]*', dom.stdout)
    assert not console_errors(dom.stderr), console_errors(dom.stderr)
    shots = {}
    for mode in ("", "#deviation"):
        result = chromium(url + mode, f"--screenshot={tmp_path / 'shot.png'}")
        assert result.returncode == 0 and not console_errors(result.stderr), console_errors(result.stderr)
        picture = np.array(Image.open(tmp_path / "shot.png").convert("RGB"))[60:]  # below the button bar
        shots[mode] = picture
        drawn = np.abs(picture.astype(int) - BACKGROUND).max(axis=2) > 30
        assert drawn.mean() > 0.05, f"the canvas is blank ({drawn.mean():.1%} drawn) in mode {mode or 'texture'}"
    textured, coloured = shots[""].reshape(-1, 3), shots["#deviation"].reshape(-1, 3)
    assert (np.abs(textured.astype(int) - coloured).max(axis=1) > 30).mean() > 0.05  # the toggle changes the picture
    green = (textured[:, 1] > 200) & (textured[:, 0] < 60) & (textured[:, 2] < 60)  # the photo's green quadrant, only in the texture
    assert green.mean() > 0.005 and not ((coloured[:, 1] > 200) & (coloured[:, 0] < 60)).any()
