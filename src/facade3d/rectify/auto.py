"""Facade corners found automatically from vanishing points, for photos given without ``corners``.

Line segments are split into near-vertical ones and the rest; RANSAC finds one
vanishing point (VP) per group. The facade's extent (the building class of a
label image, or else the span of the segments supporting the VPs) is bounded by
the two lines through each VP that touch it; their four intersections are the
corners. Pixel centres sit on integer coordinates (OpenCV convention). VPs are
homogeneous (3,) pixel coordinates of unit norm; a third coordinate ~0 means
the VP is at infinity, so nothing here divides by it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import cv2
import numpy as np

log = logging.getLogger(__name__)

VERTICAL_TOLERANCE_DEG = 30.0  # segments this close to the image vertical vote for the vertical VP
MIN_INLIERS = 8  # fewer supporting segments than this and a VP is not trusted
FULL_SUPPORT = 20  # inlier count at which a VP's support term saturates at 1
BORDER_MARGIN = 0.10  # corners may lie this fraction of the image size outside it
VP_THRESHOLD_DEG = 1.5  # RANSAC inlier angle
SEGMENT_TRIM_PERCENT = 2.0  # extent from segments: endpoints ignored at each side
EDGE_TOLERANCE = 0.002  # a segment within this share of the image diagonal supports an edge
FULL_EDGE_SUPPORT = 0.5  # an edge with segments along this share of its length is fully supported
FULL_CONTRAST = 15.0  # Lab distance (beyond the side minus inside it, from the wall colour) of a clear wall boundary
REFINE_SEARCH = 0.03  # each side is moved at most this share of the image diagonal onto its best-supported line
MAX_ANGLE_ERROR_DEG = 10.0  # sides this far from a right angle in space score 0
MAX_ASPECT_ERROR = 0.05  # an aspect ratio this far (relative) from width_m / height_m scores 0


class AutoRectificationError(ValueError):
    """The corners could not be found with enough confidence; the user must give them."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(
            f"automatic rectification failed: {reason}; give the facade's four corners in the sample sheet's "
            "`corners` column (x1,y1;x2,y2;x3,y3;x4,y4, clockwise from top-left)"
        )


@dataclass(frozen=True)
class AutoRectification:
    """Corners (4, 2) TL, TR, BR, BL in original-photo pixels; confidence in [0, 1];
    vertical_vp and horizontal_vp (3,) homogeneous; diagnostics a JSON-serialisable dict."""

    corners: np.ndarray
    confidence: float
    vertical_vp: np.ndarray
    horizontal_vp: np.ndarray
    diagnostics: dict


def detect_segments(gray: np.ndarray, min_length: float) -> np.ndarray:
    """Line segments (n, 4) float64 x1, y1, x2, y2 in pixels, at least ``min_length`` pixels long.

    gray : (h, w) image, converted to uint8 (values clipped to 0..255). Uses
    OpenCV's LSD, or HoughLinesP on Canny edges where LSD is unavailable.
    """
    gray = np.asarray(gray)
    if gray.ndim != 2:
        raise ValueError(f"gray must be (h, w), got shape {gray.shape}")
    gray = np.clip(gray, 0, 255).astype(np.uint8)
    try:
        lines = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD).detect(gray)[0]
    except (AttributeError, cv2.error):
        log.info("LSD unavailable; detecting segments with HoughLinesP")
        edges = cv2.Canny(gray, 50, 150)
        lines = cv2.HoughLinesP(edges, 1, np.pi / 360, 30, minLineLength=float(min_length), maxLineGap=3)
    segments = np.zeros((0, 4)) if lines is None else lines.reshape(-1, 4).astype(np.float64)
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    return segments[lengths >= min_length]


def _normaliser(points: np.ndarray) -> np.ndarray:
    """(3, 3) similarity taking points (n, 2) to zero mean and unit maximum radius (for conditioning)."""
    centre = points.mean(axis=0)
    scale = max(float(np.abs(points - centre).max()), 1.0)
    return np.array([[1 / scale, 0, -centre[0] / scale], [0, 1 / scale, -centre[1] / scale], [0, 0, 1]])


def _homogeneous(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points, np.ones(len(points))])


def _unit(v: np.ndarray) -> np.ndarray:
    """Homogeneous vector (3,) scaled to unit norm, sign fixed so its largest component is positive."""
    v = v / np.linalg.norm(v)
    return v if v[np.abs(v).argmax()] > 0 else -v


def _residuals_deg(vps: np.ndarray, midpoints: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Angles (k, n) in degrees between segments (unit directions (n, 2) at midpoints (n, 2)) and the
    lines joining their midpoints to each homogeneous VP of vps (k, 3); 90 where a VP sits on a midpoint."""
    towards = vps[:, None, :2] - vps[:, None, 2:] * midpoints[None]
    norm = np.linalg.norm(towards, axis=-1)
    cross = np.abs(directions[None, :, 0] * towards[..., 1] - directions[None, :, 1] * towards[..., 0])
    sine = np.divide(cross, norm, out=np.ones_like(norm), where=norm > 1e-12)
    return np.degrees(np.arcsin(np.clip(sine, 0.0, 1.0)))


def estimate_vanishing_point(
    segments: np.ndarray, rng: np.random.Generator, iterations: int = 500, threshold_deg: float = 1.5
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC vanishing point of segments (n, 4): the VP (3,) homogeneous, unit norm, and the inlier mask (n,).

    A segment is an inlier when it makes less than ``threshold_deg`` with the line
    from its midpoint to the VP. Hypotheses join two segments drawn with
    probability proportional to length and are scored by inlier length; the best
    is refined on its inliers by length-weighted least squares (smallest singular
    vector of the stacked unit-normal line equations), in coordinates centred on
    the segments and scaled to unit size.
    """
    segments = np.asarray(segments, dtype=np.float64)
    if segments.ndim != 2 or segments.shape[1] != 4:
        raise ValueError(f"segments must be (n, 4) x1, y1, x2, y2, got shape {segments.shape}")
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    if len(segments) < 2 or not np.isfinite(segments).all() or (lengths <= 0).any():
        raise ValueError(f"need at least 2 finite segments of positive length, got {len(segments)}")
    normaliser = _normaliser(segments.reshape(-1, 2))
    ends = (_homogeneous(segments.reshape(-1, 2)) @ normaliser.T).reshape(-1, 2, 3)
    midpoints = (ends[:, 0, :2] + ends[:, 1, :2]) / 2
    directions = (ends[:, 1, :2] - ends[:, 0, :2]) / (lengths[:, None] * normaliser[0, 0])
    lines = np.cross(ends[:, 0], ends[:, 1])
    lines /= np.linalg.norm(lines[:, :2], axis=1, keepdims=True)

    pairs = rng.choice(len(segments), size=(iterations, 2), p=lengths / lengths.sum())
    hypotheses = np.cross(lines[pairs[:, 0]], lines[pairs[:, 1]])
    hypotheses = hypotheses[np.linalg.norm(hypotheses, axis=1) > 1e-12]
    if len(hypotheses) == 0:
        raise ValueError("every segment drawn lies on one line: no vanishing point")
    scores = (_residuals_deg(hypotheses, midpoints, directions) < threshold_deg) @ lengths
    vp = hypotheses[np.argmax(scores)]
    for _ in range(2):  # refine, then re-select inliers around the refined VP
        inliers = _residuals_deg(vp[None], midpoints, directions)[0] < threshold_deg
        if inliers.sum() < 2:
            break
        vp = np.linalg.svd(lines[inliers] * np.sqrt(lengths[inliers])[:, None])[2][-1]
    inliers = _residuals_deg(vp[None], midpoints, directions)[0] < threshold_deg
    return _unit(np.linalg.solve(normaliser, vp)), inliers


def _vp_confidence(segments: np.ndarray, inliers: np.ndarray, vp: np.ndarray, threshold_deg: float) -> float:
    """support * share * tightness of one VP (see :func:`auto_rectify`)."""
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    midpoints = (segments[inliers, :2] + segments[inliers, 2:]) / 2
    directions = (segments[inliers, 2:] - segments[inliers, :2]) / lengths[inliers, None]
    rms = float(np.sqrt(np.mean(_residuals_deg(vp[None], midpoints, directions) ** 2)))
    support = min(1.0, inliers.sum() / FULL_SUPPORT)
    share = lengths[inliers].sum() / lengths.sum()
    return support * np.sqrt(share) * max(0.0, 1.0 - (rms / threshold_deg) ** 2)


def _bounding_lines(vp: np.ndarray, points: np.ndarray, trim_percent: float) -> np.ndarray:
    """The two lines (2, 3) through vp (3,) touching points (n, 2) on either side, ignoring
    ``trim_percent`` of the points at each side.

    Each point's line through the VP gets a pencil angle in coordinates centred on
    the points (0 = the line through their centroid), valid for finite VPs and
    VPs at infinity alike as long as the VP lies outside the points' hull.
    """
    normaliser = _normaliser(points)
    v = normaliser @ vp
    e1 = np.cross(v, [0.0, 0.0, 1.0])
    e2 = np.cross(v, e1)
    pencil = np.cross(v, _homogeneous(points) @ normaliser.T)
    angle = np.arctan2(pencil @ e2 / np.linalg.norm(e2), pencil @ e1 / np.linalg.norm(e1))
    order = np.argsort((angle + np.pi / 2) % np.pi - np.pi / 2, kind="stable")
    k = int(len(points) * trim_percent / 100)
    extremes = points[[order[k], order[len(points) - 1 - k]]]
    return np.cross(vp, _homogeneous(extremes))


def _sort_along(lines: np.ndarray, centre: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Two lines (2, 3) ordered by where they cross the line through centre (3,) homogeneous along axis (2,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(lines @ centre) / (lines[:, :2] @ axis)
    if not np.isfinite(t).all():
        raise AutoRectificationError("a bounding line runs parallel to the other direction")
    return lines[np.argsort(t)]


def _label_outline(labels: np.ndarray, building_class: int) -> np.ndarray:
    """Outline points (n, 2) of the largest connected region of ``building_class`` in labels (h, w)."""
    count, components, stats, _ = cv2.connectedComponentsWithStats((labels == building_class).astype(np.uint8), connectivity=8)
    if count < 2:
        raise AutoRectificationError(f"no pixel of class {building_class} in the labels")
    largest = (components == 1 + np.argmax(stats[1:, cv2.CC_STAT_AREA])).astype(np.uint8)
    contours, _ = cv2.findContours(largest, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return np.vstack([c.reshape(-1, 2) for c in contours]).astype(np.float64)


def _check_quadrilateral(corners: np.ndarray, width: int, height: int) -> None:
    """AutoRectificationError unless corners (4, 2) are a clockwise convex quadrilateral of some size within the image margin."""
    if not np.isfinite(corners).all():
        raise AutoRectificationError("the corners are at infinity")
    edges = np.roll(corners, -1, axis=0) - corners
    turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    area = 0.5 * np.sum(corners[:, 0] * np.roll(corners[:, 1], -1) - np.roll(corners[:, 0], -1) * corners[:, 1])
    if (turns <= 0).any() or area < 0.01 * width * height:
        raise AutoRectificationError("the corners found do not form a convex quadrilateral of useful size")
    margin = BORDER_MARGIN * max(width, height)
    if (corners < -0.5 - margin).any() or (corners[:, 0] > width - 0.5 + margin).any() or (corners[:, 1] > height - 0.5 + margin).any():
        raise AutoRectificationError(f"the corners found lie outside the image: {np.round(corners, 1).tolist()}")


def edge_support(
    corners: np.ndarray, segments: np.ndarray, tolerance_px: float, tolerance_deg: float = 2.0, step_px: float = 2.0
) -> np.ndarray:
    """Share (4,) of each edge (top, right, bottom, left of corners TL, TR, BR, BL) that image
    line segments run along: a point of the edge counts when a segment of about its direction
    (``tolerance_deg``) passes within ``tolerance_px``. A wall's true outline is drawn by its own
    contrast (roof line, corners, foot); a line through shadows or paving is not, along its length."""
    corners = np.asarray(corners, dtype=np.float64)
    starts, ends = segments[:, :2], segments[:, 2:]
    seg_dir = ends - starts
    seg_len = np.maximum(np.linalg.norm(seg_dir, axis=1), 1e-9)
    shares = np.zeros(4)
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        length = float(np.linalg.norm(b - a))
        if not np.isfinite(length) or length < 1:
            continue
        direction = (b - a) / length
        cosine = np.abs(seg_dir @ direction) / seg_len
        near = segments[cosine >= np.cos(np.radians(tolerance_deg))]
        if not len(near):
            continue
        samples = a + np.outer(np.arange(0.0, length, step_px), direction)
        p, q = near[:, :2], near[:, 2:]
        d = q - p
        t = np.clip(((samples[:, None, :] - p[None]) * d[None]).sum(axis=2) / np.maximum((d * d).sum(axis=1), 1e-9)[None], 0, 1)
        distance = np.linalg.norm(samples[:, None, :] - (p[None] + t[..., None] * d[None]), axis=2).min(axis=1)
        shares[k] = float((distance <= tolerance_px).mean())
    return shares


def _line_through(vp: np.ndarray, point: np.ndarray) -> np.ndarray:
    return np.cross(vp, np.array([point[0], point[1], 1.0]))


def _corners_of(lines: dict[str, np.ndarray]) -> np.ndarray:
    corners_h = np.cross(
        [lines["left"], lines["right"], lines["right"], lines["left"]], [lines["top"], lines["top"], lines["bottom"], lines["bottom"]]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        return corners_h[:, :2] / corners_h[:, 2:]


SIDES = {"top": (0, 1, "horizontal"), "right": (1, 2, "vertical"), "bottom": (2, 3, "horizontal"), "left": (3, 0, "vertical")}


def wall_colour(lab: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Median Lab colour (3,) inside the quadrilateral ``corners`` shrunk by a fifth about its centre: the wall's."""
    centre = corners.mean(axis=0)
    inner = np.round(centre + 0.8 * (corners - centre)).astype(np.int32)
    mask = np.zeros(lab.shape[:2], np.uint8)
    cv2.fillConvexPoly(mask, inner, 1)
    pixels = lab[mask.astype(bool)]
    return np.median(pixels, axis=0) if len(pixels) else np.full(3, np.nan)


def side_contrast(lab: np.ndarray, a: np.ndarray, b: np.ndarray, inward: np.ndarray, wall: np.ndarray, band_px: float) -> float:
    """How much the side a-b separates the wall from what is beyond it: the Lab distance from the wall
    colour of the band just outside it minus that of the band just inside (a wall's foot against
    paving scores high; a paving line below it or a board line above it, with the same on both sides, ~0)."""
    length = float(np.linalg.norm(b - a))
    if not np.isfinite(length) or length < 2:
        return -np.inf
    along = np.linspace(0.1, 0.9, max(8, int(length / 4)))
    points = a + np.outer(along, b - a)
    depths = np.linspace(0.25 * band_px, band_px, 4)

    def band(sign: float) -> np.ndarray:
        samples = (points[:, None, :] + sign * depths[None, :, None] * inward).reshape(-1, 2)
        x = np.clip(np.round(samples[:, 0]).astype(int), 0, lab.shape[1] - 1)
        y = np.clip(np.round(samples[:, 1]).astype(int), 0, lab.shape[0] - 1)
        return np.median(lab[y, x], axis=0)

    return float(np.linalg.norm(band(-1.0) - wall) - np.linalg.norm(band(1.0) - wall))


def refine_sides(
    corners: np.ndarray,
    vps: dict[str, np.ndarray],
    segments: np.ndarray,
    lab: np.ndarray,
    tolerance_px: float,
    search_px: float,
    rounds: int = 2,
) -> np.ndarray:
    """Corners whose sides, each kept through its vanishing point, are moved (up to ``search_px``) onto
    the line that best bounds the wall: supported by the image's segments along its length
    (:func:`edge_support`) and with the wall's colour inside it but not beyond it (:func:`side_contrast`).
    The extent of the segments marks the wall roughly; its outline's own edges mark it exactly."""
    lines = {side: np.cross([*corners[i], 1.0], [*corners[j], 1.0]) for side, (i, j, _) in SIDES.items()}
    band = 4 * tolerance_px
    for _ in range(rounds):
        for side, (i, j, family) in SIDES.items():
            current = _corners_of(lines)
            if not np.isfinite(current).all():
                return corners
            wall = wall_colour(lab, current)
            a, b = current[i], current[j]
            along = (b - a) / max(np.linalg.norm(b - a), 1e-9)
            normal = np.array([-along[1], along[0]])  # corners run clockwise in the image: this points inward
            best, best_line = -np.inf, lines[side]
            for offset in sorted(np.arange(-search_px, search_px + 1.0, 1.0), key=abs):
                trial = dict(lines, **{side: _line_through(vps[family], (a + b) / 2 + offset * normal)})
                ends = _corners_of(trial)[[i, j]]
                if not np.isfinite(ends).all():
                    continue
                share = edge_support(np.vstack([ends, ends[::-1]]), segments, tolerance_px)[0]
                score = min(1.0, share / FULL_EDGE_SUPPORT) * max(0.0, side_contrast(lab, ends[0], ends[1], normal, wall, band))
                if score > best + 1e-9:
                    best, best_line = score, trial[side]
            lines[side] = best_line
    return _corners_of(lines)


def rectangle_in_space(corners: np.ndarray, intrinsics: np.ndarray) -> tuple[float, float]:
    """(width / height, angle between the sides in degrees) of the parallelogram in space whose image is
    ``corners`` (TL, TR, BR, BL), seen by a camera of ``intrinsics`` (3, 3): what a metric rectification
    would make of them. A wall's rectangle gives its own aspect ratio and 90 degrees."""
    rays = (np.linalg.inv(intrinsics) @ np.column_stack([corners, np.ones(4)]).T).T
    tl, tr, br, bl = rays
    # TL + BR = TR + BL for a parallelogram; depth of TL fixed to 1
    depths, *_ = np.linalg.lstsq(np.column_stack([-tr, br, -bl]), -tl, rcond=None)
    points = np.vstack([tl, depths[0] * tr, depths[1] * br, depths[2] * bl])
    across, up = points[1] - points[0], points[3] - points[0]
    angle = float(np.degrees(np.arccos(np.clip(across @ up / (np.linalg.norm(across) * np.linalg.norm(up)), -1, 1))))
    return float(np.linalg.norm(across) / np.linalg.norm(up)), angle


def plausibility(
    corners: np.ndarray, segments: np.ndarray, lab: np.ndarray, size_m: tuple[float, float] | None, intrinsics: np.ndarray | None
) -> dict[str, float]:
    """Scores in [0, 1] of whether automatic corners are the wall's (see :func:`auto_rectify`)."""
    height, width = lab.shape[:2]
    tolerance = max(2.0, EDGE_TOLERANCE * np.hypot(width, height))
    support = edge_support(corners, segments, tolerance)
    wall = wall_colour(lab, corners)
    checks = {}
    for k, side in enumerate(("top", "right", "bottom", "left")):
        a, b = corners[k], corners[(k + 1) % 4]
        along = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        contrast = side_contrast(lab, a, b, np.array([-along[1], along[0]]), wall, 4 * tolerance)
        checks[side] = float(np.clip(contrast / FULL_CONTRAST, 0, 1) * (0.5 + 0.5 * min(1.0, support[k] / FULL_EDGE_SUPPORT)))
    if intrinsics is not None:
        aspect, angle = rectangle_in_space(corners, intrinsics)
        checks["right_angle"] = float(max(0.0, 1 - abs(angle - 90.0) / MAX_ANGLE_ERROR_DEG))
        if size_m is not None:
            mismatch = abs(np.log(aspect / (size_m[0] / size_m[1])))
            checks["aspect"] = float(max(0.0, 1 - mismatch / np.log(1 + MAX_ASPECT_ERROR)))
    return checks


def auto_rectify(
    image: np.ndarray,
    labels: np.ndarray | None = None,
    building_class: int | None = None,
    *,
    min_confidence: float = 0.5,
    seed: int = 0,
    size_m: tuple[float, float] | None = None,
    intrinsics: np.ndarray | None = None,
) -> AutoRectification:
    """Facade corners of a photo (h, w, 3) uint8 RGB from its vertical and horizontal vanishing points.

    Segments are at least 2 % of the image diagonal long (10 px minimum). Extent:
    with ``labels`` (h, w) class indices and ``building_class``, the largest
    connected region of that class; otherwise left and right are bounded by the
    endpoints of the vertical VP's inlier segments, top and bottom by those plus the
    horizontal VP's inlier endpoints between the left and right lines, 2 % of the
    points ignored at each side (looser: ground lines parallel to the wall count).

    Confidence = sqrt(c_vertical * c_horizontal), per VP c = support * sqrt(share)
    * tightness, where support = min(1, inliers / 20), share = inlier length / total
    length of the VP's group (near-vertical segments, or the rest), and tightness =
    1 - (RMS inlier angle / 1.5 deg)^2, the angular spread of the inliers about the
    VP. Raises AutoRectificationError when a VP has fewer than 8 inliers, confidence
    is below ``min_confidence``, or the corners are not a convex clockwise
    quadrilateral within 10 % of the image size of the image. Deterministic given ``seed``.
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"image must be (h, w, 3) uint8 RGB, got shape {image.shape} dtype {image.dtype}")
    height, width = image.shape[:2]
    if (labels is None) != (building_class is None):
        raise ValueError("give both labels and building_class, or neither")
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (height, width):
            raise ValueError(f"labels must be (h, w) = {(height, width)}, got shape {labels.shape}")
    rng = np.random.default_rng(seed)
    min_length = max(10.0, 0.02 * np.hypot(width, height))
    segments = detect_segments(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), min_length)
    delta = np.abs(segments[:, 2:] - segments[:, :2])
    vertical = np.degrees(np.arctan2(delta[:, 0], delta[:, 1])) < VERTICAL_TOLERANCE_DEG
    diagnostics: dict = {"segments": len(segments), "min_length_px": float(min_length)}
    vps, supporting, confidences = {}, [], []
    for name, group in (("vertical", segments[vertical]), ("horizontal", segments[~vertical])):
        if len(group) < MIN_INLIERS:
            raise AutoRectificationError(f"only {len(group)} {name} line segments found (need {MIN_INLIERS})")
        vp, inliers = estimate_vanishing_point(group, rng, threshold_deg=VP_THRESHOLD_DEG)
        if inliers.sum() < MIN_INLIERS:
            raise AutoRectificationError(f"only {int(inliers.sum())} segments support the {name} vanishing point (need {MIN_INLIERS})")
        vps[name] = vp
        supporting.append(group[inliers])
        confidences.append(_vp_confidence(group, inliers, vp, VP_THRESHOLD_DEG))
        diagnostics[name] = {"segments": len(group), "inliers": int(inliers.sum()), "confidence": float(confidences[-1]), "vp": vp.tolist()}
    confidence = float(np.sqrt(confidences[0] * confidences[1]))
    diagnostics["confidence"] = confidence
    if confidence < min_confidence:
        raise AutoRectificationError(f"confidence {confidence:.2f} is below {min_confidence:.2f}")

    if labels is None:
        method, trim, points = "segments", SEGMENT_TRIM_PERCENT, supporting[0].reshape(-1, 2)
    else:
        method, trim, points = "labels", 0.0, _label_outline(labels, building_class)
    centre = np.array([*points.mean(axis=0), 1.0])
    left, right = _sort_along(_bounding_lines(vps["vertical"], points, trim), centre, np.array([1.0, 0.0]))
    if labels is None:  # top and bottom also from the horizontal support lying between the left and right lines
        ends = _homogeneous(supporting[1].reshape(-1, 2))
        points = np.vstack([points, ends[(ends @ left) * (ends @ right) * (centre @ left) * (centre @ right) > 0, :2]])
    top, bottom = _sort_along(_bounding_lines(vps["horizontal"], points, trim), centre, np.array([0.0, 1.0]))
    corners = _corners_of({"left": left, "right": right, "top": top, "bottom": bottom})
    _check_quadrilateral(corners, width, height)
    tolerance = max(2.0, EDGE_TOLERANCE * np.hypot(width, height))
    lab = cv2.cvtColor(image, cv2.COLOR_RGB2LAB).astype(np.float32)
    if labels is None:  # the segments' extent is rough; a label outline is already the wall's
        corners = refine_sides(corners, vps, segments, lab, tolerance, REFINE_SEARCH * np.hypot(width, height))
    diagnostics.update(extent=method, extent_points=len(points), corners=corners.tolist())
    _check_quadrilateral(corners, width, height)
    checks = plausibility(corners, segments, lab, size_m, intrinsics)
    confidence *= min(checks.values())
    diagnostics.update(checks=checks, vp_confidence=diagnostics["confidence"], confidence=confidence)
    if confidence < min_confidence:
        weak = ", ".join(f"{name} {value:.2f}" for name, value in sorted(checks.items(), key=lambda kv: kv[1])[:3])
        raise AutoRectificationError(
            f"the corners found are not plausible (confidence {confidence:.2f} below {min_confidence:.2f}; weakest: {weak})"
        )
    log.info("auto-rectified: confidence %.2f, extent from %s, corners %s", confidence, method, np.round(corners, 1).tolist())
    return AutoRectification(corners, confidence, vps["vertical"], vps["horizontal"], diagnostics)


def straightness_error_deg(image: np.ndarray, min_length: float = 20.0) -> float:
    """Length-weighted mean angle (degrees) of line segments from the nearer of vertical and horizontal.

    image : (h, w, 3) uint8 RGB or (h, w) grey. NaN (with a warning) when no
    segment of at least ``min_length`` pixels is found.
    """
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 3:
        image = cv2.cvtColor(np.clip(image, 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    elif image.ndim != 2:
        raise ValueError(f"image must be (h, w, 3) RGB or (h, w) grey, got shape {image.shape}")
    segments = detect_segments(image, min_length)
    if len(segments) == 0:
        log.warning("straightness_error_deg: no line segments of %.0f px or more", min_length)
        return float("nan")
    delta = segments[:, 2:] - segments[:, :2]
    angle = np.degrees(np.arctan2(delta[:, 1], delta[:, 0])) % 90.0
    return float(np.average(np.minimum(angle, 90.0 - angle), weights=np.hypot(delta[:, 0], delta[:, 1])))
