"""Sample sheet and campaign checks: each bad input stops with file, row and problem."""

import re

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from facade3d import samples
from facade3d.errors import InputErrors
from facade3d.samples import (
    RESERVED_IDS,
    check_campaign,
    facade_id_regex,
    parse_corners,
    photo_memory_mb,
    read_sample_sheet,
    row_files,
    sheet_files,
)

HEADER = "facade\timage\tcorners\twidth_m\theight_m\tsurvey\tgcp\tfocal_px\n"
CORNERS = "10,10;190,12;188,90;12,88"


@pytest.fixture
def campaign(tmp_path):
    """A minimal valid campaign on disk; returns a function writing a sheet of given rows."""
    Image.new("RGB", (200, 100)).save(tmp_path / "photo.jpg")
    (tmp_path / "survey.csv").write_text("id,E,N,H,code\nP1,502000,3931000,4,wall\n")
    (tmp_path / "gcp_list.txt").write_text(
        "EPSG:2100\n" + "".join(f"50200{i} 3931000 {4 + 3 * (i % 2)} {20 * i} {50 - 30 * (i % 2)} photo.jpg G{i}\n" for i in range(1, 5))
    )

    def sheet(*rows, header=HEADER):
        path = tmp_path / "samples.tsv"
        path.write_text(header + "".join(rows))
        return path

    return tmp_path, sheet


def row(tmp_path, facade="f1", image="photo.jpg", corners=CORNERS, survey="survey.csv", gcp="gcp_list.txt", size="14\t9", focal="1200"):
    return f"{facade}\t{tmp_path / image}\t{corners}\t{size}\t{tmp_path / survey}\t{tmp_path / gcp}\t{focal}\n"


def problems(sheet_path, crs="EPSG:2100", min_control_points=3):
    with pytest.raises(InputErrors) as info:
        check_campaign(read_sample_sheet(sheet_path), sheet_path, crs, min_control_points=min_control_points)
    return str(info.value)


def test_valid_campaign_passes(campaign):
    tmp, sheet = campaign
    path = sheet(row(tmp), row(tmp, facade="f2", corners=""))
    samples = read_sample_sheet(path)
    check_campaign(samples, path, "EPSG:2100")
    assert list(samples.index) == ["f1", "f2"]
    assert samples.loc["f1", "width_m"] == 14.0
    assert np.isnan(samples.loc["f1", "cx_px"])


def test_missing_column(campaign):
    tmp, sheet = campaign
    path = sheet("f1\tphoto.jpg\n", header="facade\timage\n")
    with pytest.raises(InputErrors, match=r"samples.tsv: missing column\(s\): corners, survey, gcp"):
        read_sample_sheet(path)


def test_unknown_column(campaign):
    tmp, sheet = campaign
    path = sheet(row(tmp).rstrip("\n") + "\tx\n", header=HEADER.rstrip("\n") + "\tfocal_mm\n")
    with pytest.raises(InputErrors, match="unknown column"):
        read_sample_sheet(path)


@pytest.mark.parametrize(
    "facade, message",
    [("bad id", "facade id 'bad id' must match"), ("campaign", "facade id .campaign. is reserved")],
)
def test_malformed_facade_id(campaign, facade, message):
    tmp, sheet = campaign
    with pytest.raises(InputErrors, match=f"row 1: {message}"):
        read_sample_sheet(sheet(row(tmp, facade=facade)))


def test_duplicated_facade_id(campaign):
    tmp, sheet = campaign
    with pytest.raises(InputErrors, match="row 2: facade id 'f1' duplicates row 1"):
        read_sample_sheet(sheet(row(tmp), row(tmp)))


@pytest.mark.parametrize(
    "corners, message",
    [
        ("10,10;190,12;188,90", "expected 4 points"),
        ("10,10;190,12;12,88;188,90", "self-intersecting"),
        ("10,10;12,88;188,90;190,12", "counter-clockwise"),
        ("10,10;10,10;10,10;10,10", "degenerate"),
        ("10,10;190,x;188,90;12,88", "non-numeric"),
        ("190,12;188,90;12,88;10,10", "first corner must be the top-left"),
    ],
)
def test_malformed_corners(campaign, corners, message):
    tmp, sheet = campaign
    with pytest.raises(InputErrors, match=f"row 1 \\(facade 'f1'\\): corners: .*{message}"):
        read_sample_sheet(sheet(row(tmp, corners=corners)))


def test_corners_outside_image(campaign):
    tmp, sheet = campaign
    message = problems(sheet(row(tmp, corners="10,10;250,12;188,90;12,88")))
    assert "row 1 (facade 'f1'): corners: point(s) 2 outside the 200x100 image" in message


@pytest.mark.parametrize("column", ["image", "survey", "gcp"])
def test_missing_file(campaign, column):
    tmp, sheet = campaign
    message = problems(sheet(row(tmp, **{column: "nowhere.txt"})))
    assert f"row 1 (facade 'f1'): {column} file {tmp / 'nowhere.txt'} does not exist" in message


def test_unknown_crs(campaign):
    tmp, sheet = campaign
    assert "crs: unknown CRS 'EPSG:0'" in problems(sheet(row(tmp)), crs="EPSG:0")


def test_bad_survey_named(campaign):
    tmp, sheet = campaign
    (tmp / "bad.csv").write_text("id,E,N,H,code\nP1,502000,,4,wall\n")
    assert "bad.csv, line 2 (id 'P1'): missing N coordinate" in problems(sheet(row(tmp, survey="bad.csv")))


def test_too_few_gcps_for_image(campaign):
    tmp, sheet = campaign
    (tmp / "other.txt").write_text("EPSG:2100\n" + "".join(f"1 2 3 4 5 other.jpg G{i}\n" for i in range(3)))
    assert "0 control point(s) for image photo.jpg" in problems(sheet(row(tmp, gcp="other.txt")))


def test_control_points_on_one_line_are_refused_before_the_run(campaign):
    tmp, sheet = campaign
    (tmp / "line.txt").write_text(
        "EPSG:2100\n" + "".join(f"50200{i} 3931000 4.2 {20 * i} {80 + 2 * i} photo.jpg G{i}\n" for i in range(1, 6))
    )
    message = problems(sheet(row(tmp, gcp="line.txt")))
    assert "line.txt, row 1 (facade 'f1'): image photo.jpg: the control points G1, G2, G3, G4, G5 lie on one line" in message
    assert "add points above or below that line" in message


def test_rows_sharing_files_are_read_once_and_each_row_keeps_its_problems(campaign, monkeypatch):
    """A campaign's rows share photos, surveys and control points: each file is read once, and a
    problem of a shared file is still reported for every row naming it."""
    tmp, sheet = campaign
    path = sheet(*(row(tmp, facade=f"f{i}") for i in range(3)))
    read = []
    monkeypatch.setattr(samples, "image_size", lambda image, decode: read.append(image) or (200, 100))
    check_campaign(read_sample_sheet(path), path, "EPSG:2100")
    assert len(read) == 1
    message = problems(path, min_control_points=5)
    assert all(f"row {i + 1} (facade 'f{i}')" in message for i in range(3))


def test_a_resection_needs_four_control_points(campaign):
    tmp, sheet = campaign
    (tmp / "three.txt").write_text(
        "EPSG:2100\n" + "".join(f"50200{i} 3931000 {4 + i * i} {60 * i - 10} {90 - 10 * i * i} photo.jpg G{i}\n" for i in range(1, 4))
    )
    path = sheet(row(tmp, gcp="three.txt"))
    check_campaign(read_sample_sheet(path), path, "EPSG:2100")  # the similarity's 3 are enough for it
    assert "3 usable control point(s) (G1, G2, G3); at least 4 are needed" in problems(path, min_control_points=4)


@pytest.mark.parametrize(
    "header, shift, expected",
    [("EPSG:2100", 6000.0, "6.0 km apart: different CRS?"), ("EPSG:4326", 0.0, "do not lie on the Earth in EPSG:4326")],
)
def test_a_survey_and_control_points_in_different_crs_are_refused(campaign, header, shift, expected):
    tmp, sheet = campaign
    (tmp / "far.txt").write_text(
        f"{header}\n"
        + "".join(f"{502000 + i + shift} 3931000 {4 + 3 * (i % 2)} {20 * i} {50 - 30 * (i % 2)} photo.jpg G{i}\n" for i in range(1, 5))
    )
    assert expected in problems(sheet(row(tmp, gcp="far.txt")))


def test_a_truncated_photo_is_found_when_images_are_decoded(campaign):
    tmp, sheet = campaign
    Image.effect_noise((200, 100), 40).convert("RGB").save(tmp / "whole.jpg", quality=95)
    data = (tmp / "whole.jpg").read_bytes()
    (tmp / "photo.jpg").write_bytes(data[: len(data) // 2])  # the name the control points use
    path = sheet(row(tmp))
    check_campaign(read_sample_sheet(path), path, "EPSG:2100")  # the header alone is fine
    with pytest.raises(InputErrors, match=r"photo.jpg: not a readable image \(image file is truncated"):
        check_campaign(read_sample_sheet(path), path, "EPSG:2100", decode=True)


def test_a_photo_that_viewers_turn_is_refused_with_what_to_do(campaign):
    tmp, sheet = campaign
    exif = Image.Exif()
    exif[0x0112] = 6  # rotate 90 degrees clockwise when shown
    Image.new("RGB", (200, 100)).save(tmp / "photo.jpg", exif=exif)
    assert "photo.jpg: EXIF orientation 6: viewers show this photo turned" in problems(sheet(row(tmp)))
    exif[0x0112] = 1
    Image.new("RGB", (200, 100)).save(tmp / "photo.jpg", exif=exif)
    path = sheet(row(tmp))
    check_campaign(read_sample_sheet(path), path, "EPSG:2100")


def test_bad_gcp_header(campaign):
    tmp, sheet = campaign
    (tmp / "bad.txt").write_text("WGS99\n1 2 3 4 5 photo.jpg\n")
    assert "bad.txt, line 1: bad header" in problems(sheet(row(tmp, gcp="bad.txt")))


def test_all_problems_reported_together(campaign):
    tmp, sheet = campaign
    message = problems(sheet(row(tmp, image="no.jpg"), row(tmp, facade="f2", survey="no.csv")), crs="EPSG:0")
    assert message.startswith("4 input problem(s)")  # crs, image, survey, no GCPs for no.jpg


def test_parse_corners_order():
    corners = parse_corners(CORNERS)
    assert corners.shape == (4, 2)
    assert parse_corners("") is None


def test_facade_wildcard_pattern_takes_valid_ids_and_no_reserved_folder():
    pattern = re.compile(facade_id_regex())
    for good in ("historic_front", "b-12", "models2", "campaign_a", "Training-1"):
        assert pattern.fullmatch(good), good
    for bad in (*RESERVED_IDS, "a/b", "x.y", "", "campaign/photo"):
        assert not pattern.fullmatch(bad), bad
    assert pattern.match("campaign/historic/photo.jpg") is None  # results/campaign/... is never a facade's


def test_row_files_and_sheet_files_agree():
    sheet = pd.DataFrame(
        [
            {"facade": "a", "image": "p1.jpg; p2.jpg", "survey": "s.csv", "gcp": "g.txt", "stereo_image": "", "reference_mesh": "m.ply"},
            {"facade": "b", "image": "q.jpg", "survey": "t.csv", "gcp": "h.txt", "stereo_image": "q_r.jpg", "reference_mesh": ""},
        ]
    )
    assert row_files(sheet.iloc[0]) == {"images": ["p1.jpg", "p2.jpg"], "survey": "s.csv", "gcp": "g.txt", "reference_mesh": "m.ply"}
    assert sheet_files(sheet) == ["p1.jpg", "p2.jpg", "s.csv", "g.txt", "m.ply", "q.jpg", "t.csv", "h.txt", "q_r.jpg"]


def test_memory_request_grows_with_the_photos(tmp_path):
    Image.new("RGB", (2048, 1536)).save(tmp_path / "small.png")
    Image.new("RGB", (8000, 6000)).save(tmp_path / "large.jpg")
    assert photo_memory_mb([tmp_path / "small.png"]) == 750  # the floor
    large = photo_memory_mb([tmp_path / "large.jpg"])
    assert large == int(np.ceil(1.5 * (100 + 14 * 48.0))) and large > 698  # 698 MB measured in rectify
    assert photo_memory_mb([tmp_path / "large.jpg", tmp_path / "small.png"]) > large
    assert photo_memory_mb([tmp_path / "not_yet.jpg"]) == 750
