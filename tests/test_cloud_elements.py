"""Labelled clouds (PLY read back exactly, by plyfile and open3d), element instances and protrusions."""

import logging

import cv2
import numpy as np
import pytest
from scipy import ndimage

from facade3d.classes import ETRIMS
from facade3d.cloud import labelled_cloud, read_cloud_ply, write_cloud_ply
from facade3d.elements import back_face_depth, class_min_area_px, elements_table, find_elements, survey_protrusions, with_protrusions

WINDOW, DOOR, BUILDING = ETRIMS.index("window"), ETRIMS.index("door"), ETRIMS.index("building")


def drawn_labels():
    labels = np.full((120, 160), BUILDING, np.uint8)
    labels[20:50, 20:45] = WINDOW
    labels[20:50, 100:125] = WINDOW
    cv2.rectangle(labels, (65, 70), (94, 119), DOOR, -1)
    cv2.circle(labels, (80, 70), 15, DOOR, -1)  # arched door
    labels[5:7, 5:7] = WINDOW  # a speck, below the minimum area
    return labels


def plane_points(labels, recess):
    """A wall 10 m ahead (z), openings `recess` m behind it; pixel = 5 cm."""
    v, u = np.mgrid[0 : labels.shape[0], 0 : labels.shape[1]]
    z = np.where(labels == BUILDING, 10.0, 10.0 + recess(labels))
    return np.stack([(u - 80) * 0.05, (v - 60) * 0.05, z], axis=-1)


def test_instances_rectangles_and_an_arch():
    elements, instances = find_elements(drawn_labels(), ETRIMS)
    assert [e.cls for e in elements] == ["door", "window", "window"] or sorted(e.cls for e in elements) == ["door", "window", "window"]
    windows = [e for e in elements if e.cls == "window"]
    assert all(e.rectangular for e in windows) and all(abs(e.rect[2] * e.rect[3] - 750) < 80 for e in windows)
    door = next(e for e in elements if e.cls == "door")
    assert not door.rectangular and len(door.polygon) > 6
    assert set(np.unique(instances)) == {0, 1, 2, 3}


def test_a_row_of_doors_the_segmentation_bridged_is_cut_into_its_doors():
    labels = np.full((80, 130), BUILDING, np.uint8)
    for left, height in ((10, 50), (40, 45), (70, 55), (100, 50)):  # garage doors 24 px wide, piers 6 px
        labels[78 - height : 78, left : left + 24] = DOOR
    labels[70:78, 34:40] = DOOR  # the pier between the first two read as door at the bottom
    labels[74:78, 64:70] = DOOR
    labels[60:78:3, 94:100] = DOOR  # a ragged pier, joined at the bottom
    labels[77, 94:100] = DOOR
    assert len(find_elements(labels, ETRIMS, valley=None)[0]) == 1
    doors, instances = find_elements(labels, ETRIMS)
    assert [round(e.rect[0]) for e in sorted(doors, key=lambda e: e.rect[0])] == pytest.approx([23, 52, 82, 112], abs=3)
    assert (instances[:, 10:34] > 0).all(axis=1).sum() == 50 and not instances[74:78, 64:70].any()  # the bridge is no door's


def test_a_door_smaller_than_any_door_is_no_element_where_the_scale_is_known():
    labels = drawn_labels()
    labels[100:112, 10:20] = DOOR  # 10 x 12 px: a shadow at the foot of the wall, 0.3 m^2 at 5 cm a pixel
    smallest = class_min_area_px({"door": 0.5}, (0.05, 0.05))
    assert smallest == {"door": 200} and class_min_area_px({"door": 0.5}, None) == {}
    assert sorted(e.cls for e in find_elements(labels, ETRIMS)[0]) == ["door", "door", "window", "window"]
    elements, instances = find_elements(labels, ETRIMS, class_min_area_px=smallest)
    assert sorted(e.cls for e in elements) == ["door", "window", "window"]  # the arched door (1 900 px) stays
    assert not instances[100:112, 10:20].any()  # its pixels are no element's: wall to the later stages


def test_convex_and_ragged_openings_are_not_cut():
    elements, _ = find_elements(drawn_labels(), ETRIMS)  # an arched door among rectangles
    assert len(elements) == 3
    labels = np.full((80, 80), BUILDING, np.uint8)
    labels[10:50, 20:50] = WINDOW
    labels[14:46, 14:16] = WINDOW  # a shutter's edge, a sliver beside the window, joined by a row
    labels[30, 16:20] = WINDOW
    labels[60:75, 10:70] = DOOR
    labels[60:63, 30:36] = BUILDING  # a notch in a wide door's top
    assert [e.cls for e in find_elements(labels, ETRIMS)[0]] == ["window", "door"]


def test_a_thin_blob_keeps_a_polygon_outline():
    labels = np.full((40, 60), ETRIMS.index("building"), np.uint8)
    labels[10, 5:45] = ETRIMS.index("window")  # one pixel high, 40 long
    elements, _ = find_elements(labels, ETRIMS, min_area_px=30)
    assert len(elements) == 1 and len(elements[0].polygon) >= 3


def test_protrusions_are_exact_on_planes():
    labels = drawn_labels()
    recess = {WINDOW: 0.52, DOOR: 1.75}
    points = plane_points(labels, lambda lab: np.vectorize(lambda c: recess.get(c, 0.0))(lab))
    elements, instances = find_elements(labels, ETRIMS)
    measured = with_protrusions(elements, instances, points, labels == BUILDING, band_px=4)
    for e in measured:
        assert e.protrusion_m == pytest.approx(recess[ETRIMS.index(e.cls)], abs=1e-6)
    table = elements_table("f", measured, (0.05, 0.05), labels.shape, "mean")
    assert set(table.columns) >= {"element", "class", "polygon_px", "area_px", "area_m2", "protrusion_m", "s_min_m", "t_max_m"}
    first = table[table["element"] == "window_1"].iloc[0] if (table["element"] == "window_1").any() else table.iloc[0]
    assert first["area_m2"] > 0


def test_cloud_ply_round_trip(tmp_path):
    import open3d as o3d
    from plyfile import PlyData

    labels = drawn_labels()
    points = plane_points(labels, lambda lab: 0.5 * (lab != BUILDING))
    points[0, :3] = np.nan  # sky: no point
    elements, instances = find_elements(labels, ETRIMS)
    cloud = labelled_cloud(points, labels, instances, ETRIMS)
    assert len(cloud) == labels.size - 3
    write_cloud_ply(tmp_path / "c.ply", cloud, ["frame camera"])
    back = read_cloud_ply(tmp_path / "c.ply")
    for name in cloud.dtype.names:
        assert np.array_equal(back[name], cloud[name]), name
    stored = PlyData.read(str(tmp_path / "c.ply"))["vertex"].data.dtype.names  # what CloudCompare keeps: scalar_* properties
    assert stored == ("x", "y", "z", "red", "green", "blue", "scalar_class", "scalar_instance", "scalar_u", "scalar_v")
    o3d_cloud = o3d.io.read_point_cloud(str(tmp_path / "c.ply"))
    assert len(o3d_cloud.points) == len(cloud) and o3d_cloud.has_colors()
    assert np.allclose(np.asarray(o3d_cloud.points), np.column_stack([cloud["x"], cloud["y"], cloud["z"]]))


def test_clouds_written_with_plain_property_names_still_read(tmp_path):
    from plyfile import PlyData, PlyElement

    from facade3d.errors import InputError

    plain = np.zeros(2, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("class", "u1"), ("hollow", "u1")])
    plain["class"], plain["hollow"] = [WINDOW, DOOR], [0, 1]
    PlyData([PlyElement.describe(plain, "vertex")]).write(str(tmp_path / "old.ply"))
    back = read_cloud_ply(tmp_path / "old.ply")
    assert list(back["class"]) == [WINDOW, DOOR] and list(back["hollow"]) == [0, 1]
    both = np.zeros(1, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("class", "u1"), ("scalar_class", "u1")])
    PlyData([PlyElement.describe(both, "vertex")]).write(str(tmp_path / "both.ply"))
    with pytest.raises(InputError, match="class appear both plain and as scalar_"):
        read_cloud_ply(tmp_path / "both.ply")


def registered_cloud():
    """Three registered points (local metres), their photo colours and origin, as the register rule writes them."""
    from facade3d.cloud import VERTEX
    from facade3d.crs import LocalOrigin

    cloud = np.zeros(3, dtype=VERTEX + [("feature", "i4"), ("hollow", "u1")])
    cloud["x"], cloud["y"], cloud["z"] = [0.0, 12.3456, 99.9], [0.0, 7.25, 30.0], [0.5, 1.0, 20.0]
    cloud["class"] = [ETRIMS.index("building"), ETRIMS.index("window"), ETRIMS.index("sky")]
    cloud["red"], cloud["instance"], cloud["hollow"], cloud["feature"] = [255, 10, 0], [0, 3, 0], [0, 1, 0], [2, 0, 5]
    photo = np.array([[200, 180, 160], [30, 40, 50], [120, 130, 255]], np.uint8)
    return cloud, photo, LocalOrigin((502000.0, 3931000.0, 0.0))


def test_las_keeps_absolute_coordinates_to_the_millimetre(tmp_path):
    import laspy

    from facade3d.cloud import write_cloud_las
    from facade3d.crs import parse_crs

    cloud, photo, origin = registered_cloud()
    write_cloud_las(tmp_path / "c.las", cloud, ETRIMS, origin, parse_crs("EPSG:2100"), photo)
    las = laspy.read(tmp_path / "c.las")
    assert np.allclose(las.x, 502000.0 + cloud["x"].astype(np.float64), atol=6e-4) and np.allclose(
        las.y, 3931000.0 + cloud["y"].astype(np.float64), atol=6e-4
    )
    assert list(las.classification) == [6, 6, 1] and list(las["facade_class"]) == list(cloud["class"]) and list(las["hollow"]) == [0, 1, 0]
    assert las.header.parse_crs().to_epsg() == 2100


def test_las_has_what_las_readers_check(tmp_path):
    import laspy

    from facade3d.cloud import write_cloud_las
    from facade3d.crs import parse_crs

    cloud, photo, origin = registered_cloud()
    write_cloud_las(tmp_path / "c.las", cloud, ETRIMS, origin, parse_crs("EPSG:2100"), photo)
    las = laspy.read(tmp_path / "c.las")
    header = las.header
    assert list(las.return_number) == [1, 1, 1] and list(las.number_of_returns) == [1, 1, 1]
    assert list(header.number_of_points_by_return) == [3] + [0] * 14 and header.point_count == 3
    assert np.array_equal(
        np.column_stack([las.red, las.green, las.blue]), photo.astype(np.uint16) * 257
    )  # the photo, not the class palette
    statistics = {s.name.decode(): (s.min.tolist(), s.max.tolist()) for s in header.vlrs.get("ExtraBytesVlr")[0].extra_bytes_structs}
    assert statistics == {
        "facade_class": ([int(cloud["class"].min())], [int(cloud["class"].max())]),
        "instance": ([0], [3]),
        "feature": ([0], [5]),
        "hollow": ([0], [1]),
    }
    assert header.global_encoding.wkt
    (wkt_record,) = header.vlrs.get("WktCoordinateSystemVlr")
    assert wkt_record.string.startswith('PROJCS["GGRS87 / Greek Grid"') and 'AUTHORITY["EPSG","2100"]' in wkt_record.string  # WKT1
    assert not header.vlrs.get("GeoKeyDirectoryVlr")


def test_las_refuses_colours_that_are_not_one_per_point(tmp_path):
    from facade3d.cloud import write_cloud_las
    from facade3d.crs import parse_crs

    cloud, photo, origin = registered_cloud()
    with pytest.raises(ValueError, match=r"photo colours must be \(3, 3\) uint8"):
        write_cloud_las(tmp_path / "c.las", cloud, ETRIMS, origin, parse_crs("EPSG:2100"), photo[:2])
    with pytest.raises(ValueError, match="no point"):
        write_cloud_las(tmp_path / "c.las", cloud[:0], ETRIMS, origin, parse_crs("EPSG:2100"), photo[:0])
    assert not (tmp_path / "c.las").exists()


def test_las_reads_in_pdal(tmp_path):
    """PDAL reads the header as QGIS does: LAS 1.4, the WKT CRS, single returns (Debian 13 packages no PDAL: skipped there)."""
    import json
    import shutil
    import subprocess

    from facade3d.cloud import write_cloud_las
    from facade3d.crs import parse_crs

    if shutil.which("pdal") is None:
        pytest.skip("pdal is not installed (Debian 13 has no pdal package; conda-forge has one)")
    cloud, photo, origin = registered_cloud()
    write_cloud_las(tmp_path / "c.las", cloud, ETRIMS, origin, parse_crs("EPSG:2100"), photo)

    def pdal_info(option):
        return json.loads(
            subprocess.run(["pdal", "info", option, str(tmp_path / "c.las")], check=True, capture_output=True, text=True, timeout=60).stdout
        )

    metadata = pdal_info("--metadata")["metadata"]
    assert metadata["count"] == 3 and metadata["minor_version"] == 4 and metadata["global_encoding"] & 16
    assert "GGRS87" in metadata["spatialreference"]
    by_name = {s["name"]: s for s in pdal_info("--stats")["stats"]["statistic"]}
    assert by_name["ReturnNumber"]["minimum"] == by_name["ReturnNumber"]["maximum"] == 1
    assert by_name["facade_class"]["maximum"] == int(cloud["class"].max())


# In-memory checks of every part of elements.py (find_elements, back_face_depth, with_protrusions,
# survey_protrusions, elements_table): what the mutation run of the module asks of its tests.
def test_instances_are_numbered_windows_first_in_raster_order_with_their_rectangles():
    labels = np.full((60, 80), BUILDING, np.uint8)
    labels[40:50, 5:25] = DOOR  # 20 x 10, numbered after the windows though it comes first in no order
    labels[30:40, 60:70] = WINDOW  # lower window: second in raster order
    labels[5:15, 40:60] = WINDOW  # upper window: first
    elements, instances = find_elements(labels, ETRIMS)
    assert [(e.instance, e.cls, e.name) for e in elements] == [(1, "window", "window_1"), (2, "window", "window_2"), (3, "door", "door_3")]
    upper = elements[0]
    assert upper.area_px == 200 and upper.rectangular is True and isinstance(upper.rect[0], float)
    assert sorted(upper.rect[2:4]) == [9.0, 19.0] and upper.rect[:2] == (49.5, 9.5)  # pixel centres: 19 x 9 apart
    assert upper.polygon.dtype == np.float64 and sorted(map(tuple, upper.polygon.tolist())) == [(40, 5), (40, 14), (59, 5), (59, 14)]
    upper_mask = np.zeros(labels.shape, bool)
    upper_mask[5:15, 40:60] = True
    assert np.array_equal(instances == 1, upper_mask)
    assert instances.dtype == np.int32 and set(np.unique(instances)) == {0, 1, 2, 3} and (instances == 3).sum() == 200
    only_doors, _ = find_elements(labels, ETRIMS, classes=("door",))
    assert [(e.instance, e.cls) for e in only_doors] == [(1, "door")]
    with pytest.raises(ValueError, match=r"^labels must be \(h, w\), got \(60, 80, 1\)$"):
        find_elements(labels[..., None], ETRIMS)


def test_the_minimum_area_and_the_rectangle_share():
    labels = np.full((40, 60), BUILDING, np.uint8)
    labels[5:8, 5:15] = WINDOW  # 30 pixels: kept at the default minimum
    labels[20:23, 5:14] = WINDOW  # 27: dropped
    assert [e.area_px for e in find_elements(labels, ETRIMS)[0]] == [30]
    assert [e.area_px for e in find_elements(labels, ETRIMS, min_area_px=27)[0]] == [30, 27]
    holed = np.full((40, 60), BUILDING, np.uint8)
    holed[10:20, 20:40] = WINDOW  # 200 pixels in its rectangle
    holed[14:16, 25:30] = BUILDING  # a 10-pixel hole: 190 = 95 % of the rectangle, still rectangular
    (element,) = find_elements(holed, ETRIMS)[0]
    assert element.area_px == 190 and element.rectangular is True
    holed[14:16, 30] = BUILDING  # 188: below 95 %
    assert find_elements(holed, ETRIMS)[0][0].rectangular is False


def test_a_blob_one_pixel_high_takes_its_rectangle_as_outline():
    labels = np.full((20, 60), BUILDING, np.uint8)
    labels[10, 5:45] = WINDOW
    (element,) = find_elements(labels, ETRIMS)[0]
    box = cv2.boxPoints(((element.rect[0], element.rect[1]), (element.rect[2], element.rect[3]), element.rect[4]))
    assert element.polygon.shape == (4, 2) and element.polygon.dtype == np.float64 and np.allclose(element.polygon, box)


def test_back_face_depth_is_the_densest_centimetre_and_its_spread():
    rng = np.random.default_rng(7)
    back = rng.normal(0.52, 0.004, 400)
    reveals = rng.uniform(0.0, 0.5, 300)  # between the wall and the back face: they neither form the mode nor pull it
    value, spread = back_face_depth(np.concatenate([reveals, back]))
    assert value == pytest.approx(0.52, abs=0.001) and spread == pytest.approx(0.004, rel=0.2)
    assert back_face_depth([0.3] * 5) == (0.3, 0.0)
    far = np.concatenate([np.full(50, 0.10), np.full(20, 0.135), np.full(30, 0.2)])  # 3.5 cm from the mode: not near it
    assert back_face_depth(far) == (0.10, 0.0)
    near = np.concatenate([np.full(50, 0.10), np.full(20, 0.125), np.full(30, 0.2)])  # 2.5 cm: near it, pulls the median
    assert back_face_depth(near)[0] == pytest.approx(0.10) and back_face_depth(np.append(near, [0.125] * 40))[0] == pytest.approx(0.125)


def recessed(labels, depths):
    """Wall points 10 m ahead with each element class's recess; pixel = 5 cm."""
    return plane_points(labels, lambda lab: np.vectorize(lambda c: depths.get(c, 0.0))(lab))


def test_protrusion_methods_band_and_hollow_openings(caplog):
    labels = drawn_labels()
    elements, instances = find_elements(labels, ETRIMS)
    wall = labels == BUILDING
    points = recessed(labels, {WINDOW: 0.52, DOOR: 2.5})  # the door deeper than hollow_depth_m: a room behind it
    rng = np.random.default_rng(0)
    points[..., 2] += np.where(labels == WINDOW, rng.normal(0, 0.01, labels.shape), 0.0)
    by = {e.name: e for e in with_protrusions(elements, instances, points, wall, band_px=3)}
    door = next(e for e in by.values() if e.cls == "door")
    window = next(e for e in by.values() if e.cls == "window")
    door_distance = points[instances == door.instance][:, 2] - 10.0
    assert door.protrusion_m == pytest.approx(2.5) and door.spread_m == pytest.approx(float(np.std(door_distance)), abs=1e-9)
    assert window.protrusion_m == pytest.approx(0.52, abs=0.003) and 0.005 < window.spread_m < 0.015
    assert window.depth_protrusion_m == window.protrusion_m and window.source == "depth"
    band = ndimage.binary_dilation(instances == window.instance, iterations=3) & (instances == 0) & wall
    assert window.wall_points == int(band.sum())
    for method, reduce in (("median", np.median), ("mean", np.mean)):
        got = {e.name: e for e in with_protrusions(elements, instances, points, wall, band_px=3, method=method)}[window.name]
        distance = points[instances == window.instance][:, 2] - 10.0
        assert got.protrusion_m == pytest.approx(float(reduce(distance)), abs=1e-9)
        assert got.spread_m == pytest.approx(float(np.std(distance)), abs=1e-9)
    deep = {e.name: e for e in with_protrusions(elements, instances, points, wall, band_px=3, hollow_depth_m=3.0)}
    assert deep[door.name].spread_m < 1e-6  # 2.5 m is not hollow now: the back face's spread, not the std of every point
    # the wall's normal points away from the camera whichever way the fit returns it
    flipped = points.copy()
    flipped[..., 2] *= -1  # the scene behind the camera: the wall at z = -10, openings further back
    assert {e.name: e for e in with_protrusions(elements, instances, flipped, wall, band_px=3)}[door.name].protrusion_m == pytest.approx(
        2.5
    )
    with pytest.raises(ValueError, match=r"^protrusion method 'deepest' is not one of back_face, median, mean$"):
        with_protrusions(elements, instances, points, wall, method="deepest")
    sky = points.copy()
    sky[instances == window.instance] = np.nan
    with caplog.at_level(logging.WARNING, logger="facade3d.elements"):
        kept = {e.name: e for e in with_protrusions(elements, instances, sky, wall, band_px=3)}[window.name]
    assert np.isnan(kept.protrusion_m) and kept.wall_points == 0
    assert f"{window.name}: too few points for a protrusion (0 inside, {int(band.sum())} wall)" in caplog.messages


def test_a_band_of_too_few_wall_points_leaves_the_protrusion_unknown():
    labels = np.full((20, 20), BUILDING, np.uint8)
    labels[5:15, 5:15] = WINDOW
    elements, instances = find_elements(labels, ETRIMS)
    points = recessed(labels, {WINDOW: 0.4})
    wall = np.zeros(labels.shape, bool)
    wall[4, 5:7] = True  # two wall points in the band
    assert np.isnan(with_protrusions(elements, instances, points, wall, band_px=1)[0].protrusion_m)
    wall[5, 4] = True  # three, not on one line: a plane
    assert with_protrusions(elements, instances, points, wall, band_px=1)[0].protrusion_m == pytest.approx(0.4)
    inside = np.zeros(labels.shape, bool)
    inside[5, 5:8] = True  # three points inside
    few = np.where((labels == WINDOW)[..., None] & ~inside[..., None], np.nan, points)
    assert with_protrusions(elements, instances, few, labels == BUILDING, band_px=1)[0].protrusion_m == pytest.approx(0.4)
    few[5, 7] = np.nan
    assert np.isnan(with_protrusions(elements, instances, few, labels == BUILDING, band_px=1)[0].protrusion_m)


class FlatPlane:
    """A wall plane z = 10 (camera frame); signed distance positive towards the camera."""

    def signed_distance(self, points):
        return 10.0 - np.asarray(points)[:, 2]


class Pinhole:
    """Projection through f = 20 px per metre at 1 m, centre (80, 60): the grid of drawn_labels() at 10 m, 5 cm a pixel."""

    def project(self, points):
        points = np.asarray(points, dtype=np.float64)
        return points[:, :2] / points[:, 2:3] * 200.0 + [80.0, 60.0], points[:, 2]


class SameGrid:
    reference = "front.jpg"

    def from_photo(self, photo, pixels):
        assert photo == "front.jpg"
        return np.asarray(pixels)


def on_pixel(u, v, depth):
    """The camera-frame point seen at grid pixel (u, v), ``depth`` m behind the wall."""
    z = 10.0 + depth
    return [(u - 80) / 200.0 * z, (v - 60) / 200.0 * z, z]


def test_survey_points_on_a_back_face_give_the_protrusion():
    labels = drawn_labels()
    elements, instances = find_elements(labels, ETRIMS)
    window = next(e for e in elements if e.cls == "window" and e.rect[0] < 50)  # the left one, columns 20-44
    survey = np.array(
        [
            on_pixel(30, 30, 0.40),  # inside the left window, behind the wall
            on_pixel(32, 35, 0.44),
            on_pixel(46, 30, 0.45),  # two pixels right of it: within the default 2-pixel growth
            on_pixel(47, 30, 0.9),  # three: beyond it
            on_pixel(49, 30, 9.0),  # beyond it
            on_pixel(30, 40, 0.01),  # less than min_depth_m behind the wall: a point on the wall
            on_pixel(35, 40, 3.5),  # more than max_depth_m behind
            on_pixel(300, 40, 0.4),  # off the grid
            on_pixel(-300, 40, 0.4),
            on_pixel(30, 400, 0.4),
            on_pixel(30, -400, 0.4),
            on_pixel(160, 30, 0.4),  # one past the last column
            on_pixel(30, 120, 0.4),  # one past the last row
        ]
    )
    codes = np.array(["opening"] * len(survey))
    out = survey_protrusions(elements, instances, SameGrid(), Pinhole(), [FlatPlane()], survey, codes)
    got = next(e for e in out if e.instance == window.instance)
    assert got.protrusion_m == pytest.approx(0.44) and got.source == "survey"
    assert got.spread_m == pytest.approx(1.4826 * 0.01) and np.isnan(got.depth_protrusion_m)  # the depth's estimate kept
    assert [e.source for e in out if e.instance != window.instance] == ["depth", "depth"]
    assert next(
        e
        for e in survey_protrusions(elements, instances, SameGrid(), Pinhole(), [FlatPlane()], survey, codes, band_px=1)
        if e.instance == window.instance
    ).protrusion_m == pytest.approx(0.42)
    only = survey_protrusions(
        elements, instances, SameGrid(), Pinhole(), [FlatPlane()], survey[:2], codes[:2], min_depth_m=0.41, max_depth_m=0.45
    )
    assert next(e for e in only if e.instance == window.instance).protrusion_m == pytest.approx(0.44)
    exact = np.array([on_pixel(30, 30, 0.40)])
    depth = float(FlatPlane().signed_distance(exact)[0] * -1)
    bounded = survey_protrusions(
        elements, instances, SameGrid(), Pinhole(), [FlatPlane()], exact, codes[:1], min_depth_m=depth, max_depth_m=depth
    )
    assert next(e for e in bounded if e.instance == window.instance).source == "survey"  # the bounds are inclusive
    walls = np.array(["wall"] * len(codes))
    assert survey_protrusions(elements, instances, SameGrid(), Pinhole(), [FlatPlane()], survey, walls) is elements
    assert survey_protrusions(elements, instances, SameGrid(), Pinhole(), [], survey, codes) is elements
    ledges = survey_protrusions(
        elements, instances, SameGrid(), Pinhole(), [FlatPlane()], survey, np.array(["ledge"] * len(survey)), ("ledge",)
    )
    assert next(e for e in ledges if e.instance == window.instance).source == "survey"
    behind_camera = survey * [1, 1, -1]
    assert all(
        e.source == "depth" for e in survey_protrusions(elements, instances, SameGrid(), Pinhole(), [FlatPlane()], behind_camera, codes)
    )


def test_survey_points_take_the_nearest_of_several_walls():
    labels = drawn_labels()
    elements, instances = find_elements(labels, ETRIMS)

    class Far:
        def signed_distance(self, points):
            return 30.0 - np.asarray(points)[:, 2]

    survey = np.array([on_pixel(30, 30, 0.40)])
    out = survey_protrusions(elements, instances, SameGrid(), Pinhole(), [Far(), FlatPlane()], survey, np.array(["opening"]))
    assert [e.protrusion_m for e in out if e.source == "survey"] == [pytest.approx(0.40)]


def test_elements_table_rows_extents_and_hollow():
    labels = np.full((60, 80), BUILDING, np.uint8)
    labels[10:20, 40:60] = WINDOW  # columns 40-59, rows 10-19
    elements, instances = find_elements(labels, ETRIMS)
    measured = with_protrusions(elements, instances, recessed(labels, {WINDOW: 2.5}), labels == BUILDING, band_px=2)
    table = elements_table("f1", measured, (0.05, 0.1), labels.shape, "back_face")
    assert list(table.columns) == [
        "facade", "element", "class", "instance", "cx_px", "cy_px", "width_px", "height_px", "angle_deg", "rectangular",
        "polygon_px", "area_px", "area_m2", "s_min_m", "s_max_m", "t_min_m", "t_max_m", "protrusion_m", "protrusion_method",
        "protrusion_source", "protrusion_spread_m", "depth_protrusion_m", "wall_points", "hollow",
    ]  # fmt: skip
    row = table.iloc[0].to_dict()
    assert {k: row[k] for k in ("facade", "element", "class", "instance", "cx_px", "cy_px", "area_px", "rectangular")} == {
        "facade": "f1", "element": "window_1", "class": "window", "instance": 1, "cx_px": 49.5, "cy_px": 14.5, "area_px": 200,
        "rectangular": True,
    }  # fmt: skip
    assert sorted([row["width_px"], row["height_px"]]) == [9.0, 19.0] and row["angle_deg"] in (0.0, 90.0, -90.0)
    assert sorted(row["polygon_px"].split(";")) == ["40,10", "40,19", "59,10", "59,19"]
    # pixel (i, j) covers [i, i + 1] x metres from the left and rows from the top; t up from the bottom edge
    assert (row["area_m2"], row["s_min_m"], row["s_max_m"], row["t_min_m"], row["t_max_m"]) == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert row["protrusion_m"] == 2.5 and row["protrusion_method"] == "back_face" and row["protrusion_source"] == "depth"
    assert row["depth_protrusion_m"] == 2.5 and row["wall_points"] == measured[0].wall_points > 0 and row["hollow"] is True
    assert bool(elements_table("f1", measured, (0.05, 0.1), labels.shape, "x", hollow_depth_m=2.5).iloc[0]["hollow"]) is False
    assert (
        elements_table("f1", [measured[0].__class__(**{**measured[0].__dict__, "protrusion_m": 1.23456})], None, labels.shape, "m").iloc[0][
            "protrusion_m"
        ]
        == 1.2346
    )
    no_size = elements_table("f1", measured, None, labels.shape, "back_face").iloc[0]
    assert all(np.isnan(no_size[k]) for k in ("area_m2", "s_min_m", "s_max_m", "t_min_m", "t_max_m"))
    assert list(elements_table("f1", [], None, labels.shape, "m").columns) == list(table.columns)
    odd = measured[0].__class__(**{**measured[0].__dict__, "rect": (1.23456, 2.34567, 3.45678, 4.56789, 5.67891)})
    assert elements_table("f1", [odd], None, labels.shape, "m").iloc[0][
        ["cx_px", "cy_px", "width_px", "height_px", "angle_deg"]
    ].tolist() == [1.23, 2.35, 3.46, 4.57, 5.68]
    spread = measured[0].__class__(**{**measured[0].__dict__, "spread_m": 0.123456, "depth_protrusion_m": 0.654321})
    got = elements_table("f1", [spread], (0.0123456, 0.0123457), labels.shape, "m").iloc[0]
    assert (got["protrusion_spread_m"], got["depth_protrusion_m"], got["area_m2"]) == (0.1235, 0.6543, 0.0305)
    # columns 40-59 and rows 10-19 of 60: s over [40, 60] pixels, t over [60 - 20, 60 - 10], to 0.1 mm
    assert (got["s_min_m"], got["s_max_m"], got["t_min_m"], got["t_max_m"]) == (0.4938, 0.7407, 0.4938, 0.6173)


def test_outlines_specks_triangles_and_arches():
    labels = drawn_labels()
    assert len(find_elements(labels, ETRIMS, min_area_px=0)[0]) == 4  # the 2 x 2 speck too, nothing more
    triangle = np.full((40, 40), BUILDING, np.uint8)
    cv2.fillPoly(triangle, [np.array([[5, 5], [30, 5], [5, 30]])], int(WINDOW))
    (element,) = find_elements(triangle, ETRIMS)[0]
    assert len(element.polygon) == 3 and element.rectangular is False  # three corners: an outline, not a box
    door = next(e for e in find_elements(labels, ETRIMS)[0] if e.cls == "door")
    contours, _ = cv2.findContours((labels == DOOR).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    outline = contours[0][:, 0, :].astype(np.float64)
    closed = np.vstack([door.polygon, door.polygon[:1]])
    a, b = closed[:-1], closed[1:]  # the polygon's edges, the closing one included
    t = np.clip(np.einsum("ekd,ed->ek", outline[None] - a[:, None], b - a) / ((b - a) ** 2).sum(axis=1)[:, None], 0, 1)
    gap = np.linalg.norm(outline[None] - (a[:, None] + t[..., None] * (b - a)[:, None]), axis=2).min(axis=0)
    assert len(door.polygon) < len(outline) and gap.max() <= 1.0 and gap.max() > 0.5  # simplified to within one pixel


def test_protrusion_defaults_a_near_wall_and_every_element_after_a_short_one(caplog):
    labels = drawn_labels()
    elements, instances = find_elements(labels, ETRIMS)
    wall = labels == BUILDING
    rng = np.random.default_rng(3)
    points = recessed(labels, {WINDOW: 0.52, DOOR: 2.5})
    window_1 = instances == 1
    reveal = window_1 & (np.arange(labels.shape[1]) < 28)[None, :]  # its left third: reveals between wall and back face
    points[..., 2] += np.where(labels == DOOR, rng.normal(0, 0.02, labels.shape), 0.0)
    points[reveal, 2] = 10.0 + rng.uniform(0.0, 0.5, reveal.sum())
    out = with_protrusions(elements, instances, points, wall)  # band 6, back face, hollow beyond 2 m
    by = {e.instance: e for e in out}
    distance = points[window_1][:, 2] - 10.0
    assert by[1].protrusion_m == pytest.approx(0.52, abs=1e-6) and by[1].protrusion_m - np.mean(distance) > 0.05
    band = ndimage.binary_dilation(window_1, iterations=6) & (instances == 0) & wall
    assert by[1].wall_points == int(band.sum())
    door = next(e for e in out if e.cls == "door")
    door_distance = points[instances == door.instance][:, 2] - 10.0
    assert door.spread_m == pytest.approx(float(np.std(door_distance)), abs=1e-9) and door.spread_m > 0.015  # hollow: std
    at = float(np.median(door_distance))
    edge = {e.instance: e for e in with_protrusions(elements, instances, points, wall, hollow_depth_m=at)}[door.instance]
    assert edge.spread_m < 0.9 * door.spread_m  # exactly at hollow_depth_m: still a back face
    near = recessed(labels, {WINDOW: 0.3})
    near[..., 2] *= 0.05  # the wall 0.5 m ahead, the window 1.5 cm behind it
    assert with_protrusions(elements, instances, near, wall)[0].protrusion_m == pytest.approx(0.015, abs=1e-6)
    sky = points.copy()
    sky[window_1] = np.nan
    with caplog.at_level(logging.WARNING, logger="facade3d.elements"):
        after = with_protrusions(elements, instances, sky, wall)
    assert [e.instance for e in after] == [1, 2, 3] and np.isnan(after[0].protrusion_m) and np.isfinite(after[1].protrusion_m)


def test_back_face_depth_of_float32_distances_is_the_float64_one():
    rng = np.random.default_rng(9)
    distance = np.concatenate([rng.normal(0.4, 0.005, 301), rng.uniform(0, 0.4, 200)]).astype(np.float32)
    assert back_face_depth(distance) == back_face_depth(distance.astype(np.float64))


def test_survey_points_at_the_grid_edges_close_to_the_camera_and_logged(caplog):
    labels = np.full((40, 60), BUILDING, np.uint8)
    labels[0:10, 0:10] = WINDOW  # in the top left corner
    labels[20:30, 30:40] = WINDOW
    elements, instances = find_elements(labels, ETRIMS)

    class Near:
        def signed_distance(self, points):
            return 0.5 - np.asarray(points)[:, 2]  # a wall 0.5 m ahead

    survey = np.array([[(0 - 80) / 200.0 * 0.9, (5 - 60) / 200.0 * 0.9, 0.9], [(5 - 80) / 200.0 * 0.9, (0 - 60) / 200.0 * 0.9, 0.9]])
    with caplog.at_level(logging.INFO, logger="facade3d.elements"):
        out = survey_protrusions(elements, instances, SameGrid(), Pinhole(), [Near()], survey, np.array(["opening"] * 2))
    assert out[0].source == "survey" and out[0].protrusion_m == pytest.approx(0.4) and out[1].source == "depth"
    assert caplog.messages == ["window_1: back face from 2 survey point(s): 0.400 m (depth source: nan m)"]
    across = np.array([on_pixel(35, 25, 0.6)])  # column 35, row 25: in the second window only
    swapped = survey_protrusions(elements, instances, SameGrid(), Pinhole(), [FlatPlane()], across, np.array(["opening"]))
    assert [e.source for e in swapped] == ["depth", "survey"]
