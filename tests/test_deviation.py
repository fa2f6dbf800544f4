"""Deviation reports: exact distances and the sign convention, statistics, the baseline surface,
the PLY/CSV/PNG writers, and the campaign summary."""

import json

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from facade3d.crs import LocalOrigin
from facade3d.deviation.distances import (
    DEGENERATE_AREA_M2,
    LEVEL_M,
    TIE_M,
    _faces_within,
    baseline_vertices,
    closest_points_on_triangles,
    distance_to_survey,
    facade_survey_mask,
    signed_distance_to_mesh,
)
from facade3d.deviation.evaluation import DeviationSettings, Evaluation, evaluate_facade
from facade3d.deviation.figures import HistogramRow, deviation_grid, scale_colours, write_histogram_png, write_map_png
from facade3d.deviation.files import write_deviation_csv, write_deviation_ply, write_facade_outputs
from facade3d.deviation.stats import deviation_stats
from facade3d.deviation.summary import campaign_summary, comparison_markdown, comparison_table, summary_markdown
from facade3d.errors import InputError
from facade3d.exchange import read_ply, write_csv_columns
from facade3d.survey import read_survey

# Campaign coordinates in the national grid: the origin must be taken off in float64.
ORIGIN = LocalOrigin((502000.0, 3931000.0, 10.0))
OFFSET = np.array(ORIGIN.offset)


def grid_points(step, nx, ny, z=0.0):
    x, y = np.meshgrid(np.arange(nx) * step, np.arange(ny) * step)
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def survey_table(local_points, code="wall"):
    points = np.asarray(local_points) + OFFSET
    return pd.DataFrame(
        {"id": [f"P{i}" for i in range(len(points))], "E": points[:, 0], "N": points[:, 1], "H": points[:, 2], "code": code}
    )


def test_plane_at_a_known_offset_from_the_survey_points():
    survey = grid_points(1.0, 5, 4) + OFFSET
    above = grid_points(1.0, 5, 4, z=0.3)
    assert np.allclose(distance_to_survey(above, survey, ORIGIN), 0.3, atol=1e-9)
    between = np.array([[0.5, 0.0, 0.3], [1.5, 1.5, -0.2]])
    assert np.allclose(distance_to_survey(between, survey, ORIGIN), [np.hypot(0.5, 0.3), np.sqrt(0.5 + 0.04)], atol=1e-9)
    with pytest.raises(ValueError, match="no survey points"):
        distance_to_survey(above, np.zeros((0, 3)), ORIGIN)


UNIT_TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # counter-clockwise from +z: normal +z


def test_signed_distance_to_a_unit_triangle_and_its_sign():
    points = np.array(
        [
            [0.2, 0.2, 0.5],  # above the face: in front
            [0.2, 0.3, -0.3],  # below the face: behind
            [1.0, 1.0, 0.2],  # the hypotenuse's edge region, closest (0.5, 0.5, 0)
            [-1.0, -1.0, 0.5],  # the vertex region of (0, 0, 0)
            [-1.0, -2.0, -1.0],  # the same vertex, from behind
            [-1.0, -1.0, 0.0],  # level with the face beyond its vertex: counts as in front
        ]
    )
    expected = np.array([0.5, -0.3, np.sqrt(0.54), 1.5, -np.sqrt(6.0), np.sqrt(2.0)])
    signed = signed_distance_to_mesh(points, UNIT_TRIANGLE + OFFSET, [[0, 1, 2]], ORIGIN)
    assert np.allclose(signed, expected, atol=1e-9)
    flipped = signed_distance_to_mesh(points, UNIT_TRIANGLE + OFFSET, [[0, 2, 1]], ORIGIN)
    assert np.allclose(flipped[:5], -expected[:5], atol=1e-9) and flipped[5] == pytest.approx(np.sqrt(2.0))
    # A degenerate face is left out rather than giving a sign without a normal.
    extra = np.vstack([UNIT_TRIANGLE, [[5.0, 5.0, 5.0]]]) + OFFSET
    assert np.allclose(signed_distance_to_mesh(points, extra, [[0, 1, 2], [3, 3, 3]], ORIGIN), expected, atol=1e-9)
    with pytest.raises(ValueError, match="indices"):
        signed_distance_to_mesh(points, UNIT_TRIANGLE + OFFSET, [[0, 1, 3]], ORIGIN)


def test_edge_ties_and_thin_faces():
    # A wall (x = 0, normal -x, outside at x < 0) meeting a roof (z = 3, normal +z) at a convex edge.
    wall = np.array([[0.0, 0, 0], [0, 0, 3], [0, 5, 3], [0, 5, 0]])
    roof = np.array([[0.0, 0, 3], [4, 0, 3], [4, 5, 3], [0, 5, 3]])
    mesh = np.vstack([wall, roof]) + OFFSET
    faces = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    # Above the edge and a hair behind the wall's plane (a float32 model): the roof decides.
    above = np.array([[1e-7, 2.0, 3.4], [-0.3, 2.0, 3.4], [0.2, 2.0, 2.0]])
    got = signed_distance_to_mesh(above, mesh, faces, ORIGIN)
    assert np.allclose(got, [0.4, 0.5, -0.2], atol=1e-9)
    # A 7 m x 1 cm sliver (an arch's fan triangle): open3d's float32 closest points above it are
    # centimetres off.
    sliver = np.array([[0.0, 0, 0], [7.0, 0.0, 0], [7.0, 0.01, 0]]) + OFFSET
    rng = np.random.default_rng(3)
    x = rng.uniform(0.5, 6.5, 200)
    above = np.column_stack([x, x * 0.01 / 7 * rng.uniform(0.05, 0.95, 200), rng.uniform(0.001, 0.01, 200)])
    beside = np.column_stack([x, -rng.uniform(0.001, 0.02, 200), -rng.uniform(0.001, 0.01, 200)])
    got = signed_distance_to_mesh(np.vstack([above, beside]), sliver, [[0, 1, 2]], ORIGIN)
    assert np.allclose(got, np.concatenate([above[:, 2], -np.hypot(beside[:, 1], beside[:, 2])]), atol=1e-9)


def test_sign_on_the_synthetic_mesh_is_positive_outside(small_campaign):
    outdir, _ = small_campaign
    scene = json.loads((outdir / "historic" / "scene.json").read_text())
    origin = LocalOrigin(tuple(scene["local_origin"][k] for k in "ENH"))
    truth = read_ply(outdir / "historic" / "mesh_true.ply")
    wall = scene["walls"]["front"]
    base, axis, normal = (np.array(wall[k]) for k in ("origin_local", "axis", "normal"))
    s, t = np.meshgrid([0.8, 5.0, 9.0, 13.0], [0.6, 4.0, 8.2])  # wall, away from the openings
    on_wall = base + s.reshape(-1, 1) * axis + t.reshape(-1, 1) * np.array([0, 0, 1.0])
    for d in (0.1, -0.1, 0.0):
        got = signed_distance_to_mesh(on_wall + d * normal, truth.vertices, truth.triangles, origin)
        assert np.allclose(got, d, atol=1e-9)
    window = scene["walls"]["front"]["openings"][0]  # a recessed window: its back face lies at -depth
    centre = base + (window["s0"] + window["width"] / 2) * axis + (window["t0"] + window["height"] / 2) * np.array([0, 0, 1.0])
    got = signed_distance_to_mesh(centre[None, :], truth.vertices, truth.triangles, origin)
    assert got[0] == pytest.approx(window["depth"], abs=1e-9)  # in front of the window's back face


def test_statistics_of_known_arrays():
    stats = deviation_stats(np.array([3.0, -4.0, np.nan]), signed=True)
    assert stats == pytest.approx(
        {"count": 2, "mean_m": 3.5, "rms_m": np.sqrt(12.5), "median_m": 3.5, "p95_m": 3.95, "max_m": 4.0, "signed_mean_m": -0.5}
    )
    assert "signed_mean_m" not in deviation_stats([1.0])
    empty = deviation_stats([], signed=True)
    assert empty["count"] == 0 and all(v is None for k, v in empty.items() if k != "count")


def test_survey_selection_keeps_the_facade_points():
    model = grid_points(0.1, 50, 40)  # a 4.9 x 3.9 m wall at z = 0
    facade = grid_points(1.0, 5, 4, z=0.05)
    corner_wall = np.column_stack([np.full(3, 4.9), np.full(3, 1.0), [-0.5, -2.0, -3.0]])  # the next wall
    far = np.array([[20.0, 1.0, 0.0], [2.0, 2.0, 1.5]])
    survey = np.vstack([facade, corner_wall, far]) + OFFSET
    mask = facade_survey_mask(model, survey, ORIGIN, plane_distance_m=1.0, margin_m=0.5)
    assert mask.tolist() == [True] * len(facade) + [True, False, False] + [False, False]


def test_baseline_on_a_planar_survey_lies_on_it():
    rng = np.random.default_rng(0)
    model = grid_points(0.25, 25, 17)  # 6 x 4 m, the model's plane z = 0
    model[:, 2] += 0.03 * np.sin(model[:, 0]) + rng.normal(0, 0.01, len(model))  # a bumpy model
    tilted = grid_points(0.5, 9, 7)  # the survey covers only [0, 4] x [0, 3]
    tilted[:, 2] = 0.4 + 0.05 * tilted[:, 0] - 0.02 * tilted[:, 1]
    baseline = baseline_vertices(model, tilted + OFFSET, ORIGIN)
    from facade3d.plane import fit_plane

    centre, axes = fit_plane(model)
    assert np.allclose((baseline - centre) @ axes[:2].T, (model - centre) @ axes[:2].T)  # the grid is kept
    plane = lambda p: (p[:, 2] - (0.4 + 0.05 * p[:, 0] - 0.02 * p[:, 1])) / np.sqrt(1 + 0.05**2 + 0.02**2)
    inside = (model[:, 0] < 3.9) & (model[:, 1] < 2.9)  # inside the hull also on the model's (tilted) plane
    assert np.abs(plane(baseline[inside])).max() < 1e-9
    flat = grid_points(0.25, 25, 17, z=0.05)  # outside the hull: the nearest survey point's offset
    baseline = baseline_vertices(flat, grid_points(0.5, 9, 7, z=0.4) + OFFSET, ORIGIN)
    assert (~inside).sum() > 100 and np.allclose(baseline[:, 2], 0.4, atol=1e-9)
    with pytest.raises(ValueError, match="one line"):
        baseline_vertices(model, np.column_stack([np.arange(4.0), np.zeros(4), np.zeros(4)]) + OFFSET, ORIGIN)
    with pytest.raises(ValueError, match="needs 3"):
        baseline_vertices(model, tilted[:2] + OFFSET, ORIGIN)


def planar_case(settings=DeviationSettings()):
    """A 6 x 4 m wall model 2 cm in front of a surveyed plane z = 0 (true mesh: two triangles)."""
    model = grid_points(0.25, 25, 17, z=0.02)
    uv = np.column_stack([np.arange(len(model)) % 25, np.arange(len(model)) // 25])
    survey = survey_table(grid_points(0.5, 13, 9))
    truth = (np.array([[-1.0, -1, 0], [7, -1, 0], [7, 5, 0], [-1, 5, 0]]) + OFFSET, np.array([[0, 1, 2], [0, 2, 3]]))
    return evaluate_facade(model, ORIGIN, survey, settings, truth=truth, uv=uv, crs="EPSG:2100"), model


def test_evaluate_facade_records_model_and_baseline():
    deviation, model = planar_case()
    record = deviation.record
    assert record["survey"]["used"] == 13 * 9 and record["vertices"] == len(model)
    assert record["model"]["to_truth"]["signed_mean_m"] == pytest.approx(0.02, abs=1e-6)
    assert record["model"]["to_truth"]["max_m"] == pytest.approx(0.02, abs=1e-6)
    assert record["baseline"]["to_truth"]["max_m"] < 1e-6  # the survey-only surface is the surveyed plane
    on_survey = deviation.baseline.to_survey[(model[:, 0] % 0.5 == 0) & (model[:, 1] % 0.5 == 0)]
    assert on_survey.max() < 1e-9
    assert record["colour_scale"]["max_m"] == pytest.approx(np.percentile(deviation.model.to_survey, 95))
    assert record["colour_scale"]["source"] == "95th percentile"
    fixed, _ = planar_case(DeviationSettings(scale_max_m=0.1, baseline=False, survey_codes=("wall",)))
    assert fixed.baseline is None and fixed.scale_max_m == 0.1 and fixed.record["colour_scale"]["source"] == "setting scale_max_m"
    with pytest.raises(ValueError, match="no survey point with code gcp"):
        planar_case(DeviationSettings(survey_codes=("gcp",)))
    with pytest.raises(ValueError, match="colour_by"):
        DeviationSettings(colour_by="height")
    json.dumps(record)  # ready for deviation.json


def test_colour_scale_runs_blue_green_yellow_red():
    colours = scale_colours([0.0, 0.1 / 3, 0.2 / 3, 0.1, -0.1, 5.0], 0.1)
    assert colours.tolist() == [[0, 0, 255], [0, 255, 0], [255, 255, 0], [255, 0, 0], [255, 0, 0], [255, 0, 0]]


def test_closest_points_on_triangles_are_trimeshs():
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(11)
    triangles = rng.normal(0, 1, (5000, 3, 3))
    triangles[:1000, 2] = (
        triangles[:1000, 0] + rng.normal(0, 1e-3, (1000, 3)) + 7.0 * (triangles[:1000, 1] - triangles[:1000, 0])
    )  # slivers
    points = rng.normal(0, 2, (5000, 3))
    points[1000:2000] = triangles[1000:2000].mean(axis=1)  # on the face
    ours = closest_points_on_triangles(triangles, points)
    assert np.abs(ours - trimesh.triangles.closest_point(triangles, points)).max() < 1e-9
    with pytest.raises(ValueError, match="triangles must be"):
        closest_points_on_triangles(triangles, points[:10])


def test_ply_round_trip_with_plyfile_and_open3d(tmp_path):
    import open3d as o3d
    from plyfile import PlyData

    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    evaluation = Evaluation(vertices, np.array([0.0, 0.05, 0.1, 0.2]), np.array([0.0, -0.1, 0.05, 0.1]))
    path = tmp_path / "deviation.ply"
    write_deviation_ply(
        path, evaluation, ORIGIN, 0.1, triangles=[[0, 1, 2], [1, 3, 2]], uv=[[0, 0], [1, 0], [0, 1], [1, 1]], comments=["crs EPSG:2100"]
    )
    data = PlyData.read(str(path))
    assert data.header.startswith("ply\nformat binary_little_endian")
    vertex = data["vertex"].data
    assert vertex.dtype["scalar_distance_to_survey_m"] == np.float32 and vertex["scalar_u"].tolist() == [0, 1, 0, 1]
    assert np.allclose(vertex["scalar_distance_to_survey_m"], evaluation.to_survey)
    assert np.allclose(vertex["scalar_signed_distance_to_truth_m"], evaluation.to_truth)
    rgb = np.column_stack([vertex["red"], vertex["green"], vertex["blue"]])
    assert rgb[0].tolist() == [0, 0, 255] and rgb[2].tolist() == [255, 0, 0] and rgb[3].tolist() == [255, 0, 0]
    back = read_ply(path)
    assert back.origin == ORIGIN and back.crs == "EPSG:2100" and back.triangles.tolist() == [[0, 1, 2], [1, 3, 2]]
    cloud = o3d.t.io.read_point_cloud(str(path))
    assert np.allclose(cloud.point["scalar_distance_to_survey_m"].numpy().ravel(), evaluation.to_survey)
    mesh = o3d.io.read_triangle_mesh(str(path))
    assert len(mesh.triangles) == 2 and np.allclose(np.asarray(mesh.vertex_colors)[0], [0, 0, 1])
    with pytest.raises(ValueError, match="no signed_distance_to_truth_m"):
        write_deviation_ply(path, Evaluation(vertices, evaluation.to_survey, None), ORIGIN, 0.1, colour_by="to_truth")


def test_csv_columns(tmp_path):
    evaluation = Evaluation(np.array([[1.0, 2.0, 3.0]]), np.array([0.25]), None)
    write_deviation_csv(tmp_path / "a.csv", evaluation)
    assert list(pd.read_csv(tmp_path / "a.csv").columns) == ["x", "y", "z", "distance_to_survey_m"]
    evaluation = Evaluation(np.array([[1.0, 2.0, 3.0]]), np.array([0.25]), np.array([-0.125]))
    write_deviation_csv(tmp_path / "b.csv", evaluation, uv=[[4, 5]])
    table = pd.read_csv(tmp_path / "b.csv")
    assert table.iloc[0].tolist() == [1.0, 2.0, 3.0, 4, 5, 0.25, -0.125]


def test_csv_columns_are_what_pandas_writes(tmp_path):
    rng = np.random.default_rng(3)
    columns = {"x": rng.normal(0, 50, 300), "u": rng.integers(-5, 500, 300), "tiny": rng.normal(0, 1e-7, 300), "d": rng.normal(0, 1, 300)}
    columns["x"][[4, 9]] = np.nan
    columns["d"][[9, 20]] = np.nan
    columns["x"][5], columns["tiny"][6], columns["d"][7] = -0.0, np.inf, -np.inf
    write_csv_columns(tmp_path / "ours.csv", columns)
    pd.DataFrame(columns).to_csv(tmp_path / "pandas.csv", index=False, float_format="%.6f", lineterminator="\n")
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()
    write_csv_columns(tmp_path / "empty.csv", {"x": np.array([]), "u": np.array([], dtype=int)})
    assert (tmp_path / "empty.csv").read_text() == "x,u\n"
    with pytest.raises(ValueError, match="different lengths"):
        write_csv_columns(tmp_path / "bad.csv", {"x": np.zeros(2), "y": np.zeros(3)})
    with pytest.raises(ValueError, match="integer and float"):
        write_csv_columns(tmp_path / "bad.csv", {"flag": np.array([True, False])})
    assert not (tmp_path / "bad.csv").exists()


def test_grid_map_and_histogram_pngs(tmp_path):
    values = np.array([0.0, 0.1, 0.3, 0.5])
    grid = deviation_grid(values, [[0, 0], [0, 0], [3, 2], [1, 1]], shape=(3, 4))
    assert grid[0, 0] == pytest.approx(0.05) and grid[2, 3] == 0.3 and grid[1, 1] == 0.5 and np.isnan(grid).sum() == 9
    with pytest.raises(ValueError, match="inside the 4x3 grid"):
        deviation_grid(values, [[0, 0], [4, 0], [0, 0], [0, 0]], shape=(3, 4))
    half = np.zeros((40, 60))
    half[:, 30:] = 1.0
    write_map_png(tmp_path / "map.png", {"model": half, "baseline": half}, 0.5, "deviation (m)", extent_m=(6.0, 4.0))
    image = np.array(Image.open(tmp_path / "map.png").convert("RGB"))
    assert image.shape == (480, 1200, 3)
    pixels = {tuple(p) for p in image.reshape(-1, 3)}
    assert (0, 0, 255) in pixels and (255, 0, 0) in pixels  # 0 blue, beyond the maximum red
    rows = [
        HistogramRow("distance (m)", {"model": values, "baseline": values / 2}),
        HistogramRow("signed (m)", {"model": -values}, signed=True),
    ]
    write_histogram_png(tmp_path / "hist.png", rows, 0.5, bins=10, title="t", panel_px=(300, 200))
    with Image.open(tmp_path / "hist.png") as hist:
        assert hist.size == (600, 400) and len(set(np.array(hist.convert("L")).ravel())) > 10


def test_facade_outputs_and_atomic_writes(tmp_path, monkeypatch):
    from pathlib import Path

    from matplotlib.figure import Figure
    from plyfile import PlyData

    deviation, model = planar_case()
    paths = {k: tmp_path / f"deviation{k}" for k in (".csv", ".ply", "_hist.png", "_map.png")}
    write_facade_outputs(deviation, *paths.values(), facade="f", extent_m=(6.0, 4.0), grid_shape=(17, 25))
    assert all(p.stat().st_size > 0 for p in paths.values())
    assert len(pd.read_csv(paths[".csv"])) == len(model) and "comment facade f" in PlyData.read(str(paths[".ply"])).header
    with Image.open(paths["_hist.png"]) as hist, Image.open(paths["_map.png"]) as picture:
        assert hist.size == (1200, 800) and picture.size == (1800, 480)

    def broken(self, target, *args, **kwargs):
        with open(target, "wb") as handle:
            handle.write(b"\x89PNG half")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(OSError, match="disk full"):
        write_map_png(tmp_path / "new_map.png", {"m": np.zeros((4, 4))}, 0.1, "d")
    monkeypatch.setattr(Path, "write_bytes", lambda self, data: broken(None, self))
    with pytest.raises(OSError, match="disk full"):
        write_deviation_ply(tmp_path / "new.ply", deviation.model, ORIGIN, 0.1)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths.values())


def test_read_ply_names_the_bad_file(tmp_path):
    (tmp_path / "bad.ply").write_text("not a ply\n")
    with pytest.raises(InputError, match="bad.ply: not a readable PLY"):
        read_ply(tmp_path / "bad.ply")
    with pytest.raises(InputError, match="missing.ply: file not found"):
        read_ply(tmp_path / "missing.ply")


def test_campaign_summary_and_tables():
    first, _ = planar_case()
    second, _ = planar_case(DeviationSettings(baseline=False))
    registrations = {
        "a": {"converged": True, "refinement": {"reason": "ok"}, "check_accuracy": {"rms_3d_m": 0.01}},
        "b": {"converged": False, "refinement": {"reason": "max_iterations"}, "check_accuracy": {}},
    }
    summary = campaign_summary({"b": second.record, "a": first.record}, registrations)
    assert list(summary["facades"]) == ["a", "b"] and summary["not_converged"] == ["b"] and not summary["all_converged"]
    assert summary["facades"]["a"]["registration"]["check_rms_3d_m"] == 0.01 and summary["facades"]["b"]["baseline"] is None
    json.dumps(summary)
    text = summary_markdown(summary)
    assert "| a " in text and "**no**" in text and "did not converge for: b (max_iterations)" in text
    assert list(summary)[:2] == ["all_converged", "not_converged"] and text.index("did not converge") < text.index("| a ")  # said first
    with pytest.raises(ValueError, match="no registration record for facade b"):
        campaign_summary({"b": second.record}, {})
    stats = {
        "oracle": {"a": {"mean_m": 0.01, "rms_m": 0.02}, "b": {"mean_m": 0.03, "rms_m": 0.04}},
        "network": {"a": {"mean_m": 0.5, "rms_m": 0.6}},
    }
    table = comparison_table(stats, ("mean_m", "rms_m"))
    assert list(table.columns) == ["oracle mean_m", "oracle rms_m", "network mean_m", "network rms_m"]
    assert table.loc["a", "network rms_m"] == 0.6 and table.loc["b"].isna().tolist() == [False, False, True, True]
    markdown = comparison_markdown(stats, ("rms_m",))
    assert "| b        |          0.040 |               — |" in markdown
    with pytest.raises(ValueError, match="unknown statistic"):
        comparison_table(stats, ("mode",))


def test_on_the_synthetic_survey(small_campaign):
    """The true wall sampled on a grid, measured against the campaign's survey and true mesh."""
    outdir, _ = small_campaign
    scene = json.loads((outdir / "historic" / "scene.json").read_text())
    origin = LocalOrigin(tuple(scene["local_origin"][k] for k in "ENH"))
    wall = scene["walls"]["front"]
    base, axis, normal = (np.array(wall[k]) for k in ("origin_local", "axis", "normal"))
    s, t = np.meshgrid(np.linspace(0.05, wall["width_m"] - 0.05, 64), np.linspace(0.05, wall["height_m"] - 0.05, 48))
    model = base + s.reshape(-1, 1) * axis + t.reshape(-1, 1) * np.array([0, 0, 1.0]) + 0.01 * normal
    truth = read_ply(outdir / "historic" / "mesh_true.ply")
    deviation = evaluate_facade(model, origin, read_survey(outdir / "historic" / "survey.csv"), truth=(truth.vertices, truth.triangles))
    record = deviation.record
    assert set(record["survey"]["used_by_code"]) == {"gcp", "opening", "wall"}  # not the side wall's ledges
    # In front of the wall by 1 cm; over the recessed openings the distance is to their reveals and back faces.
    assert record["model"]["to_truth"]["median_m"] == pytest.approx(0.01, abs=1e-5)
    assert np.mean(deviation.model.to_truth > 0) == 1.0
    assert record["model"]["to_survey"]["median_m"] < 0.5 and record["model"]["to_survey"]["max_m"] < 1.0


def test_distances_equal_a_brute_force_float64_search_near_edges(small_campaign):
    """Near the openings' edges many faces are almost equally close: every one must be checked in float64
    (open3d's first closest face alone was up to 0.72 m off on the demo meshes)."""
    import trimesh

    outdir, _ = small_campaign
    scene = json.loads((outdir / "historic" / "scene.json").read_text())
    origin = LocalOrigin(tuple(scene["local_origin"][k] for k in "ENH"))
    truth = read_ply(outdir / "historic" / "mesh_true.ply")
    wall = scene["walls"]["side"]
    base, axis, normal = (np.array(wall[k]) for k in ("origin_local", "axis", "normal"))
    rng = np.random.default_rng(11)
    door = wall["openings"][0]
    s = door["s0"] + rng.choice([0.0, door["width"]], 150) + rng.normal(0, 0.05, 150)
    t = rng.uniform(0.1, door["height"] - door["width"] / 2, 150)  # below the arch's springing
    d = rng.uniform(-door["depth"] - 0.1, 0.1, 150)
    points = base + s[:, None] * axis + t[:, None] * np.array([0, 0, 1.0]) + d[:, None] * normal
    got = signed_distance_to_mesh(points, truth.vertices, truth.triangles, origin)
    faces = (truth.vertices - np.asarray(origin.offset))[truth.triangles]
    faces = faces[np.linalg.norm(np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0]), axis=1) > 1e-12]
    brute = np.array(
        [np.linalg.norm(p - trimesh.triangles.closest_point(faces, np.tile(p, (len(faces), 1))), axis=1).min() for p in points]
    )
    assert np.allclose(np.abs(got), brute, atol=1e-9)
    in_air = (d > 0) | ((s > door["s0"]) & (s < door["s0"] + door["width"]) & (d > -door["depth"]))  # in front, or in the recess
    clear = brute > 1e-3
    assert (np.sign(got[clear]) == np.where(in_air[clear], 1, -1)).all()


def brute_signed_distance(points, faces):
    """The module notes' signed distance of each point (n, 3) to every face (t, 3, 3), in float64 numpy:
    closest over each face's interior and its three edges; among faces within TIE_M of the closest, the
    one the point is most in front of gives the sign. Also how many points had tied faces of both signs."""
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    signed, mixed = [], 0
    for p in points:
        height = np.einsum("ij,ij->i", p - a, normal)
        foot = p - height[:, None] * normal
        inside = np.all([np.einsum("ij,ij->i", np.cross(v1 - v0, foot - v0), normal) >= 0 for v0, v1 in ((a, b), (b, c), (c, a))], axis=0)
        distances, fronts = [np.where(inside, np.abs(height), np.inf)], [height]
        for v0, v1 in ((a, b), (b, c), (c, a)):
            edge = v1 - v0
            along = np.clip(np.einsum("ij,ij->i", p - v0, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
            offset = p - (v0 + along[:, None] * edge)
            distances.append(np.linalg.norm(offset, axis=1))
            fronts.append(np.einsum("ij,ij->i", offset, normal))
        best = np.argmin(distances, axis=0)
        distance, front = np.choose(best, distances), np.choose(best, fronts)
        tied = distance <= distance.min() + TIE_M
        mixed += bool(front[tied].min() < -LEVEL_M <= front[tied].max())
        signed.append(distance.min() if front[tied].max() >= -LEVEL_M else -distance.min())
    return np.array(signed), mixed


def knife_edges(ridges=20, period=0.02, height=0.05, length=7.0):
    """Sawtooth ridges along y, faces (4 * ridges, 3, 3) wound out (+z): 7 m x 5 cm slivers meeting at knife
    edges whose two faces' normals are nearly opposite."""
    x = np.arange(ridges) * period

    def vertex(dx, y, z):
        return np.column_stack([x + dx, np.full(ridges, y), np.full(ridges, z)])

    a0, a1, r0, r1 = vertex(0, 0, 0), vertex(0, length, 0), vertex(period / 2, 0, height), vertex(period / 2, length, height)
    b0, b1 = vertex(period, 0, 0), vertex(period, length, 0)
    return np.concatenate([np.stack(t, axis=1) for t in ((a0, r0, r1), (a0, r1, a1), (r0, b0, b1), (r0, b1, r1))])


def test_signed_distances_equal_a_brute_force_float64_search_over_every_face(small_campaign):
    """Knife edges (ties of faces of both signs, long slivers) and points near the demo's true-mesh vertices:
    distances and signs equal an exhaustive float64 search, however many faces are equally close."""
    rng = np.random.default_rng(24)
    faces = knife_edges()
    points = np.column_stack([rng.uniform(0, 0.4, 300), rng.uniform(0.5, 6.5, 300), rng.uniform(-0.02, 0.1, 300)])
    got = signed_distance_to_mesh(points, faces.reshape(-1, 3) + OFFSET, np.arange(3 * len(faces)).reshape(-1, 3), ORIGIN)
    brute, mixed = brute_signed_distance(points, faces)
    assert mixed > 50 and (brute < 0).sum() > 50  # the test's premise: many ties whose faces disagree on the sign
    assert np.allclose(got, brute, rtol=0, atol=1e-9)
    outdir, _ = small_campaign
    for name in ("historic", "modern"):
        scene = json.loads((outdir / name / "scene.json").read_text())
        origin = LocalOrigin(tuple(scene["local_origin"][k] for k in "ENH"))
        truth = read_ply(outdir / name / "mesh_true.ply")
        local = truth.vertices - np.asarray(origin.offset)
        faces = local[truth.triangles]
        faces = faces[np.linalg.norm(np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0]), axis=1) > 2 * DEGENERATE_AREA_M2]
        points = local[rng.choice(len(local), 300, replace=False)] + rng.normal(0, 0.03, (300, 3))
        brute, _ = brute_signed_distance(points, faces)
        assert np.allclose(signed_distance_to_mesh(points, truth.vertices, truth.triangles, origin), brute, rtol=0, atol=1e-9), name


# Tests on small in-memory inputs that state what the mutation run of distances.py found untested.
ZERO = LocalOrigin((0.0, 0.0, 0.0))  # no offset: coordinates pass through to_local exactly


@pytest.mark.parametrize(
    "call, other",
    [
        (lambda v, s: facade_survey_mask(v, s, ZERO), "survey points"),
        (lambda v, s: distance_to_survey(v, s, ZERO), "survey points"),
        (lambda v, s: baseline_vertices(v, s, ZERO), "survey points"),
        (lambda v, s: signed_distance_to_mesh(v, s, [[0, 1, 2]], ZERO), "mesh vertices"),
    ],
)
def test_bad_coordinates_are_named(call, other):
    good = grid_points(1.0, 3, 3)
    with pytest.raises(ValueError, match=r"^model vertices must be \(n, 3\), got \(9, 2\)$"):
        call(good[:, :2], good)
    bad = good.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"^model vertices contain non-finite coordinates$"):
        call(bad, good)
    with pytest.raises(ValueError, match=rf"^{other} contain non-finite coordinates$"):
        call(good, bad)


def test_the_messages_of_an_empty_survey_and_of_bad_triangles():
    with pytest.raises(ValueError, match=r"^no survey points to measure the model against$"):
        distance_to_survey(grid_points(1.0, 3, 3), np.zeros((0, 3)), ZERO)
    for triangles, shape in (([[0, 1, 2, 0]], r"\(1, 4\)"), ([0, 1, 2], r"\(3,\)"), (np.zeros((0, 3), int), r"\(0, 3\)")):
        with pytest.raises(ValueError, match=rf"^triangles must be \(t, 3\) with t > 0, got {shape}$"):
            signed_distance_to_mesh(grid_points(1.0, 2, 2), UNIT_TRIANGLE, triangles, ZERO)
    with pytest.raises(ValueError, match=r"^triangle indices must lie in 0\.\.2$"):
        signed_distance_to_mesh(grid_points(1.0, 2, 2), UNIT_TRIANGLE, [[0, 1, 3]], ZERO)
    with pytest.raises(ValueError, match=r"^triangle indices must lie in 0\.\.2$"):
        signed_distance_to_mesh(grid_points(1.0, 2, 2), UNIT_TRIANGLE, [[0, -1, 2]], ZERO)
    # triangles given as floats (a PLY reader's) index as integers
    points = np.array([[0.2, 0.2, 0.5]])
    assert signed_distance_to_mesh(points, UNIT_TRIANGLE, np.array([[0.0, 1.0, 2.0]]), ZERO) == pytest.approx([0.5])


def test_survey_selection_defaults_bounds_and_the_wall_mask():
    model = grid_points(0.5, 21, 7)  # a 10 x 3 m wall at z = 0: extent on its plane [-5, 5] x [-1.5, 1.5] about its centre
    centre = model.mean(axis=0)
    survey = centre + np.array(
        [
            [0.0, 0.0, 0.99],  # within the default 1 m of the plane
            [0.0, 0.0, 1.01],
            [5.49, 0.0, 0.0],  # within the default 0.5 m margin beyond the ends
            [5.51, 0.0, 0.0],
            [0.0, -1.99, 0.0],  # beyond the short side: its own extent, not the long side's
            [0.0, 1.99, 0.0],
            [-5.49, 1.99, 0.0],
            [0.0, 2.01, 0.0],
            [0.0, -2.01, 0.0],  # beyond the other side
        ]
    )
    assert facade_survey_mask(model, survey, ZERO).tolist() == [True, False, True, False, True, True, True, False, False]
    on_edge = np.vstack([model[np.argmin(model[:, 0])], model[np.argmax(model[:, 0])], centre + [0, 0, 0.5], centre - [0, 0, 0.5]])
    assert facade_survey_mask(model, on_edge, ZERO, plane_distance_m=0.5, margin_m=0.0).tolist() == [True, True, True, True]
    # a window recessed 0.8 m tilts the plane of every vertex; the wall's own plane keeps the survey on it
    window = (np.abs(model[:, 0] - 2.5) < 1.6) & (model[:, 1] < 1.6)
    model[window, 2] -= 0.8
    wall = (~window).astype(int).tolist()  # 0/1 as a list: a mask, not indices
    on_wall = np.column_stack([[0.5, 5.0, 9.5], [2.5, 2.5, 2.5], [0.0, 0.0, 0.0]])
    assert facade_survey_mask(model, on_wall, ZERO, plane_distance_m=0.01, wall=wall).tolist() == [True, True, True]
    assert not facade_survey_mask(model, on_wall, ZERO, plane_distance_m=0.01).all()


def test_baseline_of_three_points_and_of_the_wall_alone():
    model = grid_points(0.5, 9, 7)
    three = np.array([[0.0, 0, 0.3], [4, 0, 0.3], [0, 3, 0.3]])
    assert np.allclose(baseline_vertices(model, three, ZERO)[:, 2], 0.3, atol=1e-9)
    with pytest.raises(ValueError, match=r"^2 survey point\(s\): the baseline surface needs 3$"):
        baseline_vertices(model, three[:2], ZERO)
    with pytest.raises(ValueError, match=r"^the survey points lie on one line on the facade plane: no surface to interpolate$"):
        baseline_vertices(model, np.column_stack([np.arange(4.0), np.zeros(4), np.zeros(4)]), ZERO)
    window = (model[:, 0] > 1.2) & (model[:, 0] < 2.8) & (model[:, 1] > 0.8)
    model[window, 2] -= 0.8  # recessed: the wall's plane is z = 0, every vertex's is tilted
    survey = grid_points(1.0, 5, 4, z=0.1)
    wall = (~window).astype(int).tolist()
    on_wall = baseline_vertices(model, survey, ZERO, wall=wall)
    assert np.allclose(on_wall[:, 2], 0.1, atol=1e-9) and np.allclose(on_wall[:, :2], model[:, :2], atol=1e-9)
    assert not np.allclose(baseline_vertices(model, survey, ZERO)[:, :2], model[:, :2], atol=1e-3)


def test_normals_and_degenerate_faces_away_from_the_origin():
    """Faces with no vertex at the origin (a normal taken from the vertices themselves, not their differences, would
    pass at the origin); a sliver of twice-area 2.5e-12 m2 is kept, one of exactly 2e-12 is left out."""
    shift = np.array([-2.0, -2.0, 1.0])
    points = np.array([[0.2, 0.2, 0.5], [0.2, 0.3, -0.3]]) + shift
    assert signed_distance_to_mesh(points, UNIT_TRIANGLE + shift, [[0, 1, 2]], ZERO) == pytest.approx([0.5, -0.3], abs=1e-9)
    far = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, -1.0], [0.0, 1.0, -1.0]])  # 1 m below, normal +z
    above = np.array([[0.5, 0.0, 0.3]])
    for height, expected in ((2.5e-12, 0.3), (2e-12, 1.3)):
        sliver = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, height, 0.0]])  # twice its area: height
        got = signed_distance_to_mesh(above, np.vstack([sliver, far]), [[0, 1, 2], [3, 4, 5]], ZERO)
        assert got == pytest.approx([expected], abs=1e-9), height
    with pytest.raises(ValueError, match=r"^every triangle of the mesh is degenerate \(zero area\)$"):
        signed_distance_to_mesh(above, np.vstack([UNIT_TRIANGLE, [[5.0, 5.0, 5.0]]]), [[3, 3, 3], [0, 1, 1]], ZERO)


def brute_force_signed_distance(points, mesh, triangles):
    """The module notes' definition, face by face in float64: the closest face's distance, in front (positive) when
    the vertex is in front of any equally close face or level with it (within LEVEL_M)."""
    faces = mesh[np.asarray(triangles)]
    normals = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    out = []
    for point in points:
        closest = closest_points_on_triangles(faces, np.repeat(point[None], len(faces), axis=0))
        distance = np.linalg.norm(point - closest, axis=1)
        tied = distance <= distance.min() + TIE_M
        side = np.einsum("ij,ij->i", point - closest[tied], normals[tied]).max()
        out.append(distance.min() if side >= -LEVEL_M else -distance.min())
    return np.array(out)


@pytest.mark.parametrize("few_faces", [0, 10**6], ids=["kd-trees", "box by box"])
def test_signed_distances_equal_a_brute_force_search_on_a_random_mesh(monkeypatch, few_faces):
    """Faces of 1 cm to 20 m (several of _faces_within's size classes), some centred near the origin, some far from
    it, and points near them and far from them: every distance and sign as the face-by-face search gives it, with
    the faces paired through kd-trees and box by box."""
    monkeypatch.setattr("facade3d.deviation.distances.FEW_FACES", few_faces)
    rng = np.random.default_rng(11)
    sizes = rng.choice([0.01, 0.3, 2.0, 20.0], 60)
    corners = rng.uniform(-10, 10, (60, 1, 3)) + rng.normal(0, 1, (60, 3, 3)) * sizes[:, None, None]
    mesh = corners.reshape(-1, 3)
    triangles = np.arange(len(mesh)).reshape(-1, 3)
    near = corners[rng.integers(0, 60, 200), rng.integers(0, 3, 200)] + rng.normal(0, 0.05, (200, 3))
    points = np.vstack([near, rng.uniform(-30, 30, (100, 3))])
    assert np.allclose(
        signed_distance_to_mesh(points, mesh, triangles, ZERO), brute_force_signed_distance(points, mesh, triangles), atol=1e-9
    )


def test_a_face_whose_box_lies_exactly_at_the_radius_is_paired():
    # the box [0, 6] x [0, 8] x 0 (half diagonal 5); the point beyond its corner (6, 8) along the diagonal: 5 from the
    # box and 10 from its centre, both exactly at their bounds (every number exact in float64)
    faces = np.array([[[0.0, 0.0, 0.0], [6.0, 0.0, 0.0], [0.0, 8.0, 0.0]]])
    point = np.array([[9.0, 12.0, 0.0]])
    assert [ids.tolist() for ids in _faces_within(point, faces, np.array([5.0]))] == [[0], [0]]
    assert [ids.tolist() for ids in _faces_within(point, faces, np.array([4.999]))] == [[], []]


def test_far_faces_and_large_faces_about_the_origin_are_found():
    across = np.array([[-1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, 0.0, 1.0]])  # on the plane x = -1, normal +x
    assert signed_distance_to_mesh(np.array([[1.0, 0.0, 0.0]]), across, [[0, 1, 2]], ZERO) == pytest.approx([2.0], abs=1e-9)
    large = np.array([[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [0.0, 10.0, 0.0]])  # its box centred on the origin
    points = np.array([[9.5, -9.9, 0.1], [-9.5, -9.9, -0.2], [0.0, 9.8, 0.3]])
    assert signed_distance_to_mesh(points, large, [[0, 1, 2]], ZERO) == pytest.approx([0.1, -0.2, 0.3], abs=1e-9)


def test_a_vertex_exactly_level_tolerance_behind_a_face_counts_as_in_front():
    points = np.array([[0.2, 0.2, -LEVEL_M], [0.2, 0.2, -2 * LEVEL_M]])
    assert signed_distance_to_mesh(points, UNIT_TRIANGLE, [[0, 1, 2]], ZERO).tolist() == [LEVEL_M, -2 * LEVEL_M]


def test_closest_points_compute_in_float64():
    rng = np.random.default_rng(4)
    triangles = rng.uniform(-1000, 1000, (50, 3, 3)).astype(np.float32)
    points = rng.uniform(-1000, 1000, (50, 3)).astype(np.float32)
    got = closest_points_on_triangles(triangles, points)
    assert got.dtype == np.float64
    assert np.array_equal(got, closest_points_on_triangles(triangles.astype(np.float64), points.astype(np.float64)))


def test_points_are_taken_as_float64():
    from facade3d.deviation.distances import as_points

    for given in (np.ones((2, 3), np.float32), [[1, 2, 3]], np.ones((1, 3), np.int16)):
        assert as_points(given, "p").dtype == np.float64


def test_points_beyond_a_knife_edge_take_the_sign_of_either_equally_close_face():
    """Two faces meeting at a sharp edge (a wedge opening 11 degrees): beyond the edge both are equally close, and a
    point in front of either is in front (module notes). Open3d's first face alone, or the last tied face alone,
    gets the sign of some of these points wrong."""
    mesh = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 5.0, -1.0]])
    triangles = [[0, 1, 2], [0, 3, 1]]  # normals +z and about -z
    y, z = np.meshgrid(-np.linspace(0.2, 2.0, 10), np.linspace(-1.0, 1.0, 21))
    points = np.column_stack([np.full(y.size, 3.0), y.ravel(), z.ravel()])
    expected = brute_force_signed_distance(points, mesh, triangles)
    assert (expected > 0).sum() > 150  # in front of one face or the other nearly everywhere beyond the edge
    assert np.allclose(signed_distance_to_mesh(points, mesh, triangles, ZERO), expected, atol=1e-9)
