"""DXF elevation drawing (ezdxf) in façade-plane metres: x = s along the façade, y = t up.

Layers: FACADE_OUTLINE (the façade rectangle), one per opening class (WINDOW,
DOOR: a closed LWPOLYLINE, or for an arched head the jambs and sill as an open
LWPOLYLINE and the head as an ARC entity; the surveyed outline's fitted shape
where the survey has one, see :mod:`facade3d.heritage.outlines`), LEDGE
(survey points coded ``ledge``, grouped and drawn as polylines), SURVEY_POINTS
(POINT entities) and SURVEY_IDS (their ids as TEXT), TITLE (title block: façade,
CRS, frame origin and orientation, scale, date). Units are metres ($INSUNITS 6);
text heights are chosen for printing at the given scale.

An opening is drawn on the layer of its class and labelled with its element name
(``door_1`` on DOOR), both as ``elements.csv`` gives them or as
:func:`facade3d.heritage.outlines.survey_outlines` corrects them. The drawing extents
($EXTMIN/$EXTMAX) are the bounding box of everything drawn, and the initial view
(the ``*Active`` VPORT CAD programs open on) is centred on it and shows it whole,
instead of ezdxf's default 1000 m view around the origin.
"""

from __future__ import annotations

import datetime
import logging
from os import PathLike

import ezdxf
import numpy as np
import pandas as pd
from ezdxf import bbox
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial import ConvexHull, QhullError

from ..classes import ETRIMS
from ..errors import InputError
from ..exchange import atomic_path
from .elevation_frame import ElevationFrame, OpeningOutline

log = logging.getLogger(__name__)

#: Survey points farther than this from the façade plane (metres) belong to another wall and are not drawn.
SURVEY_PLANE_TOLERANCE_M = 0.25
#: Ledge survey points closer than this (metres, on the plane) belong to the same ledge.
LEDGE_GAP_M = 1.0
TEXT_MM = 2.5  # text height on paper
#: Width / height of the window the initial view is sized for (a 4:3 CAD window; wider windows show more).
VIEW_ASPECT = 4.0 / 3.0
#: The initial view is this much larger than the drawing, a margin around it.
VIEW_MARGIN = 1.05

LAYERS = {  # name: (ACI colour, ETRIMS class whose palette colour it takes or None)
    "FACADE_OUTLINE": (7, None),
    "WINDOW": (5, "window"),
    "DOOR": (3, "door"),
    "LEDGE": (1, None),
    "SURVEY_POINTS": (6, None),
    "SURVEY_IDS": (8, None),
    "TITLE": (7, None),
}


def write_elevation_dxf(
    path: str | PathLike[str],
    frame: ElevationFrame,
    openings: list[OpeningOutline],
    survey: pd.DataFrame | None,
    facade: str,
    scale: int = 50,
    date: datetime.date | None = None,
    survey_tolerance_m: float = SURVEY_PLANE_TOLERANCE_M,
    ledge_gap_m: float = LEDGE_GAP_M,
) -> dict:
    """Write the elevation drawing; returns counts of what was drawn.

    openings : from :func:`facade3d.heritage.elevation_frame.read_openings` (façade metres); survey : ``read_survey`` table
    (id, E, N, H, code; campaign CRS) or None; points within ``survey_tolerance_m`` of the plane and inside the
    façade rectangle (same margin) are drawn. scale : the print scale denominator (1:scale) for text sizes and the title.
    """
    if scale <= 0:
        raise ValueError(f"scale must be a positive denominator, got {scale}")
    date = date or datetime.date.today()
    text_h = TEXT_MM / 1000.0 * scale
    doc = ezdxf.new("R2010", setup=True)
    doc.units = ezdxf.units.M
    doc.header["$MEASUREMENT"] = 1
    for name, (colour, cls) in LAYERS.items():
        layer = doc.layers.add(name, color=colour)
        if cls is not None:
            layer.rgb = tuple(int(c) for c in ETRIMS.colors[ETRIMS.index(cls)])
    msp = doc.modelspace()
    w, h = frame.width_m, frame.height_m
    msp.add_lwpolyline([(0, 0), (w, 0), (w, h), (0, h)], close=True, dxfattribs={"layer": "FACADE_OUTLINE"})
    counts = {"openings": 0, "survey_points": 0, "ledges": 0}
    for opening in openings:
        layer = opening.cls.upper()
        if layer not in doc.layers:
            doc.layers.add(layer)
        if opening.arc is not None:
            arc, ring = opening.arc, opening.ring
            # left springing, down the left jamb, the sill, up the right jamb; the head a true ARC between the springings
            jambs = [tuple(ring[-1]), tuple(ring[0]), tuple(ring[1]), tuple(ring[2])]
            msp.add_lwpolyline(jambs, dxfattribs={"layer": layer})
            msp.add_arc(arc.centre, arc.radius, arc.start_deg, arc.end_deg, dxfattribs={"layer": layer})
        else:
            msp.add_lwpolyline([tuple(p) for p in opening.ring], close=True, dxfattribs={"layer": layer})
        s0, t0, s1, t1 = opening.extent
        msp.add_text(opening.name, height=text_h * 0.8, dxfattribs={"layer": layer}).set_placement(
            ((s0 + s1) / 2, t0 + text_h * 0.4), align=ezdxf.enums.TextEntityAlignment.BOTTOM_CENTER
        )
        counts["openings"] += 1
    if survey is not None and len(survey):
        stn = frame.to_frame(survey[["E", "N", "H"]].to_numpy(dtype=np.float64))
        m = survey_tolerance_m
        near = (np.abs(stn[:, 2]) <= m) & (stn[:, 0] >= -m) & (stn[:, 0] <= w + m) & (stn[:, 1] >= -m) & (stn[:, 1] <= h + m)
        ids, codes = survey["id"].to_numpy(), survey["code"].to_numpy()
        for k in np.flatnonzero(near):
            s, t = stn[k, :2]
            msp.add_point((s, t), dxfattribs={"layer": "SURVEY_POINTS"})
            msp.add_text(str(ids[k]), height=text_h * 0.5, dxfattribs={"layer": "SURVEY_IDS"}).set_placement(
                (s + text_h * 0.2, t + text_h * 0.2)
            )
        counts["survey_points"] = int(near.sum())
        ledge = near & (codes == "ledge")
        for group in _ledge_polylines(stn[ledge, :2], ledge_gap_m):
            msp.add_lwpolyline([tuple(p) for p in group], close=len(group) > 2, dxfattribs={"layer": "LEDGE"})
            counts["ledges"] += 1
    _title_block(msp, frame, facade, scale, date, text_h)
    _set_extents_and_view(doc, msp)
    with atomic_path(path) as tmp:
        doc.saveas(tmp)
    log.info("%s: DXF with %d openings, %d survey points, %d ledges", facade, counts["openings"], counts["survey_points"], counts["ledges"])
    return counts


def _set_extents_and_view(doc, msp) -> None:
    """Drawing extents = the bounding box of the modelspace's entities (ezdxf writes them to $EXTMIN/$EXTMAX on
    saving); the initial view centred on that box, its height showing the box whole in a :data:`VIEW_ASPECT`
    window with the :data:`VIEW_MARGIN`."""
    box = bbox.extents(msp)  # never empty: the façade outline is always drawn
    msp.reset_extents((box.extmin.x, box.extmin.y, 0.0), (box.extmax.x, box.extmax.y, 0.0))
    width, height = box.size.x, box.size.y
    doc.set_modelspace_vport(max(height, width / VIEW_ASPECT) * VIEW_MARGIN, center=(box.center.x, box.center.y))


def _ledge_polylines(st: np.ndarray, gap_m: float) -> list[np.ndarray]:
    """Ledge points (k, 2) grouped by single linkage within ``gap_m``: each group's convex hull (ccw, open ring),
    or, for points on a line, the points in order along it."""
    if len(st) == 0:
        return []
    labels = np.ones(len(st), dtype=int) if len(st) == 1 else fcluster(linkage(st, method="single"), t=gap_m, criterion="distance")
    out = []
    for label in np.unique(labels):
        group = st[labels == label]
        if len(group) < 2:
            continue
        try:
            hull = ConvexHull(group)
            out.append(group[hull.vertices])
        except QhullError:  # collinear: a polyline along the line
            direction = np.linalg.svd(group - group.mean(axis=0))[2][0]
            out.append(group[np.argsort(group @ direction)])
    return out


def _title_block(msp, frame: ElevationFrame, facade: str, scale: int, date: datetime.date, text_h: float) -> None:
    """A boxed title block under the façade's bottom-left corner."""
    o = frame.origin
    lines = [
        f"ELEVATION {facade}",
        f"CRS {frame.crs}; heights H as surveyed",
        f"origin (s=0, t=0): E {o[0]:.3f}  N {o[1]:.3f}  H {o[2]:.3f}",
        f"s axis azimuth {np.degrees(np.arctan2(frame.s_axis[0], frame.s_axis[1])) % 360:.3f} deg, outward normal {frame.azimuth_deg:.3f} deg (grid)",
        f"units m; scale 1:{scale}; date {date.isoformat()}; facade3d",
    ]
    gap = text_h * 1.6
    top = -2 * text_h
    width = max(len(line) for line in lines) * text_h * 0.75 + 2 * text_h
    height = len(lines) * gap + text_h
    msp.add_lwpolyline([(0, top), (width, top), (width, top - height), (0, top - height)], close=True, dxfattribs={"layer": "TITLE"})
    for k, line in enumerate(lines):
        msp.add_text(line, height=text_h * (1.2 if k == 0 else 1.0), dxfattribs={"layer": "TITLE"}).set_placement(
            (text_h, top - (k + 1) * gap)
        )


def write_dxf_preview(dxf_path: str | PathLike[str], png_path: str | PathLike[str], dpi: int = 150, max_size_in: float = 12.0) -> None:
    """A PNG picture of the DXF's modelspace as ezdxf's drawing add-on renders it (matplotlib backend): browsers cannot show DXF.
    White background, layer colours; the longer side ``max_size_in`` inches at ``dpi``. InputError for an unreadable or empty DXF."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ezdxf.addons.drawing import Frontend, RenderContext
    from ezdxf.addons.drawing.config import BackgroundPolicy, Configuration

    try:
        doc = ezdxf.readfile(dxf_path)
    except (OSError, ezdxf.DXFStructureError) as exc:
        raise InputError(dxf_path, f"not a readable DXF ({exc})") from None
    msp = doc.modelspace()
    box = bbox.extents(msp)
    if not box.has_data:
        raise InputError(dxf_path, "the drawing is empty")
    aspect = box.size.x / max(box.size.y, 1e-9)
    size = (max_size_in, max_size_in / aspect) if aspect >= 1 else (max_size_in * aspect, max_size_in)
    figure = plt.figure(figsize=size)
    axes = figure.add_axes((0, 0, 1, 1))
    config = Configuration(background_policy=BackgroundPolicy.WHITE)
    Frontend(RenderContext(doc), _preview_backend(axes), config=config).draw_layout(msp, finalize=True)
    x_margin, y_margin = axes.margins()  # as matplotlib's autoscaling would frame it
    axes.set_xlim(box.extmin.x - x_margin * box.size.x, box.extmax.x + x_margin * box.size.x)
    axes.set_ylim(box.extmin.y - y_margin * box.size.y, box.extmax.y + y_margin * box.size.y)
    with atomic_path(png_path) as tmp:
        figure.savefig(tmp, format="png", dpi=dpi, facecolor="white")
    plt.close(figure)


def _preview_backend(axes):
    """ezdxf's matplotlib backend with two shortcuts that leave the picture as it was: a text's
    filled glyphs go on the axes without matplotlib's update of the data limits (the extrema of
    every Bézier piece of every glyph, two thirds of the preview's time; the caller frames the
    drawing's extents), and the survey points go in one scatter per colour at the end, not one each."""
    from ezdxf.addons.drawing.matplotlib import SCATTER_POINT_SIZE, MatplotlibBackend
    from ezdxf.npshapes import to_matplotlib_path
    from matplotlib.patches import PathPatch

    class PreviewBackend(MatplotlibBackend):
        def __init__(self, ax):
            super().__init__(ax, adjust_figure=False)
            self.points: dict[str, list[tuple[float, float]]] = {}

        def draw_point(self, pos, properties):
            self.points.setdefault(properties.color, []).append((pos.x, pos.y))

        def draw_filled_paths(self, paths, properties):
            try:
                patch = PathPatch(to_matplotlib_path(paths, detect_holes=True), color=properties.color, linewidth=0, fill=True)
            except ValueError:  # no path to fill; ezdxf's backend leaves it out too
                return
            patch.set_zorder(self._get_z())
            self.ax.add_artist(patch)

        def finalize(self):
            for colour, points in self.points.items():
                x, y = zip(*points)
                self.ax.scatter(x, y, s=SCATTER_POINT_SIZE, c=colour, zorder=self._get_z())
            super().finalize()

    return PreviewBackend(axes)
