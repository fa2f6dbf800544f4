"""The recess depth from an opening's reveal (facade3d.reveal), on photos rendered by ray casting
through a recessed window: wall, reveal, a frame on the back face and glass."""

import numpy as np
import pytest

from facade3d.camera import PinholeCamera
from facade3d.openings import SurveyedOpening, prism_relief
from facade3d.reveal import RevealSettings, _back_face_peak, image_gradient, reveal_depth, reveal_sweep

CENTRE = np.zeros(3)
NORMAL = np.array([0.0, -1.0, 0.0])  # out of the wall, towards the cameras at y < 0; plane axes: s = x, t = z
OUTLINE = np.array([[-0.5, 2.0], [0.5, 2.0], [0.5, 3.6], [-0.5, 3.6]])  # (s, t) metres


def render(camera: PinholeCamera, depth_m: float, shades: dict, frame_m: float = 0.06, seed: int = 0) -> np.ndarray:
    """A grey photo of the wall with the opening recessed ``depth_m``: ``shades`` of wall, reveal, frame, glass."""
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    rays = np.column_stack([(u.ravel() - camera.cx) / camera.focal_px, (v.ravel() - camera.cy) / camera.focal_px, np.ones(u.size)])
    directions = rays @ camera.rotation
    hit = camera.center + ((CENTRE - camera.center) @ NORMAL / (directions @ NORMAL))[:, None] * directions
    st = np.column_stack([hit[:, 0], hit[:, 2]])
    opening = SurveyedOpening("window", OUTLINE, depth_m, 0)
    inside = opening.contains(st)
    image = np.full(u.size, float(shades["wall"]))
    relief = prism_relief(hit[inside], directions[inside], NORMAL, CENTRE, opening)
    back = relief >= depth_m - 1e-6
    footprint = hit[inside] + (relief / -(directions[inside] @ NORMAL))[:, None] * directions[inside]
    s, t = footprint[:, 0], footprint[:, 2]
    in_frame = (np.abs(s) > 0.5 - frame_m) | (t < 2.0 + frame_m) | (t > 3.6 - frame_m)
    image[np.flatnonzero(inside)] = np.where(back, np.where(in_frame, shades["frame"], shades["glass"]), shades["reveal"])
    image += np.random.default_rng(seed).normal(0, 2.0, image.size)  # sensor noise
    return np.clip(image, 0, 255).reshape(camera.height, camera.width).astype(np.float32)


def oblique() -> PinholeCamera:
    """Off to the right and below the opening: its left and top reveals show."""
    return PinholeCamera.look_at([3.5, -8.0, 1.6], [0.0, 0.0, 2.8], 800, 600, 1100.0)


def measure(camera, image, settings=RevealSettings(), prior_m=float("nan")):
    sweep = reveal_sweep(image_gradient(image), lambda pixels: pixels, camera, CENTRE, NORMAL, OUTLINE, settings)
    return None if sweep is None else reveal_depth(sweep, settings, prior_m)


@pytest.mark.parametrize("depth_m", [0.15, 0.35, 0.8, 1.5])
def test_the_reveal_gives_the_recess_depth_seen_at_an_angle(depth_m):
    camera = oblique()
    found = measure(camera, render(camera, depth_m, {"wall": 185, "reveal": 150, "frame": 225, "glass": 45}))
    assert found is not None and found.depth_m == pytest.approx(depth_m, abs=0.03)
    assert found.edges == (2 if depth_m < 1.0 else 1)  # the left and the top reveal; deeper, most of the top edge hides


def test_a_frame_like_the_reveal_does_not_pass_for_the_back_face():
    """The frame's inner edge (frame to glass) is the strongest edge; the back face begins at its outer edge,
    a weaker one a frame's width before it."""
    camera = oblique()
    image = render(camera, 0.35, {"wall": 185, "reveal": 150, "frame": 165, "glass": 40})
    assert measure(camera, image).depth_m == pytest.approx(0.35, abs=0.03)
    without_the_frame_rule = measure(camera, image, RevealSettings(frame_width_m=0.0))
    assert without_the_frame_rule.depth_m > 0.35 + 0.05  # the frame's width read as depth: what the rule prevents


def test_an_opening_seen_square_on_from_afar_gives_no_measurement():
    camera = PinholeCamera.look_at([0.0, -30.0, 2.8], [0.0, 0.0, 2.8], 800, 600, 1100.0)
    assert measure(camera, render(camera, 0.35, {"wall": 185, "reveal": 150, "frame": 225, "glass": 45})) is None


def test_a_featureless_opening_gives_no_measurement():
    camera = oblique()
    flat = render(camera, 0.35, {"wall": 150, "reveal": 150, "frame": 150, "glass": 150})
    assert measure(camera, flat) is None


def test_the_back_face_peak_is_the_strong_edge_nearest_the_prior_or_a_weaker_one_a_frame_before_it():
    depths = np.arange(0.0, 1.0, 0.01)
    shift = depths * 0.3  # metres of shift on the wall per metre of depth

    def bumps(*peaks):
        return 0.2 + sum(height * np.exp(-0.5 * ((depths - at) / 0.015) ** 2) for at, height in peaks)

    settings = RevealSettings(frame_width_m=0.12, strong_fraction=0.3, outline_tolerance_m=0.03, min_prominence=0.6)
    assert depths[_back_face_peak(bumps((0.3, 5.0), (0.7, 9.0)), shift, depths, settings)] == pytest.approx(0.3)  # glazing bar beyond
    assert depths[_back_face_peak(bumps((0.3, 1.5), (0.5, 9.0)), shift, depths, settings)] == pytest.approx(0.3)  # 6 cm frame
    assert depths[_back_face_peak(bumps((0.2, 1.5), (0.8, 9.0)), shift, depths, settings)] == pytest.approx(0.8)  # 18 cm: no frame
    # the frame's outer edge is the peak just before its inner one; a stronger one further out lies on the reveal
    assert depths[_back_face_peak(bumps((0.25, 2.5), (0.4, 1.5), (0.5, 9.0)), shift, depths, settings)] == pytest.approx(0.4)
    assert depths[_back_face_peak(bumps((0.05, 9.0), (0.6, 5.0)), shift, depths, settings)] == pytest.approx(0.6)  # the outline's own edge
    assert _back_face_peak(bumps((0.5, 0.3)), shift, depths, settings) is None  # nothing stands out
    # the depth source's estimate picks among strong edges, and the frame rule still applies to the one it picks
    assert depths[_back_face_peak(bumps((0.2, 5.0), (0.7, 9.0)), shift, depths, settings, prior_m=0.6)] == pytest.approx(0.7)
    assert depths[_back_face_peak(bumps((0.2, 5.0), (0.7, 9.0)), shift, depths, settings, prior_m=0.3)] == pytest.approx(0.2)
    assert depths[_back_face_peak(bumps((0.5, 1.5), (0.7, 9.0)), shift, depths, settings, prior_m=0.9)] == pytest.approx(0.5)


def test_peak_prominences_are_scipys():
    from scipy.signal import find_peaks

    from facade3d.reveal import peak_prominences

    rng = np.random.default_rng(3)
    for values in [rng.normal(size=200), np.round(rng.normal(size=300), 1), np.array([0.0, 2, 2, 2, 1, 3, 3, 0, 5, 0])]:
        expected, properties = find_peaks(values, prominence=0.0)
        peaks, prominence = peak_prominences(values)
        assert peaks.tolist() == expected.tolist() and np.allclose(prominence, properties["prominences"])
