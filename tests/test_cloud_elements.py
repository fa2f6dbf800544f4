"""Labelled clouds (PLY read back exactly, by plyfile and open3d), element instances and protrusions."""

import cv2
import numpy as np
import pytest

from facade3d.classes import ETRIMS
from facade3d.cloud import labelled_cloud, read_cloud_ply, write_cloud_ply
from facade3d.elements import elements_table, find_elements, with_protrusions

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
