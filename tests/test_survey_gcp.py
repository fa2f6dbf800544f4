"""Survey CSV and gcp_list.txt readers: good files and every kind of bad one."""

import numpy as np
import pytest

from facade3d.crs import parse_crs
from facade3d.errors import InputError
from facade3d.gcp import GcpList, GroundControlPoint, read_gcp_list, write_gcp_list
from facade3d.survey import read_survey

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
        ("id,E,N,H,code\nP1,1,2,inf,wall\n", "not finite"),
    ],
)
def test_survey_bad_input_names_file_line_problem(tmp_path, text, message):
    path = write(tmp_path, "bad.csv", text)
    with pytest.raises(InputError) as info:
        read_survey(path)
    assert str(path) in str(info.value)
    assert message in str(info.value)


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
        ("", "empty file"),
        ('EPSG:2100\n1 2 3 4 5 "north wall.jpg G1\n', "line 2: unbalanced quotes"),
        ("EPSG:999999\n1 2 3 4 5 a.jpg\n", "bad header"),
        ("1 2 3 4 5 a.jpg\n", "bad header"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1\n1 2 3 4 5 a.jpg G2\n", "2 control point(s); at least 3"),
        ("EPSG:2100\n1 2 3 4 5\n", "line 2: expected"),
        ("EPSG:2100\n1 2 x 4 5 a.jpg\n", "line 2: non-numeric"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1 maybe\n", "role 'maybe'"),
        ("EPSG:2100\n1 2 3 4 5 a.jpg G1\n1 2 3 4 5 a.jpg G1\n", "listed twice"),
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
