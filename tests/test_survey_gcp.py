"""Survey CSV and gcp_list.txt readers: good files and every kind of bad one."""

import numpy as np
import pytest

from facade3d.crs import parse_crs
from facade3d.errors import InputError
from facade3d.gcp import GcpList, GroundControlPoint, control_geometry_problem, read_gcp_list, sort_by_use, write_gcp_list
from facade3d.survey import read_survey, write_survey

GOOD_SURVEY = "id,E,N,H,code\nP1,502000.1234,3931000.5,4.2,wall\nP2,502001.0,3931001.0,5.0,opening\n"


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_survey_reads_double_precision(tmp_path):
    table = read_survey(write(tmp_path, "s.csv", GOOD_SURVEY))
    assert list(table["id"]) == ["P1", "P2"]
    assert table["E"].dtype == np.float64
    assert table.loc[0, "E"] == pytest.approx(502000.1234, abs=1e-9)


@pytest.mark.parametrize(
    "text, message",
    [
        ("id,E,N,code\nP1,1,2,wall\n", "missing column(s) H"),
        ("id,E,N,H,code\n", "no survey points"),
        ("id,E,N,H,code\nP1,1,,3,wall\n", "line 2 (id 'P1'): missing N"),
        ("id,E,N,H,code\nP1,1,2,3,wall\nP2,abc,2,3,wall\n", "line 3 (id 'P2'): E coordinate 'abc' is not a number"),
        ("id,E,N,H,code\nP1,1,2,3,wall\nP1,1,2,3,wall\n", "duplicated point id(s): P1"),
        ("id,E,N,H,code\nP1,1,2,inf,wall\n", "line 2 (id 'P1'): H coordinate 'inf' is not finite"),
        ("id,E,N\nP1,1,2\n", "missing column(s) H, code; expected header id,E,N,H,code"),
        ("id,E,N,H,code\nP1,1,2,3,wall\n,1,2,3,wall\n", "line 3: empty point id"),
        ("id,E,N,H,code\nP2,1,2,3,wall\nP1,1,2,3,wall\nP2,1,2,3,wall\nP1,1,2,3,wall\n", "duplicated point id(s): P1, P2"),
    ],
)
def test_survey_bad_input_names_file_line_problem(tmp_path, text, message):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(InputError) as info:
        read_survey(path)
    assert str(info.value).startswith(f"{path}")
    assert message in str(info.value)


def test_survey_unreadable_files_are_named(tmp_path):
    with pytest.raises(InputError, match=r"missing\.csv: survey file not found"):
        read_survey(tmp_path / "missing.csv")
    (tmp_path / "binary.csv").write_bytes(b"id,E,N,H,code\n\xff\xfe,1,2,3,wall\n")
    with pytest.raises(InputError, match=r"binary\.csv: not a readable CSV"):
        read_survey(tmp_path / "binary.csv")


def test_survey_with_spaces_after_the_commas_reads(tmp_path):
    table = read_survey(write(tmp_path, "s.csv", "id, E, N, H, code\nP1, 502000.5, 3931000.25, 4.0, wall\n"))
    assert table.loc[0, ["id", "code"]].tolist() == ["P1", "wall"] and table.loc[0, "N"] == 3931000.25


def test_survey_round_trip_to_a_tenth_of_a_millimetre(tmp_path):
    table = read_survey(write(tmp_path, "s.csv", GOOD_SURVEY))
    table.loc[1, "H"] = 5.00004
    write_survey(tmp_path / "again.csv", table)
    again = read_survey(tmp_path / "again.csv")
    assert again[["id", "code"]].equals(table[["id", "code"]])
    assert np.abs(again[["E", "N", "H"]].to_numpy() - table[["E", "N", "H"]].to_numpy()).max() <= 5e-5


GCP = """EPSG:2100
# comment lines are ignored
502000.0 3931000.0 4.0 10.5 20.5 front.jpg G1
502001.0 3931000.0 4.0 30.5 20.5 front.jpg G2
502001.0 3931000.0 6.0 30.5 40.5 front.jpg G3
502000.0 3931000.0 6.0 10.5 40.5 front.jpg G4 check
502000.0 3931000.0 6.0 10.5 40.5 side.jpg G4
"""


def test_gcp_list_roles_and_images(tmp_path):
    gcps = read_gcp_list(write(tmp_path, "gcp_list.txt", GCP))
    assert gcps.crs.to_epsg() == 2100
    assert [p.name for p in gcps.controls("front.jpg")] == ["G1", "G2", "G3"]
    assert [p.name for p in gcps.checks("front.jpg")] == ["G4"]
    assert gcps.for_image("side.jpg")[0].role == "control"
    assert [p.name for p in gcps.controls()] == ["G1", "G2", "G3", "G4"] and [p.image for p in gcps.checks()] == ["front.jpg"]
    assert gcps.checks("side.jpg") == () and gcps.controls("other.jpg") == ()


def test_gcp_points_without_a_name_are_named_after_their_line(tmp_path):
    gcps = read_gcp_list(write(tmp_path, "gcp_list.txt", "EPSG:2100\n1 2 3 4 5 a.jpg\n\n2 2 3 4 5 a.jpg\n3 2 3 4 5 a.jpg G3\n"))
    assert [p.name for p in gcps.points] == ["line2", "line4", "G3"]
    assert gcps.points[0] == GroundControlPoint("line2", (1.0, 2.0, 3.0), (4.0, 5.0), "a.jpg", "control")


def test_gcp_control_points_are_written_in_odms_seven_columns(tmp_path):
    gcps = read_gcp_list(write(tmp_path, "gcp_list.txt", GCP))
    write_gcp_list(tmp_path / "again.txt", gcps)
    lines = (tmp_path / "again.txt").read_text().splitlines()[1:]
    assert [len(line.split()) for line in lines] == [7, 7, 7, 8, 7] and lines[3].endswith(" check")


def test_gcp_list_round_trip(tmp_path):
    original = GcpList(
        parse_crs("EPSG:2100"),
        tuple(
            GroundControlPoint(f"G{i}", (502000.0 + i, 3931000.0, 4.0), (i * 10.0, 5.0), "a.jpg", "check" if i == 3 else "control")
            for i in range(4)
        ),
    )
    path = tmp_path / "gcp_list.txt"
    write_gcp_list(path, original)
    assert read_gcp_list(path) == original


def test_gcp_names_with_spaces_are_quoted(tmp_path):
    text = 'EPSG:2100\n1 2 3 4 5 "north wall.jpg" G1\n1 5 3 4 9 "north wall.jpg" "corner 2"\n9 2 3 8 5 a.jpg G3\n'
    gcps = read_gcp_list(write(tmp_path, "gcp_list.txt", text))
    assert [p.name for p in gcps.for_image("north wall.jpg")] == ["G1", "corner 2"]
    write_gcp_list(tmp_path / "again.txt", gcps)
    assert read_gcp_list(tmp_path / "again.txt") == gcps


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file; the first line must be the CRS, e.g. EPSG:2100"),
        ('EPSG:2100\n1 2 3 4 5 "north wall.jpg G1\n', "line 2: unbalanced quotes"),
        ("# a comment\nEPSG:999999\n1 2 3 4 5 a.jpg\n", "line 2: bad header"),
        ("1 2 3 4 5 a.jpg\n", "bad header"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1\n1 2 3 4 5 a.jpg G2\n", "2 control point(s); at least 3"),
        ("EPSG:2100\n1 2 3 4 5\n", "line 2: expected"),
        ("EPSG:2100\n1 2 x 4 5 a.jpg\n", "line 2: non-numeric coordinate in '1 2 x 4 5'"),  # the five numbers, not the photo
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1 maybe\n", "line 2: role 'maybe' is not one of control, check"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1\n1 2 3 4 5 a.jpg G1\n", "line 3: point 'G1' listed twice for image 'a.jpg'"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1\n1 2 3 4 5 a.jpg G2\n1 2 3 4 5 a.jpg G3 check\n", "2 control point(s)"),
        ("EPSG:2100\n1 2 nan 4 5 a.jpg G1\n", "line 2: coordinates must be finite"),
        ("EPSG:2100\n1 inf 3 4 5 a.jpg G1\n", "line 2: coordinates must be finite"),
        ("EPSG:2100\n1 2 3 -inf 5 a.jpg G1\n", "line 2: coordinates must be finite"),
    ],
)
def test_gcp_bad_input(tmp_path, text, message):
    path = write(tmp_path, "gcp_list.txt", text)
    with pytest.raises(InputError) as info:
        read_gcp_list(path)
    assert str(path) in str(info.value)
    assert message in str(info.value)


def test_gcp_roles_are_read_whatever_their_case(tmp_path):
    text = "EPSG:2100\n" + "".join(
        f"{i} {i * i} 3 {i} 5 a.jpg G{i} {role}\n" for i, role in enumerate(["CONTROL", "Control", "control", "Check"])
    )
    gcps = read_gcp_list(write(tmp_path, "gcp_list.txt", text))
    assert [p.role for p in gcps.points] == ["control", "control", "control", "check"]


def test_gcp_unreadable_files_are_named(tmp_path):
    with pytest.raises(InputError, match=r"missing\.txt: control point file not found"):
        read_gcp_list(tmp_path / "missing.txt")
    (tmp_path / "latin1.txt").write_bytes("EPSG:2100\n1 2 3 4 5 façade.jpg\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"latin1\.txt: not a UTF-8 text file"):
        read_gcp_list(tmp_path / "latin1.txt")


def test_control_geometry_problems_say_what_is_wrong():
    """Too few points, points on one line, a wall seen edge-on: each named; a good spread of points passes."""
    world = np.array([[0.0, 0, 0], [10, 0, 0], [10, 0, 6], [0, 0, 6]])
    pixels = np.array([[100.0, 500], [900, 500], [900, 100], [100, 100]])
    names = ["A", "B", "C", "D"]
    assert control_geometry_problem(world, pixels, names, 4) is None
    assert control_geometry_problem(world[:3], pixels[:3], names[:3], 4).startswith("3 usable control point(s) (A, B, C); at least 4")
    assert control_geometry_problem(world[:0], pixels[:0], [], 3).startswith("0 usable control point(s) (none)")
    line = world * [1, 0, 0] + [0, 0, 1] * np.array([[0.0], [0.02], [0.0], [0.02]])  # 2 cm up and down: 1 cm off the line
    assert "A, B, C, D lie on one line (5.00 m long, 1.0 cm off it)" in control_geometry_problem(line, pixels, names, 4)
    edge_on = pixels * [1, 0] + [0, 300]
    assert "appear on one line in the photo" in control_geometry_problem(world, edge_on, names, 4)


def test_an_unquoted_photo_name_with_spaces_is_shown_quoted(tmp_path):
    """A name with spaces left unquoted reads as a photo, a point name and a role: the message shows the quoted name."""
    text = "EPSG:2100\n1 2 3 4 5 north wall.jpg G1\n"
    with pytest.raises(InputError) as info:
        read_gcp_list(write(tmp_path, "gcp_list.txt", text))
    assert str(info.value).endswith("""role 'G1' is not one of control, check (a photo name with spaces is quoted: "north wall.jpg")""")
    with pytest.raises(InputError) as info:  # a photo name with a dot: a real role typo, no hint
        read_gcp_list(write(tmp_path, "typo.txt", "EPSG:2100\n1 2 3 4 5 a.jpg G1 chek\n"))
    assert str(info.value).endswith("role 'chek' is not one of control, check")


def test_gcp_lists_are_utf8_whatever_the_locale(tmp_path, ascii_locale):
    text = "EPSG:2100\n" + "".join(f"{i} {i * i} 3 {i} 5 façade.jpg Γ{i}\n" for i in range(3))
    (tmp_path / "gcp_list.txt").write_bytes(text.encode("utf-8"))
    gcps = read_gcp_list(tmp_path / "gcp_list.txt")
    assert [p.name for p in gcps.points] == ["Γ0", "Γ1", "Γ2"] and gcps.points[0].image == "façade.jpg"
    write_gcp_list(tmp_path / "again.txt", gcps)
    assert "'façade.jpg' 'Γ2'".encode() in (tmp_path / "again.txt").read_bytes()
    assert read_gcp_list(tmp_path / "again.txt") == gcps


def test_control_geometry_problems_name_the_points_and_say_what_to_add():
    world = np.array([[0.0, 0, 0], [10, 0, 0], [10, 0, 6], [0, 0, 6]])
    pixels = np.array([[100.0, 500], [900, 500], [900, 100], [100, 100]])
    names = ["A", "B", "C", "D"]
    assert control_geometry_problem(world[:2], pixels[:2], names[:2], 4).endswith("spread over the facade (add points near its corners)")
    line = world * [1, 0, 0] * 4 + [0, 0, 1] * np.array([[0.0], [0.2], [0.0], [0.2]])  # 40 m long, 10 cm up and down
    assert "A, B, C, D lie on one line (20.00 m long, 10.0 cm off it): add points above or below" in control_geometry_problem(
        line, pixels, names, 4
    )
    edge_on = pixels * [1, 0] + [0, 300]
    assert control_geometry_problem(world, edge_on, names, 4).startswith("the control points A, B, C, D appear on one line in the photo")
    assert control_geometry_problem(world, edge_on, names, 4).endswith("use a photo taken from in front of the wall")
    nearly = pixels * [1, 0.005] + [0, 300]  # 2 px across 800: under 1 % of the spread, as good as on one line
    assert "appear on one line in the photo" in control_geometry_problem(world, nearly, names, 4)
    assert control_geometry_problem(world, pixels * [1, 0.05], names, 4) is None  # 5 %: not on one line


def test_control_points_must_span_a_quarter_of_the_facade_each_way():
    """Given the facade's size in the photo, points bunched in a part of it are refused; exactly 25 % is enough."""
    world = np.array([[0.0, 0, 0], [10, 0, 0], [10, 0, 6], [0, 0, 6]])
    pixels = np.array([[100.0, 500], [900, 500], [900, 100], [100, 100]])  # 800 x 400 px
    names = ["A", "B", "C", "D"]
    assert control_geometry_problem(world, pixels, names, 4, facade_px=(1000.0, 800.0)) is None
    assert control_geometry_problem(world, pixels, names, 4, facade_px=(3200.0, 1600.0)) is None  # 25 % and 25 %
    assert control_geometry_problem(world, pixels, names, 4) is None
    tall = control_geometry_problem(world, pixels, names, 4, facade_px=(1000.0, 4000.0))
    assert tall == (
        "the control points A, B, C, D span 80% of the facade's width and 10% of its height in the photo "
        "(at least 25% of each): add points near its other corners"
    )
    wide = control_geometry_problem(world, pixels, names, 4, facade_px=(4000.0, 500.0))
    assert "span 20% of the facade's width and 80% of its height" in wide


def test_control_points_of_any_real_dtype_are_judged_alike():
    """Integers or half precision (a detector's output) give the float64 verdicts: no linalg error, no overflow."""
    world = np.array([[0.0, 0, 0], [10, 0, 0], [10, 0, 6], [0, 0, 6]])
    pixels = np.array([[100.0, 500], [900, 500], [900, 100], [100, 100]])
    edge_on = pixels * [1, 0] + [0, 300]
    for dtype in (np.float16, np.int32):
        assert control_geometry_problem(world.astype(dtype), pixels.astype(dtype), list("ABCD"), 4) is None
        assert "appear on one line" in control_geometry_problem(world.astype(dtype), edge_on.astype(dtype), list("ABCD"), 4)


def test_points_are_sorted_by_photo_and_role_and_the_rest_say_why_they_are_unused():
    """A pixel is in its photo on [-0.5, size - 0.5] (pixel centres at integers), edges included; a photo of
    unknown size keeps its points; a point of another photo is listed with the facade's photos."""
    at = [
        ("in-corner", "a.jpg", (-0.5, -0.5), "control"),
        ("in-far-corner", "a.jpg", (99.5, 49.5), "control"),
        ("in-check", "a.jpg", (50.0, 25.0), "check"),
        ("elsewhere", "c.jpg", (1.0, 1.0), "check"),  # and the points after it still sorted
        ("left", "a.jpg", (-0.6, 10.0), "control"),
        ("right", "a.jpg", (99.6, 10.0), "check"),
        ("above", "a.jpg", (10.0, -0.6), "control"),
        ("below", "a.jpg", (10.0, 49.6), "control"),
        ("unknown-size", "b.jpg", (1e6, -1e6), "control"),
    ]
    gcps = GcpList(parse_crs("EPSG:2100"), tuple(GroundControlPoint(n, (0.0, 0.0, 0.0), px, im, role) for n, im, px, role in at))
    observed, unused = sort_by_use(gcps, {"a.jpg": (100, 50), "b.jpg": None})
    named = {photo: {role: [p.name for p in points] for role, points in roles.items()} for photo, roles in observed.items()}
    assert named == {
        "a.jpg": {"control": ["in-corner", "in-far-corner"], "check": ["in-check"]},
        "b.jpg": {"control": ["unknown-size"], "check": []},
    }
    assert [(u["name"], u["photo"], u["role"]) for u in unused] == [
        ("elsewhere", "c.jpg", "check"),
        ("left", "a.jpg", "control"),
        ("right", "a.jpg", "check"),
        ("above", "a.jpg", "control"),
        ("below", "a.jpg", "control"),
    ]
    assert unused[2]["reason"] == "pixel (99.6, 10.0) outside the photo (100x50)"
    assert unused[0]["reason"] == "photo c.jpg is not one of this facade's (a.jpg, b.jpg)"


@pytest.mark.parametrize(
    "text, row, problem",
    [
        ("id,E,N,code\nP1,1,2,wall\n", None, "missing column(s) H; expected header id,E,N,H,code"),
        ("id,E,N,H,code\n", None, "no survey points"),
        ("id,E,N,H,code\nP1,1, ,3,wall\n", "line 2 (id 'P1')", "missing N coordinate"),
        ("id,E,N,H,code\nP1,1,2,3,wall\nP2,abc,2,3,wall\n", "line 3 (id 'P2')", "E coordinate 'abc' is not a number"),
        ("id,E,N,H,code\nP1,1,2,-inf,wall\n", "line 2 (id 'P1')", "H coordinate '-inf' is not finite"),
        ("id,E,N,H,code\nP1,1,2,3,wall\n  ,1,2,3,wall\n", "line 3", "empty point id"),
        ("id,E,N,H,code\nP2,1,2,3,a\nP1,1,2,3,b\nP2,1,2,3,c\nP1,1,2,3,d\nP1,1,2,3,e\n", None, "duplicated point id(s): P1, P2"),
    ],
)
def test_survey_messages_whole(tmp_path, text, row, problem):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(InputError) as info:
        read_survey(path)
    assert (info.value.row, info.value.problem) == (row, problem)
    assert str(info.value) == (f"{path}: {problem}" if row is None else f"{path}, {row}: {problem}")


def test_survey_columns_are_chosen_stripped_and_typed(tmp_path):
    text = "code,H,extra,N,E,id\n wall ,4.5,x,3931000.25,502000.5,  P1 \nopening,5,y,3931001,502001,P2\n"
    table = read_survey(write(tmp_path, "s.csv", text))
    assert list(table.columns) == ["id", "E", "N", "H", "code"]
    assert table["id"].tolist() == ["P1", "P2"] and table["code"].tolist() == ["wall", "opening"]
    assert [table[axis].dtype for axis in "ENH"] == [np.float64] * 3 and table.loc[1, "H"] == 5.0
    assert table.loc[0, ["E", "N", "H"]].tolist() == [502000.5, 3931000.25, 4.5]
    assert read_survey(write(tmp_path, "na.csv", "id,E,N,H,code\nNA,1,2,3,\n"))[["id", "code"]].values.tolist() == [["NA", ""]]
    with pytest.raises(InputError, match=r"empty\.csv: not a readable CSV \(.+\)$"):  # pandas' own words inside
        read_survey(write(tmp_path, "empty.csv", ""))


def test_write_survey_bytes(tmp_path):
    table = read_survey(write(tmp_path, "s.csv", GOOD_SURVEY))
    table.loc[1, "H"] = 5.00004
    table["extra"] = "dropped"
    write_survey(tmp_path / "out.csv", table[["code", "extra", "H", "N", "E", "id"]])
    assert (tmp_path / "out.csv").read_bytes() == (
        b"id,E,N,H,code\nP1,502000.1234,3931000.5000,4.2000,wall\nP2,502001.0000,3931001.0000,5.0000,opening\n"
    )
