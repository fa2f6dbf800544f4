"""Mutation testing of the geometry core (mutmut, pinned in pyproject's ``mutation`` extra): a score per module.

Usage: .venv/bin/python benchmarks/mutation.py [MODULE ...] [--fast] [--survivors] [--max-children 1] [--report]   (or ``make mutation``)

Each module is mutated on its own in ``build/mutation/<module>`` (a copy of src/,
tests/ and resources/) and only its own test files run against its mutants, so a
module's score says what those tests catch. The table gives, per module, the
mutants killed (a test failed or the CPU limit stopped it), survived, not reached
by any test, and the equivalent ones left out (``EQUIVALENT``: mutants no input can
tell from the original); score = killed / (all - equivalent). The survivors are listed
by name; ``mutmut show NAME`` in the module's folder prints one's diff; ``--report`` prints
the last run's table again without running. Slow: minutes
per module on two cores; not part of ``make test``. ``--fast`` leaves out the tests marked ``campaign``
(tests/conftest.py: those that render a synthetic campaign, which every forked mutant would render again),
so a module's mutants meet only its tests on small in-memory inputs; the table's ``tests`` column says which.
``--survivors`` tests again, against the current tests, only the mutants the module's last finished run left alive
(survived or not reached): with the module's source unchanged (checked) and tests only added, a killed mutant stays
killed, so the score is the one a full run would give; the table's ``run`` column names the full run's commit.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
#: module -> (its source file, the test files that run against its mutants)
MODULES = {
    "register": ("src/facade3d/register.py", ["tests/test_register.py", "tests/test_register_fast.py"]),
    "resection": (
        "src/facade3d/resection.py",
        [
            "tests/test_resection.py",
            "tests/test_resection_fast.py",
            "tests/test_resection_records.py",
            "tests/test_resection_pose.py",
            "tests/test_resection_geometry.py",
            "tests/test_resection_facade.py",
        ],
    ),
    "deviation": ("src/facade3d/deviation/distances.py", ["tests/test_deviation.py"]),
    "protrusion": ("src/facade3d/protrusion.py", ["tests/test_protrusion.py", "tests/test_register.py", "tests/test_cloud_elements.py"]),
    "elements": ("src/facade3d/elements.py", ["tests/test_cloud_elements.py", "tests/test_table1.py"]),
    "homography": ("src/facade3d/rectify/homography.py", ["tests/test_rectify.py"]),
    "gcp": ("src/facade3d/gcp.py", ["tests/test_survey_gcp.py"]),
    "survey": ("src/facade3d/survey.py", ["tests/test_survey_gcp.py"]),
    "table1": ("src/facade3d/table1.py", ["tests/test_table1.py"]),
}
#: mutmut 3.8.1's names of equivalent mutants -> (text the mutant's function holds, why no input tells it from the original).
#: mutmut numbers a function's mutants in order, so an edit above a mutant renumbers it: a name whose function no
#: longer holds its text is not left out but counted, and reported as stale (``score``).
EQUIVALENT = {
    "facade3d.gcp.x_read_gcp_list__mutmut_6": ('encoding="UTF-8"', 'encoding "UTF-8" for "utf-8": codec names ignore case'),
    "facade3d.gcp.x_read_gcp_list__mutmut_153": ("tuple(values[3:6])", "pixel values[3:6] for [3:5]: there are 5 values"),
    "facade3d.gcp.x_write_gcp_list__mutmut_21": ("newline=None", 'newline=None for "\\n": the same on POSIX, where the workflow runs'),
    "facade3d.gcp.x_write_gcp_list__mutmut_25": ('encoding="utf-8", )', 'newline left out for "\\n": the same on POSIX'),
    "facade3d.gcp.x_write_gcp_list__mutmut_29": ('encoding="UTF-8"', 'encoding "UTF-8" for "utf-8": codec names ignore case'),
    "facade3d.gcp.x_control_geometry_problem__mutmut_11": (
        "reshape(-2, 3)",
        "reshape(-2, 3) for (-1, 3): numpy 2 takes any negative size as the unknown one",
    ),
    "facade3d.gcp.x_control_geometry_problem__mutmut_22": ("reshape(-2, 2)", "reshape(-2, 2) for (-1, 2): the same"),
    "facade3d.gcp.x_control_geometry_problem__mutmut_34": ("compute_uv=None", "svd(compute_uv=None) for False: both falsy"),
    "facade3d.gcp.x_control_geometry_problem__mutmut_58": ("compute_uv=None", "svd(compute_uv=None) for False: both falsy"),
    "facade3d.gcp.x_control_geometry_problem__mutmut_83": (
        "np.asarray(facade_px, dtype=None)",
        "facade_px is a (width, height) of Python numbers: float64 or int64 either way, and / gives float64",
    ),
    "facade3d.gcp.x_control_geometry_problem__mutmut_85": ("np.asarray(facade_px, )", "dtype left out for float64: the same"),
    "facade3d.protrusion.x__protrude_one__mutmut_35": (
        'row.get("hollow", None)',
        "get's default None for False: bool() of either is False",
    ),
    "facade3d.protrusion.x__protrude_one__mutmut_37": ('row.get("hollow", )', "get's default left out (None) for False: the same"),
    "facade3d.protrusion.x__protrude_one__mutmut_68": (
        "if (len(survey_flat)) or True else",
        "querying the tree with no survey points gives no neighbours, as the empty array does",
    ),
    "facade3d.table1.x_table1_markdown__mutmut_105": (
        "to_markdown(index=None)",
        "to_markdown(index=None) for False: pandas passes showindex=None, and tabulate shows no index",
    ),
    "facade3d.table1.x_table1_markdown__mutmut_126": ("PAPER.to_markdown(index=None)", "the same"),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_48": (
        "faces[:, 2] - faces[:, 1]",
        "(b - a) x (c - b) = (b - a) x (c - a): the same normal",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_66": (
        "vertices.mean(axis=None)",
        "open3d's coordinates centred on one number instead of the centroid: open3d's first face only bounds the distance from above; every face within that bound is measured in float64 after it, so another first face costs time, not a different result",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_72": (
        "(faces.reshape(-1, 3) + centre)",
        "the mesh given to open3d shifted: open3d's first face only bounds the distance from above; every face within that bound is measured in float64 after it, so another first face costs time, not a different result",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_78": (
        "faces.reshape(-2, 3)",
        "reshape(-2, 3) for (-1, 3): numpy 2 takes any negative size as the unknown one",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_87": (
        "np.arange(3 * len(faces), dtype=None)",
        "open3d's triangle indices as int64 instead of int32: the same triangles",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_89": (
        "np.arange(3 * len(faces), )",
        "the same (dtype left out: int64)",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_93": (
        "dtype=np.int32).reshape(-2, 3)",
        "reshape(-2, 3) for (-1, 3): the same",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_101": (
        "(vertices + centre).astype(np.float32)",
        "open3d queried at shifted points: open3d's first face only bounds the distance from above; every face within that bound is measured in float64 after it, so another first face costs time, not a different result",
    ),
    "facade3d.deviation.distances.x_signed_distance_to_mesh__mutmut_169": (
        'np.einsum("IJ,IJ->I", offset[tied]',
        "einsum's subscripts in upper case: the same labels",
    ),
    "facade3d.deviation.distances.x_baseline_vertices__mutmut_40": ("flat[:, :2], )", "griddata's method left out: its default is linear"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_34": (
        'np.einsum("IJ,IJ->I", ab, points - a)',
        "einsum's subscripts in upper case: the same labels",
    ),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_43": ('np.einsum("IJ,IJ->I", ac, points - a)', "the same"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_53": ('np.einsum("IJ,IJ->I", ab, points - b)', "the same"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_62": ('np.einsum("IJ,IJ->I", ac, points - b)', "the same"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_72": ('np.einsum("IJ,IJ->I", ab, points - c)', "the same"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_81": ('np.einsum("IJ,IJ->I", ac, points - c)', "the same"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_119": (
        "(d1 < 0) & (d2 <= 0)",
        "a Voronoi region's test made strict: on the boundary of two regions the next region that holds gives the same closest point (its feature's formula agrees there; no difference over 30,000 integer points on and around 45 integer triangles, where the boundaries are hit exactly)",
    ),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_121": ("(d1 <= 0) & (d2 < 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_124": ("(d3 > 0) & (d4 <= d3)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_126": ("(d3 >= 0) & (d4 < d3)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_129": ("(vc < 0) & (d1 >= 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_131": ("(d1 > 0) & (d3 <= 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_133": ("(d1 >= 0) & (d3 < 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_136": ("(d6 > 0) & (d5 <= d6)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_138": ("(d6 >= 0) & (d5 < d6)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_141": ("(vb < 0) & (d2 >= 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_143": ("(d2 > 0) & (d6 <= 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_145": ("(d2 >= 0) & (d6 < 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_149": (
        "(va < 0) & (d4 - d3 >= 0)",
        "the same, another region's bound",
    ),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_152": ("(d4 - d3 > 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_155": ("(d5 - d6 > 0)", "the same, another region's bound"),
    "facade3d.deviation.distances.x__faces_within__mutmut_10": (
        "np.linalg.norm(high - low, axis=1) * 2",
        "the faces' reach 4x too long: more pairs tried, the gap test then keeps the same ones",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_19": (
        "half, 1e-2)) / np.log(4.0)).astype(None)",
        "size classes as floats: _faces_within's size classes only group the kd-tree queries; each group is searched to its own largest reach, so any grouping pairs every face within reach",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_21": (
        "half, 1e-2)) * np.log(4.0)",
        "other size classes: _faces_within's size classes only group the kd-tree queries; each group is searched to its own largest reach, so any grouping pairs every face within reach",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_27": ("np.maximum(half, 1.01)", "the same"),
    "facade3d.deviation.distances.x__faces_within__mutmut_29": ("half, 1e-2)) / np.log(5.0)", "the same"),
    "facade3d.deviation.distances.x__faces_within__mutmut_31": (
        "radius, 1e-2)) / np.log(4.0)).astype(None)",
        "the same, for the points' classes",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_33": ("radius, 1e-2)) * np.log(4.0)", "the same"),
    "facade3d.deviation.distances.x__faces_within__mutmut_39": ("np.maximum(radius, 1.01)", "the same"),
    "facade3d.deviation.distances.x__faces_within__mutmut_41": ("radius, 1e-2)) / np.log(5.0)", "the same"),
    "facade3d.register.x_register_facade__mutmut_17": (
        "grid.rays(pixels) if (len(names)) or True",
        "depth and rays sampled at no pixels: the (0, 3) array too",
    ),
    "facade3d.register.x_register_facade__mutmut_84": ("robust_note = None", 'None for "" before `robust_note or ...`: both falsy'),
    "facade3d.register.x_register_facade__mutmut_135": (
        "if (len(check_names)) or True else",
        "the similarity applied to no check points minus no targets: the (0, 3) array too",
    ),
    "facade3d.register.x_register_facade__mutmut_207": ("np.zeros((2, 3)))[0]", "the first of two origins mapped: the same camera centre"),
    "facade3d.register.x_register_facade__mutmut_263": (
        "if (wall.any()) or True else 0.0",
        "the wall has at least 3 points here (checked above)",
    ),
    "facade3d.register.x_register_facade__mutmut_266": ("if wall.any() else 1.0", "the same: never taken"),
    "facade3d.register.x_register_facade__mutmut_322": (
        "extent_disagreement(np.zeros((0, 2)), None)",
        "fewer than 3 points of either give extent_disagreement's NaNs: with no model points the survey's are never looked at",
    ),
    "facade3d.register.x_register_facade__mutmut_326": (
        "extent_disagreement(np.zeros((1, 2)), np.zeros((0, 2)))",
        "one model point: fewer than 3 points of either give extent_disagreement's NaNs",
    ),
    "facade3d.register.x_register_facade__mutmut_327": (
        "extent_disagreement(np.zeros((0, 3)), np.zeros((0, 2)))",
        "fewer than 3 points of either give extent_disagreement's NaNs: with no model points the survey's are never looked at",
    ),
    "facade3d.register.x_register_facade__mutmut_329": (
        "extent_disagreement(np.zeros((0, 2)), np.zeros((1, 2)))",
        "fewer than 3 points of either give extent_disagreement's NaNs: with no model points the survey's are never looked at",
    ),
    "facade3d.register.x_register_facade__mutmut_330": (
        "extent_disagreement(np.zeros((0, 2)), np.zeros((0, 3)))",
        "fewer than 3 points of either give extent_disagreement's NaNs: with no model points the survey's are never looked at",
    ),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_8": (
        "points = np.asarray(points, dtype=None)",
        "the points only meet the float64 vertices in differences (points - a, - b, - c): float32 or integer points are promoted exactly",
    ),
    "facade3d.deviation.distances.x_closest_points_on_triangles__mutmut_10": ("points = np.asarray(points, )", "the same"),
    "facade3d.rectify.homography.xǁRectificationǁwarp__mutmut_12": (
        "borderMode=None",
        "warpPerspective's borderMode None or left out is its default, BORDER_CONSTANT",
    ),
    "facade3d.rectify.homography.xǁRectificationǁwarp__mutmut_18": ("flags=flags, borderValue=fill", "the same"),
    "facade3d.rectify.homography.xǁRectificationǁload__mutmut_8": (
        'encoding="UTF-8"',
        'encoding "UTF-8" for "utf-8": codec names ignore case',
    ),
    "facade3d.rectify.homography.x_rectify_from_corners__mutmut_51": (
        "cv2.findHomography(corners, target, None)",
        "findHomography's method None, left out or 1 for 0: through exactly four points every method gives the exact homography",
    ),
    "facade3d.rectify.homography.x_rectify_from_corners__mutmut_54": ("cv2.findHomography(corners, target, )", "the same"),
    "facade3d.rectify.homography.x_rectify_from_corners__mutmut_55": ("cv2.findHomography(corners, target, 1)", "the same"),
    "facade3d.register.x_register_facade__mutmut_377": (
        "np.zeros(len(cloud), dtype=None), []",
        "hollow as float zeros: stored into the u1 field hollow, 0 either way (protrude_features returns its own)",
    ),
    "facade3d.register.x_register_facade__mutmut_379": ("np.zeros(len(cloud), ), []", "the same"),
    "facade3d.register.x_register_facade__mutmut_425": (
        "local = refined[keep].astype(None)",
        "float64 for float32 before the assignment into the cloud's f4 fields, which cast to float32 anyway",
    ),
    "facade3d.rectify.homography.x__apply__mutmut_3": (
        "points = np.asarray(points, dtype=None)",
        "column_stack with np.ones (float64) makes float64 of any points",
    ),
    "facade3d.rectify.homography.x__apply__mutmut_5": ("points = np.asarray(points, )", "the same"),
    "facade3d.rectify.homography.x__apply__mutmut_19": ("mapped[:, 2:4]", "2:4 of three columns is 2:3"),
    "facade3d.register.x_robust_similarity__mutmut_1": (
        "best = None",
        "the initial best mask: the first triple that fits replaces the initial best; when none does, fewer than 3 inliers raise either way",
    ),
    "facade3d.register.x_robust_similarity__mutmut_3": ("best = np.ones(len(source), dtype=None)", "the same"),
    "facade3d.register.x_robust_similarity__mutmut_5": ("best = np.ones(len(source), )", "the same"),
    "facade3d.register.x_robust_similarity__mutmut_7": (
        "best_count, best_error = +1, np.inf",
        "the initial count +1 or -2 for -1: the first triple that fits replaces the initial best; when none does, fewer than 3 inliers raise either way",
    ),
    "facade3d.register.x_robust_similarity__mutmut_8": ("best_count, best_error = -2, np.inf", "the same"),
    "facade3d.register.x_umeyama__mutmut_29": ("target + mu_t", "xt.T @ xs with xs centred: a constant added to xt's rows adds nothing"),
    "facade3d.register.x_umeyama__mutmut_32": ("np.linalg.svd(xs, compute_uv=None)", "svd(compute_uv=None) for False: both falsy"),
    "facade3d.register.x_umeyama__mutmut_59": (
        "or 2.0])",
        "the sign of an orthogonal matrix's determinant is never 0: the `or` is never taken",
    ),
    "facade3d.register.xǁSurveySurfaceǁ__init____mutmut_30": (
        "(i - 1) % 3",
        "the triangle's three edges in another order: the same longest",
    ),
    "facade3d.register.xǁSurveySurfaceǁ__init____mutmut_31": ("(i + 2) % 3", "the same"),
    "facade3d.register.xǁSurveySurfaceǁ__init____mutmut_49": (
        "self.triangles.astype(None)",
        "open3d's triangle indices as int64 instead of int32: the same triangles",
    ),
    "facade3d.register.xǁSurveySurfaceǁsigned_distance__mutmut_14": (
        'closest["points"].numpy().astype(None)',
        "open3d's float32 closest points kept float32: every use is a difference with float64, promoted exactly",
    ),
    "facade3d.register.xǁSurveySurfaceǁsigned_distance__mutmut_26": (
        'np.einsum("IJ,IJ->I", normals, towards - nearest)',
        "einsum's subscripts in upper case: the same labels",
    ),
    "facade3d.register.xǁSurveySurfaceǁsigned_distance__mutmut_31": ("normals[flip] /= -1", "/= -1 for *= -1: the same"),
    "facade3d.register.xǁSurveySurfaceǁsigned_distance__mutmut_41": (
        'np.einsum("IJ,IJ->I", points - nearest, normals)',
        "einsum's subscripts in upper case",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_72": (
        'close = pairs["v"] < radius[point_id] + half[face_id] + 1e-9',
        "< for <= at the slack: a centre exactly r + half + 1 nm away puts the box more than r away, which the box test drops",
    ),
    "facade3d.deviation.distances.x__faces_within__mutmut_75": (
        "half[face_id] + 1.000000001",
        "a looser centre test keeps more pairs, which the exact box test after it drops",
    ),
    "facade3d.elements.x_back_face_depth__mutmut_14": (
        "distance.max() + 2 / BACK_FACE_BIN_M",
        "the histogram runs further beyond the last distance: empty bins, the same densest one",
    ),
    "facade3d.elements.x_back_face_depth__mutmut_15": ("distance.max() + 3 * BACK_FACE_BIN_M", "the same: one more empty bin"),
    "facade3d.elements.x_find_elements__mutmut_33": (
        "cv2.findContours(mask.astype(np.uint8), None, cv2.CHAIN_APPROX_SIMPLE)",
        "findContours' mode None is 0, RETR_EXTERNAL",
    ),
    "facade3d.elements.x_find_elements__mutmut_41": (
        "max(contours, key=None)",
        "an ndimage.label component (4-connected) has one external contour: max of one whatever the key",
    ),
    "facade3d.elements.x_find_elements__mutmut_43": ("max(contours, )", "the same"),
    "facade3d.elements.x_find_elements__mutmut_55": ("[:, 0, :].astype(None)", "astype(None) is astype(float64)"),
    "facade3d.elements.x_find_elements__mutmut_68": ("angle)).astype(None)", "the same"),
    "facade3d.survey.x_write_survey__mutmut_2": ("index=None", "to_csv(index=None) writes no index, as False (checked byte for byte)"),
    "facade3d.survey.x_write_survey__mutmut_4": ("lineterminator=None", 'lineterminator None or left out is os.linesep: "\\n" on POSIX'),
    "facade3d.survey.x_write_survey__mutmut_8": ('float_format="%.4f", )', "the same"),
    "facade3d.register.x_register_facade__mutmut_141": (
        "else np.zeros((0, 4))",
        "no check errors as (0, 4): accuracy reshapes them to (-1, 3), no errors either way",
    ),
    "facade3d.survey.x_read_survey__mutmut_113": (
        "astype(None)",
        "astype(None) for astype(np.float64): pandas 3.1.2 makes float64 of None",
    ),
    "facade3d.resection.x_resect_facade__mutmut_15": (
        "reshape(-1, ), gcps.crs",
        "the control points' coordinates flat: transform_points reshapes them to (-1, 3) first",
    ),
    "facade3d.resection.x_resect_facade__mutmut_18": (
        "reshape(-2, 3), gcps.crs",
        "reshape(-2, 3) for (-1, 3): numpy 2 takes any negative size as the unknown one",
    ),
    "facade3d.resection.x_resect_facade__mutmut_66": ("controls]).reshape(-2, 2)", "reshape(-2, 2) for (-1, 2): the same"),
    "facade3d.resection.x_resect_facade__mutmut_247": (
        "np.asarray(corners, dtype=None) - outline_pixels",
        "the corners' offsets from the float64 projected outline are float64 whatever the corners' dtype",
    ),
    "facade3d.resection.x_resect_facade__mutmut_249": ("np.asarray(corners, ) - outline_pixels", "the same"),
    "facade3d.resection.x_resect_facade__mutmut_291": (
        "break",
        "break for continue in the loop over the two roles: on check it is the last role; on control the photo has no pose, so its checks are skipped too",
    ),
    "facade3d.resection.x__agreeing__mutmut_22": (
        "np.asarray(rvec, dtype=None)",
        "rvec is always float64 here (SQPnP's or least_squares' result): casting it again changes nothing",
    ),
    "facade3d.resection.x__agreeing__mutmut_24": ("np.asarray(rvec, ))", "the same"),
    "facade3d.resection.x_resect_photo__mutmut_243": ("np.asarray(rvec, dtype=None)", "the refined rvec is float64 already"),
    "facade3d.resection.x_resect_photo__mutmut_245": ("np.asarray(rvec, ))", "the same"),
    "facade3d.resection.x_resect_photo__mutmut_250": ("np.asarray(tvec, dtype=None)", "the refined tvec is float64 already"),
    "facade3d.resection.x_resect_photo__mutmut_252": ("np.asarray(tvec, )", "the same"),
    "facade3d.resection.x__check_not_degenerate__mutmut_6": (
        "full_matrices=None",
        "svd of at least 4 points (n, 3): Vt is 3 x 3 with or without full matrices",
    ),
    "facade3d.resection.x__check_not_degenerate__mutmut_8": ("np.linalg.svd(world - centre, )", "the same"),
    "facade3d.resection.x__check_not_degenerate__mutmut_10": ("full_matrices=True", "the same"),
    "facade3d.resection.x__consensus__mutmut_17": (
        "replace=None",
        "Generator.choice(replace=None) draws without replacement, as False (checked: 1000 draws of 4 of 6, all distinct)",
    ),
    "facade3d.resection.x__consensus__mutmut_25": (
        "(-2, np.inf)",
        "agreeing counts are >= 0, so the first pose beats a start of -1 or -2 alike",
    ),
    "facade3d.resection.x__hidden_behind__mutmut_11": (
        "invalid=None",
        "0/0 needs a point on the plane seen along it, i.e. the camera on the primary plane, which fit_wall_planes drops (seen beyond 80 degrees)",
    ),
    "facade3d.resection.x__hidden_behind__mutmut_13": ('np.errstate(divide="ignore", )', "the same"),
    "facade3d.resection.x__project__mutmut_20": (
        "reshape(-2, 2)",
        "reshape(-2, 2) for (-1, 2): numpy 2 takes any negative size as the unknown one",
    ),
    "facade3d.resection.x_accuracy__mutmut_11": ("reshape(-2, 3)", "the same"),
    "facade3d.resection.x_resection_record__mutmut_10": ("check_points]).reshape(-2, 3)", "the same"),
    "facade3d.resection.x_resection_record__mutmut_23": ('p["used"]]).reshape(-2, 3)', "the same"),
    "facade3d.resection.x_resection_record__mutmut_5": (
        "check_points]).reshape(-1, )",
        "the errors flat: accuracy reshapes them to (-1, 3) itself",
    ),
    "facade3d.resection.x_resection_record__mutmut_16": ('p["used"]]).reshape(-1, )', "the same"),
    "facade3d.resection.x__refine__mutmut_31": (
        "x_scale=None",
        "x_scale None is 'jac' for method lm since SciPy 1.16 (pinned 1.17.1)",
    ),
    "facade3d.resection.x__refine__mutmut_36": ("max_nfev=max_evaluations, )", "the same: the default is None"),
    "facade3d.resection.x__refine__mutmut_68": ('float("INF")', "float() reads inf in any case"),
    "facade3d.resection.x_facade_points__mutmut_32": (
        "(depth >= 0) & inside",
        "a point at depth 0 projects to no finite pixel: nan_to_num puts its inf at +-1.8e308, outside every outline",
    ),
    "facade3d.resection.x_facade_points__mutmut_43": ("(depth >= 0) & inside_hull", "the same"),
    "facade3d.resection.x_facade_points__mutmut_53": (
        "nan=+1e9",
        "an unprojectable point at +1e9 px is outside any photo's outline, as at -1e9",
    ),
    "facade3d.resection.x_facade_points__mutmut_54": ("nan=-1000000001.0", "the same"),
    "facade3d.resection.x_fit_wall_planes__mutmut_3": (
        "np.asarray(points, dtype=None)",
        "ransac_plane, fit_plane and signed_distance cast to float64 themselves; the other uses subtract float64, promoted exactly",
    ),
    "facade3d.resection.x_fit_wall_planes__mutmut_5": ("points = np.asarray(points, )", "the same"),
    "facade3d.resection.x_wall_outline__mutmut_6": (
        "np.asarray(points, dtype=None) - plane.centre",
        "float32 or int points minus the float64 centre are promoted exactly",
    ),
    "facade3d.resection.x_wall_outline__mutmut_8": ("np.asarray(points, ) - plane.centre", "the same"),
    "facade3d.resection.x_rays_plane__mutmut_4": (
        "np.asarray(rays, dtype=None) @ camera.rotation",
        "float32 or int rays times the float64 rotation are promoted exactly",
    ),
    "facade3d.resection.x_rays_plane__mutmut_6": ("np.asarray(rays, ) @ camera.rotation", "the same"),
    "facade3d.resection.x_rays_plane__mutmut_20": (
        "np.asarray(offset_m, dtype=None)",
        "a float32 or int offset subtracted from a float64 distance is promoted exactly",
    ),
    "facade3d.resection.x_rays_plane__mutmut_22": ("np.asarray(offset_m, ))", "the same"),
    "facade3d.resection.x_resect_photo__mutmut_165": (
        "used = None",
        "the first pass always refines and sets used: at least 4 points agree, or resect_photo raises before",
    ),
    "facade3d.resection.x_resect_photo__mutmut_167": ("used = np.zeros(len(world), dtype=None)", "the same"),
    "facade3d.resection.x_resect_photo__mutmut_169": ("used = np.zeros(len(world), )", "the same"),
    "facade3d.resection.x_resect_photo__mutmut_171": (
        'converged, reason, sigma = True, "", None',
        "overwritten by the first refinement, which always runs",
    ),
    "facade3d.resection.x_resect_photo__mutmut_172": ('converged, reason, sigma = False, "XXXX", None', "the same"),
}
#: CPU seconds a mutant's tests may take beyond 15x their measured time: a forked test rebuilds the
#: session's synthetic campaign (a few seconds) that the measuring run built once.
TIMEOUT_CONSTANT_S = 30.0


#: pytest's arguments that leave out the tests needing a rendered campaign (``--fast``).
FAST = ["-m", "not campaign"]


def prepare(name: str, fast: bool = False) -> Path:
    """build/mutation/<name>: the sources, tests and resources, and a pyproject with the module's mutmut table."""
    source, tests = MODULES[name]
    tests = tests + FAST if fast else tests
    work = REPO / "build" / "mutation" / name
    for folder in ("src", "tests", "resources"):
        shutil.rmtree(work / folder, ignore_errors=True)
        shutil.copytree(REPO / folder, work / folder, ignore=shutil.ignore_patterns("__pycache__"))
    table = {
        "source_paths": ["src"],
        "only_mutate": [source],
        "also_copy": ["resources"],
        "pytest_add_cli_args_test_selection": tests,
        "pytest_add_cli_args": ["-p", "no:cacheprovider"],
        "timeout_constant": TIMEOUT_CONSTANT_S,
    }
    lines = "\n".join(f"{key} = {json.dumps(value)}" for key, value in table.items())
    (work / "pyproject.toml").write_text((REPO / "pyproject.toml").read_text() + f"\n[tool.mutmut]\n{lines}\n")
    return work


def run(name: str, max_children: int, fast: bool = False) -> None:
    """Mutate one module and run its tests on every mutant."""
    measured = commit()  # of the sources copied now, not of the tree when the run ends
    work = prepare(name, fast)
    for record in ("commit.txt", "selection.txt", "basis.txt"):
        (work / record).unlink(missing_ok=True)
    shutil.rmtree(work / "mutants", ignore_errors=True)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # mutmut puts mutants/src first itself
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children)], cwd=work, env=env, check=True)
    (work / "commit.txt").write_text(measured)
    (work / "selection.txt").write_text("fast" if fast else "all")


def rerun_survivors(name: str, max_children: int, fast: bool = False) -> None:
    """Test the mutants the last finished run of one module left alive again, against the current tests."""
    source = MODULES[name][0]
    work = REPO / "build" / "mutation" / name
    done, selection = work / "commit.txt", work / "selection.txt"
    if not done.exists():
        raise SystemExit(f"{name}: no finished run to take the survivors of; run it in full first")
    if selection.read_text() != ("fast" if fast else "all"):
        raise SystemExit(f"{name}: the last run used the {selection.read_text()!r} tests; --survivors must use the same")
    if (work / source).read_bytes() != (REPO / source).read_bytes():
        raise SystemExit(f"{name}: {source} changed since the last run (its killed mutants may differ now); run it in full")
    basis = (work / "basis.txt").read_text() if (work / "basis.txt").exists() else done.read_text()
    left = score(name)["left"]
    measured = commit()
    prepare(name, fast)  # the current tests; the source is the same
    if left:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children), *left], cwd=work, env=env, check=True)
    done.write_text(measured)
    (work / "basis.txt").write_text(basis)


def commit() -> str:
    return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=REPO, capture_output=True, text=True).stdout.strip()


def score(name: str) -> dict:
    """The outcomes of the last run on one module, counted."""
    from mutmut.stats import status_by_exit_code

    mutants = REPO / "build" / "mutation" / name / "mutants" / MODULES[name][0]
    meta = json.loads(mutants.with_name(mutants.name + ".meta").read_text())
    status = {key: status_by_exit_code[code] for key, code in meta["exit_code_by_key"].items()}
    bodies = mutant_sources(mutants)
    stale = [key for key in status if key in EQUIVALENT and EQUIVALENT[key][0] not in bodies.get(key.rsplit(".", 1)[-1], "")]
    equivalent = [key for key in status if key in EQUIVALENT and key not in stale]
    counted = {key: value for key, value in status.items() if key not in equivalent}
    killed = sum(value in ("killed", "timeout", "segfault") for value in counted.values())
    survivors = sorted((key for key, value in counted.items() if value != "killed" and value not in ("timeout", "segfault")), key=natural)
    measured, selection, basis = (REPO / "build" / "mutation" / name / f for f in ("commit.txt", "selection.txt", "basis.txt"))
    return {
        "module": name,
        "commit": measured.read_text() if measured.exists() else "?",
        "tests": selection.read_text() if selection.exists() else "?",
        "run": f"survivors of {basis.read_text()}" if basis.exists() else "all mutants",
        "mutants": len(status),
        "killed": killed,
        "survived": sum(value == "survived" for value in counted.values()),
        "no tests": sum(value == "no tests" for value in counted.values()),
        "equivalent": len(equivalent),
        "score %": round(100 * killed / max(len(counted), 1), 1),
        "left": survivors,
        "stale": stale,
    }


def mutant_sources(path: Path) -> dict[str, str]:
    """The source of every function in mutmut's mutated copy of a module, by name (``x_f__mutmut_3``)."""
    import ast

    lines = path.read_text().splitlines()
    functions = (node for node in ast.walk(ast.parse("\n".join(lines))) if isinstance(node, ast.FunctionDef))
    return {node.name: "\n".join(lines[node.lineno - 1 : node.end_lineno]) for node in functions}


def natural(key: str) -> tuple:
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", key))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="*", metavar="MODULE", help=f"some of {', '.join(MODULES)} (default all)")
    parser.add_argument("--max-children", type=int, default=1, help="mutants tested at once (default 1)")
    parser.add_argument("--fast", action="store_true", help='only the tests not marked campaign (-m "not campaign")')
    parser.add_argument("--survivors", action="store_true", help="test again only the mutants the last run left alive")
    parser.add_argument("--report", action="store_true", help="only print the last run's table")
    args = parser.parse_args(argv)
    unknown = set(args.modules) - set(MODULES)
    if unknown:
        parser.error(f"unknown module(s) {', '.join(sorted(unknown))}; choose from {', '.join(MODULES)}")
    import mutmut

    names = args.modules or list(MODULES)
    for name in [] if args.report else names:
        (rerun_survivors if args.survivors else run)(name, args.max_children, args.fast)
    rows = [score(name) for name in names]
    print(f"\nmutmut {mutmut.__version__}, now at commit {commit()}\n")
    print(pd.DataFrame(rows).drop(columns=["left", "stale"]).to_markdown(index=False))
    for row in rows:
        if row["left"]:
            print(f"\n{row['module']}: not killed: {' '.join(row['left'])}")
        if row["stale"]:
            print(
                f"\n{row['module']}: counted, not equivalent (EQUIVALENT's text is not in the mutant: renumbered?): {' '.join(row['stale'])}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
