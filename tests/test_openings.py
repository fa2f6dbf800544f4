"""Openings from the survey: outlines grouped, back faces found, and the recess's relief along each ray."""

import numpy as np

from facade3d.openings import prism_relief, surveyed_openings, surveyed_raised
from facade3d.plane import plane_axes

NORMAL = np.array([0.0, -1.0, 0.0])  # the wall y = 0 seen from y < 0; s along x, t up


def outline(s0, t0, width, height, step=0.4):
    """An opening's outline walked counter-clockwise from its bottom-left corner, a point every ``step``."""
    corners = np.array([[s0, t0], [s0 + width, t0], [s0 + width, t0 + height], [s0, t0 + height], [s0, t0]])
    ring = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = int(np.ceil(np.linalg.norm(b - a) / step))
        ring += [a + (b - a) * k / n for k in range(n)]
    return np.array([[a, 0.0, b] for a, b in ring])


def test_outlines_are_grouped_and_back_points_give_the_depth():
    first, second = outline(1.0, 1.0, 1.2, 1.8), outline(3.0, 1.0, 1.2, 1.8)
    back = np.array([[1.6, 0.9, 1.9], [1.5, 0.9, 1.5], [1.7, 0.9, 2.2]])  # 0.9 m behind the first
    points = np.vstack([first, second, back])
    codes = ["opening"] * len(points)
    found = surveyed_openings(points, codes, np.zeros(3), NORMAL)
    assert len(found) == 2
    depths = sorted((o.back_points, round(o.depth_m, 3)) for o in found if o.back_points)
    assert depths == [(3, 0.9)] and sum(np.isnan(o.depth_m) for o in found) == 1


def test_a_row_of_garage_doors_closer_than_their_outline_spacing_stays_apart():
    rings = [outline(s0, 0.0, 1.44, 2.4) for s0 in (0.3, 2.0, 3.7)]  # 0.26 m apart, outline points 0.4 m apart
    points = np.vstack(rings)
    found = surveyed_openings(points, ["opening"] * len(points), np.zeros(3), NORMAL)
    assert len(found) == 3 and [round(float(np.ptp(o.hull[:, 0])), 2) for o in found] == [1.44, 1.44, 1.44]


def test_named_outline_codes_group_by_name_whatever_their_spacing():
    corners = np.array([[0.0, 0, 0], [2.0, 0, 0], [2.0, 0, 2.5], [0.0, 0, 2.5], [3.0, 0, 0], [4.5, 0, 0], [4.5, 0, 1.2], [3.0, 0, 1.2]])
    codes = ["opening:D1"] * 4 + ["opening:W1"] * 4
    found = surveyed_openings(corners, codes, np.zeros(3), NORMAL)
    assert sorted(o.name for o in found) == ["D1", "W1"]
    assert len(surveyed_openings(corners, ["opening"] * 8, np.zeros(3), NORMAL, link_m=0.6)) == 0  # 4 lone corners each


def test_prism_relief_is_the_back_face_or_the_reveal_each_ray_meets():
    ring = outline(1.0, 1.0, 1.0, 2.0)
    opening = surveyed_openings(ring, ["opening"] * len(ring), np.zeros(3), NORMAL)[0]
    opening = type(opening)(opening.name, opening.hull, 1.5, 0)
    eye = np.array([5.0, -6.0, 1.6])  # seen from the right, at an angle
    on_wall = np.array([[1.9, 0.0, 2.0], [1.1, 0.0, 2.0]])
    direction = on_wall - eye
    relief = prism_relief(on_wall, direction, NORMAL, np.zeros(3), opening)
    # the first ray reaches the back face; the second, near the left edge going left, meets the left reveal (s = 1.0)
    along = (1.0 - 1.1) / direction[1, 0]
    assert relief[0] == 1.5 and np.isclose(relief[1], along * direction[1, 1], atol=1e-6)
    assert np.allclose(plane_axes(NORMAL), [[1, 0, 0], [0, 0, 1]])


def test_raised_features_split_where_the_survey_steps_up_or_changes_offset():
    def ledge(s0, t0, width, height, proud, rows=5):
        return [[s, -proud, t] for t in np.linspace(t0 + 0.1, t0 + height - 0.02, rows) for s in (s0 + 0.02, s0 + width - 0.02)]

    courses = ledge(0.1, 2.8, 19.8, 0.2, 0.08) + ledge(0.1, 5.9, 19.8, 0.2, 0.08)  # 20 m long, surveyed at both ends
    pilaster = ledge(4.0, 0.0, 0.4, 3.0, 0.05)
    points = np.array(courses + pilaster)
    found = surveyed_raised(points, ["ledge"] * len(points), np.zeros(3), NORMAL)
    assert [(round(f.box[2] - f.box[0], 2), round(f.proud_m, 3), f.points) for f in found] == [
        (19.76, 0.08, 10),
        (19.76, 0.08, 10),
        (0.36, 0.05, 10),
    ]
    assert found[0].contains(np.array([[10.0, 2.95], [10.0, 2.5]])).tolist() == [True, False]
