"""CRS parsing, local origins, the pinhole camera and the class schemes."""

import numpy as np
import pytest
from PIL import Image

from facade3d.camera import PinholeCamera
from facade3d.classes import ETRIMS
from facade3d.crs import LocalOrigin, crs_label, geographic_position, parse_crs
from facade3d.exchange import read_exif_focal_px, write_jpeg


def test_parse_crs_accepts_codes_and_proj_strings():
    assert crs_label(parse_crs("EPSG:2100")) == "EPSG:2100"
    assert parse_crs("+proj=utm +zone=35 +datum=WGS84").is_projected


def test_parse_crs_rejects_unknown():
    with pytest.raises(ValueError, match="unknown CRS 'EPSG:999999'"):
        parse_crs("EPSG:999999")


def test_demo_origin_is_in_chania():
    lon, lat = geographic_position(parse_crs("EPSG:2100"), 502012.35, 3931044.80)
    assert lon == pytest.approx(24.02, abs=0.02)
    assert lat == pytest.approx(35.52, abs=0.02)


def test_local_origin_keeps_millimetres_in_float32():
    points = np.array([[502012.3456, 3931044.8012, 4.2]])
    origin = LocalOrigin.around(points)
    assert origin.offset == (502000.0, 3931000.0, 0.0)
    local32 = origin.to_local(points).astype(np.float32)
    assert np.abs(origin.to_campaign(local32) - points).max() < 1e-5
    assert np.abs(points.astype(np.float32).astype(np.float64) - points).max() > 1e-3


def test_camera_project_back_project_round_trip():
    camera = PinholeCamera.look_at([0, -10, 1.6], [0, 0, 3], 640, 480, 500.0)
    points = np.array([[0.0, 0.0, 3.0], [2.0, 1.0, 5.0], [-3.0, 2.0, 0.5]])
    pixels, depth = camera.project(points)
    assert pixels[0] == pytest.approx([319.5, 239.5])
    assert np.allclose(camera.back_project(pixels, depth), points)


def test_camera_rays_match_projection():
    camera = PinholeCamera.look_at([1, -8, 2], [0, 0, 2.5], 64, 48, 50.0)
    directions, scale = camera.pixel_rays()
    point = camera.center + 7.0 * directions[10, 20]
    pixel, depth = camera.project(point[None, :])
    assert pixel[0] == pytest.approx([20, 10])
    assert depth[0] == pytest.approx(7.0 * scale[10, 20])


def test_exif_focal_length_is_the_same_for_a_photo_stored_upright(tmp_path):
    landscape, portrait = tmp_path / "landscape.jpg", tmp_path / "portrait.jpg"
    write_jpeg(landscape, np.zeros((400, 600, 3), np.uint8), focal_px=720.0)
    write_jpeg(portrait, np.zeros((600, 400, 3), np.uint8), focal_px=720.0)
    assert read_exif_focal_px(portrait) == pytest.approx(read_exif_focal_px(landscape))
    assert read_exif_focal_px(portrait) == pytest.approx(720.0, rel=0.02)  # the 35 mm equivalent is whole millimetres


def test_exif_focal_length_from_the_focal_plane_resolution(tmp_path):
    """A DSLR writes no 35 mm equivalent: 50 mm on a 36 mm sensor 600 px wide is 833.3 px."""
    exif = Image.Exif()
    details = exif.get_ifd(0x8769)
    details[0x920A] = 50.0
    details[0xA20E] = 600 / (36 / 25.4)  # pixels per inch
    details[0xA210] = 2
    Image.fromarray(np.zeros((400, 600, 3), np.uint8)).save(tmp_path / "dslr.jpg", exif=exif)
    assert read_exif_focal_px(tmp_path / "dslr.jpg") == pytest.approx(50 / 36 * 600, rel=1e-3)
    Image.fromarray(np.zeros((400, 600, 3), np.uint8)).save(tmp_path / "bare.jpg")
    assert read_exif_focal_px(tmp_path / "bare.jpg") is None


def test_camera_rejects_bad_rotation():
    with pytest.raises(ValueError, match="orthonormal"):
        PinholeCamera(10, 10, 5.0, 4.5, 4.5, np.eye(3) * 2, np.zeros(3))


def test_etrims_palette_and_index():
    assert ETRIMS.index("window") == 8
    assert tuple(ETRIMS.colorize(np.array([[1]]))[0, 0]) == (128, 0, 0)
    with pytest.raises(ValueError, match="no class 'tower'"):
        ETRIMS.index("tower")
    with pytest.raises(ValueError, match="outside scheme"):
        ETRIMS.colorize(np.array([[9]]))
