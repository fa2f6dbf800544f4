"""Heritage outputs: elevation frame, orthophoto, DXF elevation drawing, CityJSON LoD3 (hand-built façades)."""

import json
from dataclasses import replace
from pathlib import Path

import ezdxf
import numpy as np
import pandas as pd
import pytest
from ezdxf import recover
from PIL import Image
from scipy import ndimage
from shapely.geometry import LinearRing

from facade3d.classes import ETRIMS
from facade3d.crs import LocalOrigin
from facade3d.elements import elements_table, find_elements
from facade3d.errors import InputError
from facade3d.heritage import (
    ElevationFrame,
    facade_cityjson,
    fit_outline,
    grid_st,
    mean_boundary_distance,
    read_openings,
    render_orthophoto,
    survey_outlines,
    write_cityjson,
    write_dxf_preview,
    write_elevation_dxf,
    write_orthophoto,
    write_preview,
)
from facade3d.heritage.elevation_frame import rectangle_ring, round_arch_ring
from facade3d.heritage.orthophoto import sample_bilinear

WIDTH, HEIGHT = 4.0, 3.0
GRID = (256, 256)
AZIMUTH = np.radians(73.0)  # of the s axis, clockwise from grid north
S_AXIS = np.array([np.sin(AZIMUTH), np.cos(AZIMUTH), 0.0])
NORMAL = np.cross(S_AXIS, [0.0, 0.0, 1.0])
ORIGIN = np.array([502012.345, 3931044.678, 4.2])
# the truth: a rectangular window and an arched door, façade metres
WINDOW = (1.0, 1.0, 2.0, 2.2)
DOOR = (2.6, 0.0, 3.6, 2.4)
TRUE_RINGS = {"window": rectangle_ring(*WINDOW), "door": round_arch_ring(*DOOR, segments=96)}


def true_frame() -> ElevationFrame:
    return ElevationFrame(ORIGIN, S_AXIS, NORMAL, WIDTH, HEIGHT, "EPSG:2100")


def campaign(s, t, n=0.0) -> np.ndarray:
    s, t, n = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (s, t, n)))
    return ORIGIN + s.ravel()[:, None] * S_AXIS + t.ravel()[:, None] * np.array([0, 0, 1.0]) + n.ravel()[:, None] * NORMAL


@pytest.fixture
def elements_csv(tmp_path):
    """elements.csv made by the real elements stage from a label grid rasterised from the true openings."""
    u, v = np.meshgrid(np.arange(GRID[1]), np.arange(GRID[0]))
    st = grid_st(u.ravel(), v.ravel(), GRID, (WIDTH, HEIGHT))
    labels = np.full(GRID, ETRIMS.index("building"), dtype=np.uint8).ravel()
    from shapely import contains_xy
    from shapely.geometry import Polygon

    for cls, ring in TRUE_RINGS.items():
        labels[contains_xy(Polygon(ring), st[:, 0], st[:, 1])] = ETRIMS.index(cls)
    elements, _ = find_elements(labels.reshape(GRID), ETRIMS)
    table = elements_table("test_facade", elements, (WIDTH / GRID[1], HEIGHT / GRID[0]), GRID, "median")
    path = tmp_path / "elements.csv"
    table.to_csv(path, index=False)
    return path


# ---------------------------------------------------------------- frame


def test_frame_is_vertical_least_squares_and_oriented():
    rng = np.random.default_rng(7)
    s, t = np.meshgrid(np.linspace(0, WIDTH, 41), np.linspace(0, HEIGHT, 31))
    relief = np.where((s > 1) & (s < 2) & (t > 1), -0.5, 0.0) + np.where((t > 2.0) & (t < 2.3), 0.1, 0.0)  # a recess and a ledge
    points = campaign(s, t, relief) + rng.normal(0, 0.002, (s.size, 3))
    wall = np.abs(relief.ravel()) < 1e-9
    frame = ElevationFrame.fit(points[wall], "EPSG:2100", outside=ORIGIN + 10 * NORMAL)
    assert frame.normal[2] == 0.0 and frame.s_axis[2] == 0.0
    assert np.degrees(np.arccos(frame.s_axis @ S_AXIS)) < 0.1
    assert np.allclose(np.cross(frame.s_axis, frame.t_axis), frame.normal)
    assert np.linalg.norm(frame.origin - ORIGIN) < 0.01  # the extent's bottom-left, within the noise
    # seen from the other side, s runs the other way
    behind = ElevationFrame.fit(points[wall], "EPSG:2100", outside=ORIGIN - 10 * NORMAL)
    assert behind.s_axis @ S_AXIS < -0.999
    # known façade coordinates fix the origin by least squares
    st = np.column_stack([s.ravel(), t.ravel()])[wall]
    anchored = ElevationFrame.fit(points[wall], "EPSG:2100", st=st, size_m=(WIDTH, HEIGHT))
    assert np.linalg.norm(anchored.origin - ORIGIN) < 0.002
    assert (anchored.width_m, anchored.height_m) == (WIDTH, HEIGHT)


def test_frame_round_trips_in_double_precision():
    frame = true_frame()
    points = campaign([0.0, 1.234567, 3.9], [0.0, 2.5, 0.001], [0.0, -0.3, 0.07])
    stn = frame.to_frame(points)
    assert np.allclose(stn, [[0, 0, 0], [1.234567, 2.5, -0.3], [3.9, 0.001, 0.07]], atol=1e-9)
    assert np.abs(frame.to_campaign(stn) - points).max() < 1e-9
    again = ElevationFrame.from_dict(json.loads(json.dumps(frame.as_dict())))
    assert np.array_equal(again.origin, frame.origin) and again.crs == "EPSG:2100"
    assert frame.as_dict()["normal_azimuth_deg"] == pytest.approx((73.0 + 90.0) % 360)


def test_frame_of_a_blob_warns(caplog):
    blob = np.random.default_rng(0).normal(0, 1, (50, 3)) + ORIGIN
    ElevationFrame.fit(blob, "EPSG:2100", outside=ORIGIN + [0, -10, 0])
    assert "poorly defined" in caplog.text


def test_frame_refuses_bad_points():
    with pytest.raises(ValueError, match="n >= 3"):
        ElevationFrame.fit(np.zeros((2, 3)), "EPSG:2100", outside=np.ones(3))
    column = np.column_stack([np.zeros(5), np.zeros(5), np.arange(5.0)])
    with pytest.raises(ValueError, match="one vertical line"):
        ElevationFrame.fit(column + ORIGIN, "EPSG:2100", outside=ORIGIN)
    with pytest.raises(ValueError, match="orient"):
        ElevationFrame.fit(campaign([0, 1, 2], [0, 1, 0]), "EPSG:2100")


def test_grid_st_pixel_centres():
    st = grid_st([0, 255], [255, 0], GRID, (WIDTH, HEIGHT))
    assert np.allclose(st, [[0.5 * WIDTH / 256, 0.5 * HEIGHT / 256], [WIDTH - 0.5 * WIDTH / 256, HEIGHT - 0.5 * HEIGHT / 256]])


# ---------------------------------------------------------------- openings from elements.csv


def test_openings_match_the_true_outlines(elements_csv):
    openings = {o.cls: o for o in read_openings(elements_csv, GRID, (WIDTH, HEIGHT))}
    assert set(openings) == {"window", "door"}
    assert openings["door"].arch and not openings["window"].arch
    for cls, opening in openings.items():
        assert mean_boundary_distance(opening.ring, TRUE_RINGS[cls]) <= 0.02, cls
        assert LinearRing(opening.ring).is_ccw  # counter-clockwise in (s, t), seen from outside


def test_read_openings_names_the_file_and_problem(tmp_path, elements_csv):
    table = pd.read_csv(elements_csv)
    table.drop(columns="polygon_px").to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(InputError, match="a.csv.*polygon_px"):
        read_openings(tmp_path / "a.csv", GRID, (WIDTH, HEIGHT))
    table.assign(polygon_px="1,2;x,4;5,6").to_csv(tmp_path / "b.csv", index=False)
    with pytest.raises(InputError, match="b.csv, line 2.*malformed"):
        read_openings(tmp_path / "b.csv", GRID, (WIDTH, HEIGHT))


def test_mean_boundary_distance_known_value():
    square = rectangle_ring(0, 0, 1, 1)
    assert mean_boundary_distance(square, rectangle_ring(-0.01, -0.01, 1.01, 1.01)) == pytest.approx(0.01, abs=1e-4)


# ---------------------------------------------------------------- orthophoto

DOTS = np.array([[0.5, 0.5], [3.5, 0.5], [3.5, 2.5], [0.5, 2.5], [2.5, 1.6], [1.5, 2.6]])


def textured_facade():
    """Local vertices, faces, uv and texture of the 4 x 3 m wall with the window recessed 0.3 m; origin.

    The texture (400 x 400 px, 1 cm/px on the wall) is grey with black dots at DOTS; its bottom band (red) dresses the recess."""
    frame = true_frame()
    step = 0.1
    s, t = np.meshgrid(np.arange(0, WIDTH + step / 2, step), np.arange(0, HEIGHT + step / 2, step))
    wall_st = np.column_stack([s.ravel(), t.ravel()])
    nx = s.shape[1]
    faces = []
    for j in range(s.shape[0] - 1):
        for i in range(nx - 1):
            cs, ct = (i + 0.5) * step, (j + 0.5) * step
            if WINDOW[0] < cs < WINDOW[2] and WINDOW[1] < ct < WINDOW[3]:
                continue
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
            faces += [[a, b, d], [a, d, c]]
    stn = np.column_stack([wall_st, np.zeros(len(wall_st))])
    uv = np.column_stack([wall_st[:, 0] / WIDTH, (HEIGHT - wall_st[:, 1]) / HEIGHT * 0.75])
    back = np.array(
        [[WINDOW[0], WINDOW[1], -0.3], [WINDOW[2], WINDOW[1], -0.3], [WINDOW[2], WINDOW[3], -0.3], [WINDOW[0], WINDOW[3], -0.3]]
    )
    k = len(stn)
    stn = np.vstack([stn, back])
    uv = np.vstack([uv, [[0.1, 0.9], [0.2, 0.9], [0.2, 0.8], [0.1, 0.8]]])
    faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    texture = np.full((400, 400, 3), 150, dtype=np.uint8)
    texture[300:] = (220, 20, 20)
    y, x = np.mgrid[0:400, 0:400] + 0.5
    for ds, dt in DOTS:
        texture[(x - ds * 100) ** 2 + (y - (HEIGHT - dt) * 100) ** 2 <= 3.5**2] = 0
    points = frame.to_campaign(stn)
    origin = LocalOrigin.around(points)
    return frame, origin, origin.to_local(points), np.array(faces), uv, texture


def test_orthophoto_geometry_scale_and_transparency(tmp_path):
    frame, origin, vertices, faces, uv, texture = textured_facade()
    gsd = 0.01
    ortho = render_orthophoto(vertices, faces, uv, texture, origin, frame, gsd, extent_st=(-0.2, -0.2, WIDTH + 0.2, HEIGHT + 0.2))
    assert ortho.image.shape == (340, 440, 4)
    alpha = ortho.image[..., 3]
    assert (alpha[:20] == 0).all() and (alpha[:, :20] == 0).all() and (alpha[21:-21, 21:-21] == 255).all()
    # the recess's back face is seen through the window, in its own (red) texture
    row, col = int((HEIGHT + 0.2 - 1.6) / gsd), int((0.2 + 1.5) / gsd)
    assert tuple(ortho.image[row, col, :3]) == (220, 20, 20)
    # dots found where they are, distances true to 0.5 %
    dark = (ortho.image[..., :3].max(axis=2) < 60) & (alpha == 255)
    labels, count = ndimage.label(dark)
    assert count == len(DOTS)
    centres = np.array(ndimage.center_of_mass(dark, labels, range(1, count + 1)))
    found = ortho.pixel_to_campaign(centres[:, 1] + 0.5, centres[:, 0] + 0.5)
    truth = campaign(DOTS[:, 0], DOTS[:, 1])
    nearest = np.linalg.norm(found[:, None] - truth[None], axis=2).argmin(axis=1)
    assert sorted(nearest) == list(range(len(DOTS)))
    assert np.linalg.norm(found - truth[nearest], axis=1).max() < gsd / 2
    a, b = np.triu_indices(len(DOTS), 1)
    ratio = np.linalg.norm(found[a] - found[b], axis=1) / np.linalg.norm(truth[nearest][a] - truth[nearest][b], axis=1)
    assert np.abs(ratio - 1).max() < 0.005

    write_orthophoto(tmp_path / "ortho.png", tmp_path / "ortho.json", ortho)
    with Image.open(tmp_path / "ortho.png") as png:
        assert png.mode == "RGBA" and np.array_equal(np.array(png), ortho.image)
    sidecar = json.loads((tmp_path / "ortho.json").read_text())
    assert sidecar["crs"] == "EPSG:2100" and sidecar["metres_per_pixel"] == gsd and sidecar["image"] == "ortho.png"
    affine = sidecar["pixel_to_crs"]
    corner, col_step, row_step = (np.array([affine[k][c] for c in "ENH"]) for k in ("top_left_corner", "column_step", "row_step"))
    # the sidecar alone puts the first dot's pixel on its surveyed point
    r, c = centres[nearest.tolist().index(0)]
    assert np.linalg.norm(corner + c * col_step + r * row_step + 0.5 * (col_step + row_step) - truth[0]) < gsd / 2
    assert sidecar["world_file_st"]["lines"] == [gsd, 0.0, 0.0, -gsd, -0.2 + gsd / 2, HEIGHT + 0.2 - gsd / 2]

    write_preview(tmp_path / "preview.png", ortho, title="test_facade", max_size=220)
    with Image.open(tmp_path / "preview.png") as preview:
        picture = np.array(preview)
    assert picture.shape[1] > 220 and picture.shape[0] > 170
    below = picture[170 + 12 :]  # under the image: the scale bar's black quarters
    assert (below.max(axis=2) < 30).sum() > 20


def test_texture_samples_are_bilinear_within_a_level_and_the_edges_repeat():
    texture = np.random.default_rng(3).integers(0, 256, (37, 53, 3)).astype(np.uint8)
    rows, cols = np.random.default_rng(4).uniform(-3.0, [40.0, 56.0], (1003, 2)).T  # beyond every edge too
    exact = [ndimage.map_coordinates(texture[..., c].astype(np.float64), [rows, cols], order=1, mode="nearest") for c in range(3)]
    sampled = sample_bilinear(texture, rows, cols)
    assert sampled.dtype == np.uint8 and sampled.shape == (1003, 3)
    assert np.abs(sampled.astype(np.float64) - np.column_stack(exact)).max() <= 1.0
    np.testing.assert_array_equal(sample_bilinear(texture, rows, cols, block=10), sampled)  # in 11 blocks, the last partial
    np.testing.assert_array_equal(sample_bilinear(texture, np.array([2.0, -1.0]), np.array([5.0, 60.0])), texture[[2, 0], [5, 52]])


def test_orthophoto_refuses_bad_input():
    frame, origin, vertices, faces, uv, texture = textured_facade()
    with pytest.raises(ValueError, match="uv"):
        render_orthophoto(vertices, faces, uv[:-1], texture, origin, frame)
    with pytest.raises(ValueError, match="texture"):
        render_orthophoto(vertices, faces, uv, texture.astype(np.float32), origin, frame)
    with pytest.raises(ValueError, match="faces"):
        render_orthophoto(vertices, faces + len(vertices), uv, texture, origin, frame)


# ---------------------------------------------------------------- DXF


def survey_table() -> pd.DataFrame:
    rows = []
    for s0 in (0.3, 3.7):  # two ledges, surveyed on their left and right edges, 7 cm proud
        for t in np.linspace(0.1, 2.0, 5):
            rows += [(s0, t, 0.07, "ledge"), (s0 + 0.2, t, 0.07, "ledge")]
    rows += [(0.5, 0.5, 0.0, "wall"), (3.0, 2.8, 0.0, "wall"), (1.0, 1.0, 0.0, "opening")]
    rows += [(2.0, 1.0, 5.0, "wall")]  # another wall's point: not drawn
    return survey_frame(campaign(*np.array([r[:3] for r in rows]).T), [r[3] for r in rows], "P")


def survey_frame(points: np.ndarray, codes: list[str], prefix: str) -> pd.DataFrame:
    """A survey table of campaign points (n, 3) with their codes, ids ``<prefix>000``..."""
    return pd.DataFrame(
        {"id": [f"{prefix}{i:03d}" for i in range(len(codes))], "E": points[:, 0], "N": points[:, 1], "H": points[:, 2], "code": codes}
    )


def test_dxf_elevation_drawing(tmp_path, elements_csv):
    openings = read_openings(elements_csv, GRID, (WIDTH, HEIGHT))
    counts = write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), openings, survey_table(), "test_facade", scale=50)
    assert counts == {"openings": 2, "survey_points": 23, "ledges": 2}
    doc, auditor = recover.readfile(tmp_path / "elevation.dxf")
    assert not auditor.has_errors
    assert not doc.audit().has_errors
    assert doc.units == ezdxf.units.M
    for layer in ("FACADE_OUTLINE", "WINDOW", "DOOR", "LEDGE", "SURVEY_POINTS", "SURVEY_IDS", "TITLE"):
        assert layer in doc.layers
    msp = doc.modelspace()
    outline = msp.query('LWPOLYLINE[layer=="FACADE_OUTLINE"]')[0]
    assert outline.closed and np.allclose([p[:2] for p in outline.get_points()], rectangle_ring(0, 0, WIDTH, HEIGHT))
    for cls, layer in (("window", "WINDOW"), ("door", "DOOR")):
        drawn = [
            np.array([(v.x, v.y) for v in ezdxf.path.make_path(e).flattening(0.001)])
            for e in msp.query(f'*[layer=="{layer}"]')
            if e.dxftype() != "TEXT"
        ]
        assert mean_boundary_distance(np.vstack(drawn), TRUE_RINGS[cls]) <= 0.02, cls
    assert msp.query('LWPOLYLINE[layer=="WINDOW"]')[0].closed
    assert len(msp.query('ARC[layer=="DOOR"]')) == 1  # the round arch is a true arc
    ledges = msp.query('LWPOLYLINE[layer=="LEDGE"]')
    assert len(ledges) == 2 and all(p.closed for p in ledges)
    extents = sorted(np.array([p[:2] for p in pl.get_points()]).min(axis=0)[0] for pl in ledges)
    assert np.allclose(extents, [0.3, 3.7], atol=1e-6)
    assert len(msp.query('POINT[layer=="SURVEY_POINTS"]')) == 23
    ids = {e.dxf.text for e in msp.query('TEXT[layer=="SURVEY_IDS"]')}
    assert "P000" in ids and "P023" not in ids
    title = " ".join(e.dxf.text for e in msp.query('TEXT[layer=="TITLE"]'))
    assert "EPSG:2100" in title and "1:50" in title and "test_facade" in title and "502012.345" in title


def test_a_door_is_a_door_in_the_drawing_and_the_city_model(tmp_path, elements_csv):
    openings = read_openings(elements_csv, GRID, (WIDTH, HEIGHT))
    assert sorted((o.cls, o.name) for o in openings) == [("door", "door_2"), ("window", "window_1")]  # the class flows from elements.csv
    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), openings, None, "test_facade", scale=50)
    msp = ezdxf.readfile(tmp_path / "elevation.dxf").modelspace()
    assert [e.dxf.text for e in msp.query('TEXT[layer=="DOOR"]')] == ["door_2"]
    assert [e.dxf.text for e in msp.query('TEXT[layer=="WINDOW"]')] == ["window_1"]
    assert len(msp.query('ARC[layer=="DOOR"]')) == 1 and len(msp.query('LWPOLYLINE[layer=="WINDOW"]')) == 1
    data = facade_cityjson(true_frame(), openings, "test_facade")
    geometry = data["CityObjects"]["test_facade"]["geometry"][0]
    vertices = np.array(data["vertices"]) * data["transform"]["scale"] + data["transform"]["translate"]
    surfaces = geometry["semantics"]["surfaces"]
    (door,) = [b for b, v in zip(geometry["boundaries"], geometry["semantics"]["values"]) if surfaces[v]["type"] == "Door"]
    door_st = true_frame().to_frame(vertices[door[0]])
    assert np.allclose([door_st[:, 0].min(), door_st[:, 0].max(), door_st[:, 1].min()], [DOOR[0], DOOR[2], DOOR[1]], atol=0.02)


def test_dxf_opens_on_the_facade(tmp_path, elements_csv):
    openings = read_openings(elements_csv, GRID, (WIDTH, HEIGHT))
    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), openings, survey_table(), "test_facade", scale=50)
    doc = ezdxf.readfile(tmp_path / "elevation.dxf")
    extmin, extmax = np.array(doc.header["$EXTMIN"])[:2], np.array(doc.header["$EXTMAX"])[:2]
    (title_box,) = doc.modelspace().query('LWPOLYLINE[layer=="TITLE"]')
    title = np.array([p[:2] for p in title_box.get_points()])
    # the façade's left edge and top, the title block under it (wider than this 4 m façade)
    assert np.allclose(extmin, [0.0, title[:, 1].min()], atol=0.01)
    assert np.allclose(extmax, [max(WIDTH, title[:, 0].max()), HEIGHT], atol=0.01)
    (view,) = doc.viewports.get("*Active")
    centre = np.array(view.dxf.center)[:2]
    assert np.allclose(centre, (extmin + extmax) / 2, atol=1e-6)
    size = extmax - extmin
    assert max(size[1], size[0] / 1.34) < view.dxf.height < 1.2 * max(size[1], size[0] / 1.34)  # the whole drawing in a 4:3 window


# ---------------------------------------------------------------- CityJSON


def newell(points: np.ndarray) -> np.ndarray:
    normal = np.sum(np.cross(points, np.roll(points, -1, axis=0)), axis=0)
    return normal / np.linalg.norm(normal)


@pytest.fixture
def cityjson():
    """cjio's cityjson module. Importing cjio patches the json module for the whole process
    (6-decimal floats, which broke other tests' JSON round trips): undone at once."""
    import json.encoder

    c_encoder = json.encoder.c_make_encoder
    from cjio import cityjson as module

    json.encoder.c_make_encoder = c_encoder  # reading does not need cjio's float format
    if hasattr(json.encoder, "float"):
        del json.encoder.float
    return module


def test_cityjson_lod3(tmp_path, elements_csv, cityjson):
    openings = [replace(o, protrusion_m=0.4) if o.cls == "window" else o for o in read_openings(elements_csv, GRID, (WIDTH, HEIGHT))]
    frame = true_frame()
    data = facade_cityjson(frame, openings, "test_facade")
    write_cityjson(tmp_path / "facade.city.json", data)
    with open(tmp_path / "facade.city.json") as handle:
        model = cityjson.reader(handle)
    assert model.get_version() == "2.0" and model.get_epsg() == 2100
    assert data["metadata"]["referenceSystem"] == "https://www.opengis.net/def/crs/EPSG/0/2100"
    building = model.j["CityObjects"]["test_facade"]
    assert building["type"] == "Building"
    (geometry,) = building["geometry"]
    assert geometry["type"] == "MultiSurface" and geometry["lod"] == "3"
    scale, translate = np.array(model.j["transform"]["scale"]), np.array(model.j["transform"]["translate"])
    vertices = np.array(model.j["vertices"]) * scale + translate
    assert len(np.unique(model.j["vertices"], axis=0)) == len(vertices)
    surfaces, values = geometry["semantics"]["surfaces"], geometry["semantics"]["values"]
    types = [surfaces[v]["type"] for v in values]
    boundaries = geometry["boundaries"]
    assert len(boundaries) == len(values)
    assert types[0] == "WallSurface" and sorted(set(types)) == ["Door", "WallSurface", "Window"]
    assert types.count("WallSurface") == 1 + 4  # the wall and the window's reveals (the door is not recessed)
    assert all(surfaces[i]["parent"] == 0 for i in surfaces[0]["children"])
    wall = [vertices[ring] for ring in boundaries[0]]
    assert len(wall) == 3  # outer ring + two holes
    corners = frame.to_campaign(rectangle_ring(0, 0, WIDTH, HEIGHT))
    assert np.abs(wall[0] - corners).max() <= 0.0005 + 1e-9
    assert newell(wall[0]) @ frame.normal > 0.999 and all(newell(hole) @ frame.normal < -0.999 for hole in wall[1:])
    window = vertices[boundaries[types.index("Window")][0]]
    assert newell(window) @ frame.normal > 0.999 and np.allclose(frame.to_frame(window)[:, 2], -0.4, atol=0.001)
    door = vertices[boundaries[types.index("Door")][0]]
    assert np.allclose(frame.to_frame(door)[:, 2], 0.0, atol=0.001)
    centre = frame.to_frame(window).mean(axis=0)
    for k in range(len(types)):
        if k > 0 and types[k] == "WallSurface":  # a reveal faces into the opening
            reveal = vertices[boundaries[k][0]]
            towards = centre - frame.to_frame(reveal).mean(axis=0)
            assert newell(reveal) @ frame.axes.T @ towards > 0
    bbox = model.get_bbox()
    assert np.allclose(bbox[:3], np.minimum(corners.min(axis=0), window.min(axis=0)), atol=0.001)


def test_cityjson_official_validator(tmp_path, elements_csv, cityjson):
    pytest.importorskip("cjvalpy")  # cjio's validate (the official cjval schemas) needs it; it is not among our pins yet

    path = tmp_path / "facade.city.json"
    write_cityjson(path, facade_cityjson(true_frame(), read_openings(elements_csv, GRID, (WIDTH, HEIGHT)), "test_facade"))
    with open(path) as handle:
        report = str(cityjson.reader(handle).validate())
    assert "invalid" not in report.lower() and "error" not in report.lower(), report


def test_reading_with_cjio_leaves_json_alone(cityjson):
    assert json.dumps([1.0677339912345]) == "[1.0677339912345]"


# ---------------------------------------------------------------- surveyed outlines


def outline_survey(sigma: float = 0.002, seed: int = 3) -> pd.DataFrame:
    """Outline points every 10 cm around the true window and arched door (walked in order, as a surveyor would), wall points."""
    rng = np.random.default_rng(seed)
    rows = []
    for ring in TRUE_RINGS.values():
        closed = np.vstack([ring, ring[:1]])
        for a, b in zip(closed[:-1], closed[1:]):
            n = max(1, int(np.ceil(np.linalg.norm(b - a) / 0.1)))
            rows += [(*(a + (b - a) * k / n), 0.0, "opening") for k in range(n)]
    rows += [(s, t, 0.0, "wall") for s in (0.5, 1.5, 3.5) for t in (0.5, 2.7)]
    stn = np.array([r[:3] for r in rows]) + rng.normal(0, sigma, (len(rows), 3))
    return survey_frame(campaign(*stn.T), [r[3] for r in rows], "S")


@pytest.fixture
def door_seen_as_window(elements_csv):
    """The model's openings with the door labelled a window, as the demo's network labels the side view's arched door."""
    return [replace(o, cls="window", name="window_2") if o.cls == "door" else o for o in read_openings(elements_csv, GRID, (WIDTH, HEIGHT))]


def test_fit_outline_finds_lines_and_arcs():
    rng = np.random.default_rng(0)
    ring, arc, rms = fit_outline(_dense(rectangle_ring(*WINDOW), rng))
    assert arc is None and rms < 0.005 and np.allclose(ring, rectangle_ring(*WINDOW), atol=0.003)
    ring, arc, rms = fit_outline(_dense(TRUE_RINGS["door"], rng))
    assert arc is not None and rms < 0.005
    assert arc.radius == pytest.approx(0.5, abs=0.005) and np.allclose(arc.centre, (3.1, 1.9), atol=0.005)
    assert arc.start_deg == pytest.approx(0.0, abs=5.0) and arc.end_deg == pytest.approx(180.0, abs=5.0)
    # a segmental arch: a 1.5 m radius circle whose centre lies 1.2 m below the springing of a 1.8 m wide opening
    angles = np.linspace(np.arccos(0.6), np.pi - np.arccos(0.6), 40)
    head = np.column_stack([1.5 * np.cos(angles), 1.5 * np.sin(angles)])  # springings at (+-0.9, 1.2)
    segmental = np.vstack([[[-0.9, -1.0], [0.9, -1.0]], head])
    ring, arc, _ = fit_outline(_dense(segmental, rng))
    assert arc.radius == pytest.approx(1.5, abs=0.01) and np.allclose(arc.centre, (0.0, 0.0), atol=0.01)
    assert arc.start_deg == pytest.approx(np.degrees(np.arccos(0.6)), abs=0.5)
    with pytest.raises(ValueError, match="n >= 4"):
        fit_outline(np.zeros((3, 2)))


def _dense(ring: np.ndarray, rng, step: float = 0.1, sigma: float = 0.002) -> np.ndarray:
    closed = np.vstack([ring, ring[:1]])
    points = []
    for a, b in zip(closed[:-1], closed[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        points += [a + (b - a) * k / n for k in range(n)]
    return np.array(points) + rng.normal(0, sigma, (len(points), 2))


def test_dxf_draws_the_surveyed_outline_with_a_true_arc_and_the_door_as_a_door(tmp_path, door_seen_as_window):
    survey = outline_survey()
    openings = survey_outlines(door_seen_as_window, true_frame(), survey)
    assert sorted((o.name, o.cls, o.source) for o in openings) == [("door_2", "door", "survey"), ("window_1", "window", "survey")]
    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), openings, survey, "test_facade")
    doc, auditor = recover.readfile(tmp_path / "elevation.dxf")
    assert not auditor.has_errors
    msp = doc.modelspace()
    (arc,) = msp.query("ARC")
    assert arc.dxf.layer == "DOOR"
    assert arc.dxf.radius == pytest.approx(0.5, abs=0.005) and np.allclose(np.array(arc.dxf.center)[:2], (3.1, 1.9), atol=0.005)
    # a jamb a millimetre inside a semicircle springs from it 3 degrees up: the springings are loose, the shape is not
    assert arc.dxf.start_angle == pytest.approx(0.0, abs=5.0) and arc.dxf.end_angle == pytest.approx(180.0, abs=5.0)
    (jambs,) = msp.query('LWPOLYLINE[layer=="DOOR"]')
    assert not jambs.closed and not jambs.has_arc
    ends = np.array([p[:2] for p in jambs.get_points()])
    assert np.allclose(
        ends[[0, -1]], [(arc.end_point.x, arc.end_point.y), (arc.start_point.x, arc.start_point.y)], atol=1e-6
    )  # the jambs meet the arc
    assert np.allclose(ends[1:3], [[DOOR[0], DOOR[1]], [DOOR[2], DOOR[1]]], atol=0.005)
    assert [e.dxf.text for e in msp.query('TEXT[layer=="DOOR"]')] == ["door_2"]
    (window,) = msp.query('LWPOLYLINE[layer=="WINDOW"]')
    assert window.closed and np.allclose([p[:2] for p in window.get_points()], rectangle_ring(*WINDOW), atol=0.005)


def test_without_a_survey_the_model_is_drawn_and_the_foot_decides_the_door(tmp_path, door_seen_as_window):
    openings = survey_outlines(door_seen_as_window, true_frame(), None)
    assert sorted((o.name, o.cls, o.source) for o in openings) == [("door_2", "door", "model"), ("window_1", "window", "model")]
    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), openings, None, "test_facade")
    (arc,) = ezdxf.readfile(tmp_path / "elevation.dxf").modelspace().query('ARC[layer=="DOOR"]')
    assert arc.dxf.radius == pytest.approx(0.5, abs=0.02)  # the model's round arch, as fitted to the label blob
    with pytest.raises(ValueError, match="door_sill_m"):
        survey_outlines(door_seen_as_window, true_frame(), None, door_sill_m=-1)
    high = outline_survey().query("code == 'wall'").iloc[[1, 3, 5]]  # the wall surveyed only 2.7 m up: where the ground is, is not known
    assert [o.cls for o in survey_outlines(door_seen_as_window, true_frame(), high)] == ["window", "window"]


def cityjson_validator():
    """A jsonschema validator of the official CityJSON 2.0.2 schemas (tests/data/cityjson-2.0.2, CC0)."""
    import jsonschema
    from referencing import Registry, Resource

    folder = Path(__file__).parent / "data" / "cityjson-2.0.2"
    resources = [Resource.from_contents(json.loads(p.read_text())) for p in sorted(folder.glob("*.schema.json"))]
    registry = Registry().with_resources((r.id(), r) for r in resources)
    root = json.loads((folder / "cityjson.schema.json").read_text())
    return jsonschema.Draft7Validator(root, registry=registry)


def test_cityjson_of_the_surveyed_outlines_passes_the_official_schema(door_seen_as_window):
    openings = survey_outlines(door_seen_as_window, true_frame(), outline_survey())
    data = json.loads(json.dumps(facade_cityjson(true_frame(), openings, "test_facade")))
    errors = [f"{list(e.path)}: {e.message}" for e in cityjson_validator().iter_errors(data)]
    assert not errors, errors[:5]
    geometry = data["CityObjects"]["test_facade"]["geometry"][0]
    surfaces = geometry["semantics"]["surfaces"]
    assert sorted(surfaces[v]["type"] for v in geometry["semantics"]["values"]) == ["Door", "WallSurface", "Window"]
    broken = json.loads(json.dumps(data))
    broken["CityObjects"]["test_facade"]["geometry"][0]["lod"] = 3  # the schema wants a string: the validator is awake
    assert any(True for _ in cityjson_validator().iter_errors(broken))


def test_dxf_preview_shows_the_drawing(tmp_path, door_seen_as_window):
    survey = outline_survey()
    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), survey_outlines(door_seen_as_window, true_frame(), survey), survey, "f")
    write_dxf_preview(tmp_path / "elevation.dxf", tmp_path / "preview.png", dpi=100)
    picture = np.array(Image.open(tmp_path / "preview.png").convert("RGB")).astype(int)
    assert max(picture.shape[:2]) == 1200 and (picture == 255).all(axis=2).mean() > 0.5  # the longer side 12 in at 100 dpi, on white
    door_green = np.array(ETRIMS.colors[ETRIMS.index("door")], dtype=int)  # the DOOR layer's colour
    assert (np.abs(picture - door_green).max(axis=2) < 40).sum() > 50
    rows, columns = np.nonzero((picture < 250).any(axis=2))  # the drawing fills its frame, with a margin
    longer = max(np.ptp(rows) / picture.shape[0], np.ptp(columns) / picture.shape[1])
    assert 0.8 < longer < 0.98 and rows.min() > 0 and columns.min() > 0
    (tmp_path / "broken.dxf").write_text("not a drawing")
    with pytest.raises(InputError, match="broken.dxf.*not a readable DXF"):
        write_dxf_preview(tmp_path / "broken.dxf", tmp_path / "broken.png")


# ---------------------------------------------------------------- accuracy against the truth (benchmarks)


def test_dxf_opening_rings_join_the_arched_head_and_match_the_truth(tmp_path, elements_csv):
    from facade3d.heritage.accuracy import dxf_opening_rings, outline_errors

    write_elevation_dxf(tmp_path / "elevation.dxf", true_frame(), read_openings(elements_csv, GRID, (WIDTH, HEIGHT)), None, "f", scale=50)
    drawn = dxf_opening_rings(tmp_path / "elevation.dxf")
    assert sorted(cls for cls, _ in drawn) == ["door", "window"]
    truth = [("w1", "window", TRUE_RINGS["window"]), ("d1", "door", TRUE_RINGS["door"])]
    rows = {row["true_opening"]: row for row in outline_errors(drawn, truth)}
    assert set(rows) == {"w1", "d1"} and rows["d1"]["class"] == "door"
    assert all(0 < row["mean_boundary_distance_m"] <= 0.02 for row in rows.values())


def test_true_opening_rings_on_the_frame():
    from facade3d.heritage.accuracy import true_opening_rings

    frame = true_frame()
    origin = LocalOrigin.around(frame.origin[None])
    local = origin.to_local(frame.origin[None])[0]
    scene = {
        "local_origin": dict(zip("ENH", origin.offset)),
        "walls": {
            "front": {
                "origin_local": local.tolist(),
                "axis": S_AXIS.tolist(),
                "openings": [
                    {"name": "w1", "kind": "window", "s0": 1.0, "t0": 1.0, "width": 1.0, "height": 1.2, "arch": False},
                    {"name": "d1", "kind": "door", "s0": 2.6, "t0": 0.0, "width": 1.0, "height": 2.4, "arch": True},
                ],
            }
        },
    }
    rings = true_opening_rings(scene, "front", frame)
    assert [(n, k) for n, k, _ in rings] == [("w1", "window"), ("d1", "door")]
    assert np.allclose(rings[0][2], rectangle_ring(*WINDOW), atol=1e-6)
    assert np.allclose(rings[1][2], TRUE_RINGS["door"], atol=1e-6)


def test_control_point_scale_finds_the_marks_at_their_survey():
    from facade3d.heritage.accuracy import control_point_scale

    frame, origin, vertices, faces, uv, texture = textured_facade()
    wall_points = DOTS[:4]  # on the wall, not in the recess
    texture_px = np.column_stack([wall_points[:, 0] * 100 - 0.5, (HEIGHT - wall_points[:, 1]) * 100 - 0.5])
    result = control_point_scale(
        vertices, faces, uv, texture, origin, frame, 0.01, texture_px, campaign(wall_points[:, 0], wall_points[:, 1])
    )
    assert result["marks"] == result["found"] == 4
    assert abs(result["scale"] - 1) < 0.002 and result["max_ratio_off"] < 0.005 and result["max_error_m"] < 0.005
