"""Automatic rectification: vanishing points, corners on a rendered facade, refusal, straightness score."""

import json

import cv2
import numpy as np
import pytest
from conftest import REPO

from facade3d.classes import ETRIMS
from facade3d.rectify.auto import (
    AutoRectificationError,
    auto_rectify,
    detect_segments,
    edge_support,
    estimate_vanishing_point,
    plausibility,
    rectangle_in_space,
    straightness_error_deg,
)
from facade3d.synth.campaign import view_camera
from facade3d.synth.render import Renderer
from facade3d.synth.scene import build_scene

IMAGE_CORNERS = np.array([[0.0, 0.0], [639.0, 0.0], [639.0, 479.0], [0.0, 479.0]])


def segments_towards(vp, rng, n=100, outlier_share=0.2, sigma_px=0.3):
    """Segments (n, 4) in a 640x480 image pointing at homogeneous vp (3,), endpoint noise sigma_px,
    the first outlier_share of them in random directions instead; and the mask of the true inliers."""
    mid = rng.uniform([0, 0], [640, 480], size=(n, 2))
    towards = vp[:2] - vp[2] * mid
    direction = towards / np.linalg.norm(towards, axis=1, keepdims=True)
    outlier = np.arange(n) < int(outlier_share * n)
    angle = rng.uniform(0, np.pi, outlier.sum())
    direction[outlier] = np.column_stack([np.cos(angle), np.sin(angle)])
    half = rng.uniform(20, 75, n)[:, None] * direction
    segments = np.hstack([mid - half, mid + half]) + rng.normal(0, sigma_px, (n, 4))
    return segments, ~outlier


def direction_error_deg(vp, truth, points):
    """Largest angle, over points (m, 2), between the directions towards two homogeneous VPs."""
    a, b = vp[:2] - vp[2] * points, truth[:2] - truth[2] * points
    cosine = np.abs(np.sum(a * b, axis=1)) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
    return np.degrees(np.arccos(np.clip(cosine, 0, 1))).max()


@pytest.mark.parametrize("truth", [np.array([300.0, -2000.0, 1.0]), np.array([0.3, 1.0, 0.0])], ids=["finite", "infinity"])
def test_vanishing_point_recovered(truth):
    rng = np.random.default_rng(7)
    segments, true_inliers = segments_towards(truth, rng)
    vp, inliers = estimate_vanishing_point(segments, np.random.default_rng(0))
    assert vp.shape == (3,) and np.isclose(np.linalg.norm(vp), 1.0)
    # seen from anywhere in the image, the estimate lies in the true VP's direction (a VP at
    # infinity is thus recovered as one at infinity, or so far that no pixel can tell)
    assert direction_error_deg(vp, truth, IMAGE_CORNERS) < 0.25  # measured 0.06 (finite), 0.04 (infinity); <= 0.15 over 30 data seeds
    assert inliers[true_inliers].mean() > 0.95 and inliers[~true_inliers].sum() <= 2


@pytest.fixture(scope="module")
def oblique_view(recipe):
    """(facade, camera, rendering) of the historic front wall seen obliquely from the left, 640x480."""
    scene = build_scene("historic", recipe["scenes"]["historic"])
    view = dict(recipe["scenes"]["historic"]["views"]["front"], eye=[0.0, 1.6, 12.0])
    camera = view_camera(scene, view, 640, 480)
    return scene.walls["front"], camera, Renderer(scene.mesh, scene.lighting, seed=1).render(camera)


def verticality_error_deg(corners, facade, camera):
    """Largest angle from vertical of the wall's true vertical edges after rectifying with corners (4, 2)."""
    width, height = np.linalg.norm(corners[1] - corners[0]), np.linalg.norm(corners[3] - corners[0])
    upright = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=np.float32)
    homography = cv2.getPerspectiveTransform(corners.astype(np.float32), upright)
    s = np.linspace(0.0, facade.width, 8)
    ends = [camera.project(facade.point(s, np.full_like(s, t)))[0] for t in (0.0, facade.height)]
    bottom, top = (cv2.perspectiveTransform(e[None], homography)[0] for e in ends)
    return np.degrees(np.arctan2(np.abs(top[:, 0] - bottom[:, 0]), np.abs(top[:, 1] - bottom[:, 1]))).max()


def test_rendered_facade_with_labels(oblique_view):
    facade, camera, rendering = oblique_view
    # the wall's foot meets grey paving with little contrast in this small render: its side scores ~0.7,
    # which with the vanishing points' 0.69 gives a confidence just under the workflow's 0.5
    result = auto_rectify(rendering.photo, rendering.labels, ETRIMS.index("building"), min_confidence=0.4)
    true_corners, _ = camera.project(facade.corners())
    assert result.corners.shape == (4, 2) and 0.4 <= result.confidence <= 1.0
    assert set(result.diagnostics["checks"]) == {"top", "right", "bottom", "left"}  # no camera or size given
    assert result.diagnostics["extent"] == "labels" and json.loads(json.dumps(result.diagnostics))
    assert verticality_error_deg(result.corners, facade, camera) < 1.0  # measured 0.06 deg
    # Measured 1.0 px at most, though two true corners lie just outside the photo (the tangent
    # lines extrapolate there); the label outline is only pixel-accurate, so allow 4 px (0.5 %
    # of the diagonal) for the VP and outline errors.
    assert np.linalg.norm(result.corners - true_corners, axis=1).max() < 4.0


def test_rendered_facade_from_segments_only(oblique_view):
    facade, camera, rendering = oblique_view
    result = auto_rectify(rendering.photo, seed=3)
    assert result.diagnostics["extent"] == "segments"
    assert verticality_error_deg(result.corners, facade, camera) < 1.0  # measured 0.06 deg
    # the extent is looser here (ground lines parallel to the wall pull the bottom down ~30 px): straightness only


def test_flat_image_asks_for_corners():
    with pytest.raises(AutoRectificationError, match="corners"):
        auto_rectify(np.full((480, 640, 3), 128, dtype=np.uint8))


def test_random_clutter_has_low_confidence():
    """Segments in random directions share no vanishing point: confidence ~0.25 (facades: ~0.7)."""
    rng = np.random.default_rng(0)
    image = np.full((480, 640, 3), 200, dtype=np.uint8)
    for start, angle, length in zip(rng.uniform([0, 0], [640, 480], (150, 2)), rng.uniform(0, np.pi, 150), rng.uniform(20, 120, 150)):
        end = start + length * np.array([np.cos(angle), np.sin(angle)])
        cv2.line(image, tuple(map(int, start)), tuple(map(int, end)), (0, 0, 0), 2)
    with pytest.raises(AutoRectificationError, match="confidence 0.[0-4]"):
        auto_rectify(image)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match=r"\(h, w, 3\) uint8 RGB, got shape \(48, 64\)"):
        auto_rectify(np.zeros((48, 64), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"labels must be \(h, w\) = \(48, 64\), got shape \(48, 63\)"):
        auto_rectify(np.zeros((48, 64, 3), dtype=np.uint8), np.zeros((48, 63)), 1)
    with pytest.raises(ValueError, match=r"\(n, 4\)"):
        estimate_vanishing_point(np.zeros((5, 3)), np.random.default_rng(0))


def grid(angle_deg):
    """White 480x480 image with a black grid of 40 px pitch rotated by angle_deg about the centre."""
    image = np.full((480, 480, 3), 255, dtype=np.uint8)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    rotate = np.array([[c, -s], [s, c]])
    for offset in np.arange(-400, 401, 40):
        for line in (np.array([[offset, -600], [offset, 600]]), np.array([[-600, offset], [600, offset]])):
            a, b = (line @ rotate.T + 240).round().astype(int)
            cv2.line(image, tuple(map(int, a)), tuple(map(int, b)), (0, 0, 0), 2, cv2.LINE_AA)
    return image


def test_straightness_error():
    assert straightness_error_deg(grid(0.0)) < 0.2
    assert straightness_error_deg(grid(10.0)) == pytest.approx(10.0, abs=0.2)


def test_hough_fallback_without_lsd(monkeypatch):
    def no_lsd(*args):
        raise AttributeError("no LSD in this OpenCV build")

    monkeypatch.setattr(cv2, "createLineSegmentDetector", no_lsd)
    assert straightness_error_deg(grid(0.0)) < 0.2
    assert straightness_error_deg(grid(10.0)) == pytest.approx(10.0, abs=0.5)


def test_rectify_view_without_corners_uses_vanishing_points(recipe):
    """Accepted where the checks hold (a generator facade of a development seed, never a benchmark's),
    refused where they do not (the demo's stone front at 640x480: its aspect ratio is 3.5 % off)."""
    from facade3d.rectify.view import rectify_view
    from facade3d.synth.campaign import read_generator, view_camera
    from facade3d.synth.render import Renderer
    from facade3d.synth.scene import build_scene
    from facade3d.synth.training import render_drawn_facades

    generator = read_generator(REPO / "resources" / "generalization_campaign.v2.yaml")
    _, _, camera, rendering, wall = next(render_drawn_facades(generator, 8001, (800, 600)))
    true_corners, _ = camera.project(wall.corners())
    rect, image = rectify_view(
        rendering.photo,
        None,
        size_m=(wall.width, wall.height),
        max_size=512,
        sources={"front.jpg": np.eye(3)},
        intrinsics=camera.intrinsics,
    )
    assert rect.method == "auto" and 0.5 <= rect.confidence <= 1.0
    assert {"aspect", "right_angle", "bottom"} <= set(rect.details["checks"])
    assert np.linalg.norm(rect.corners - true_corners, axis=1).max() < 6.0  # measured 3.3 px
    assert image.shape == (rect.height, rect.width, 3)
    with pytest.raises(ValueError, match=r"cannot check its corners without a known focal length \(focal_px or EXIF\)"):
        rectify_view(rendering.photo, None, size_m=(wall.width, wall.height), max_size=512, sources={"front.jpg": np.eye(3)})
    with pytest.raises(ValueError, match=r"without the facade's size \(width_m, height_m\) and a known focal"):
        rectify_view(rendering.photo, None, size_m=None, max_size=512, sources={"front.jpg": np.eye(3)})
    scene = build_scene("historic", recipe["scenes"]["historic"])
    camera = view_camera(scene, recipe["scenes"]["historic"]["views"]["front"], 640, 480)
    photo = Renderer(scene.mesh, scene.lighting, seed=1).render(camera).photo
    with pytest.raises(AutoRectificationError, match="not plausible .* weakest: aspect"):
        rectify_view(photo, None, size_m=(14.0, 9.0), max_size=512, sources={"front.jpg": np.eye(3)}, intrinsics=camera.intrinsics)


def test_automatic_corners_that_leave_a_control_point_off_the_facade_are_refused():
    from facade3d.rectify.view import rectify_view
    from facade3d.synth.campaign import read_generator
    from facade3d.synth.training import render_drawn_facades

    generator = read_generator(REPO / "resources" / "generalization_campaign.v2.yaml")
    _, _, camera, rendering, wall = next(render_drawn_facades(generator, 8001, (800, 600)))
    common = dict(size_m=(wall.width, wall.height), max_size=512, sources={"front.jpg": np.eye(3)}, intrinsics=camera.intrinsics)
    on_wall = {"G1": camera.project(wall.point(3.0, 4.0)[None])[0][0]}
    rect, _ = rectify_view(rendering.photo, None, wall_points=on_wall, **common)
    assert rect.method == "auto"
    with pytest.raises(ValueError, match=r"leaves the control point\(s\) G9 outside the facade it found: give the facade's corners"):
        rectify_view(rendering.photo, None, wall_points={**on_wall, "G9": np.array([2.0, 590.0])}, **common)


def test_implausible_corners_are_refused_and_plausible_ones_kept(oblique_view):
    """The checks in space: with the camera, the true corners make a right-angled rectangle of the
    wall's aspect ratio; the same corners with the foot raised by 5 % of the wall do not."""
    facade, camera, rendering = oblique_view
    true_corners, _ = camera.project(facade.corners())
    aspect, angle = rectangle_in_space(true_corners, camera.intrinsics)
    assert aspect == pytest.approx(facade.width / facade.height, rel=1e-6) and angle == pytest.approx(90.0, abs=1e-6)
    lab = cv2.cvtColor(rendering.photo, cv2.COLOR_RGB2LAB).astype(np.float32)
    segments = detect_segments(cv2.cvtColor(rendering.photo, cv2.COLOR_RGB2GRAY), 16.0)
    good = plausibility(true_corners, segments, lab, (facade.width, facade.height), camera.intrinsics)
    raised = true_corners.copy()
    raised[2:] += 0.05 * (true_corners[[1, 0]] - true_corners[2:])  # the bottom side moved up the wall
    bad = plausibility(raised, segments, lab, (facade.width, facade.height), camera.intrinsics)
    assert good["aspect"] > 0.9 and good["right_angle"] > 0.9 and bad["aspect"] < 0.1
    assert good["bottom"] > bad["bottom"]  # wall on both sides of a line on the wall


def test_edge_support_counts_the_length_segments_run_along():
    square = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]])
    segments = np.array([[0.0, 1.0, 50.0, 1.0], [101.0, 0.0, 101.0, 100.0], [0.0, 40.0, 100.0, 60.0]])
    support = edge_support(square, segments, tolerance_px=2.0)
    assert support[0] == pytest.approx(0.5, abs=0.03) and support[1] == pytest.approx(1.0, abs=0.03)
    assert support[2] == 0.0 and support[3] == 0.0  # the slanted segment is no side's
