"""Heritage documentation outputs of a façade: the elevation frame, the orthophoto,
the DXF elevation drawing and the CityJSON LoD3 model (issue #10)."""

from .cityjson import facade_cityjson, write_cityjson
from .drawing import write_dxf_preview, write_elevation_dxf
from .elevation_frame import ElevationFrame, OpeningOutline, frame_of_registered, grid_st, load_frame, mean_boundary_distance, read_openings
from .orthophoto import Orthophoto, render_orthophoto, write_orthophoto, write_preview
from .outlines import fit_outline, survey_outlines

__all__ = [
    "ElevationFrame",
    "OpeningOutline",
    "Orthophoto",
    "facade_cityjson",
    "fit_outline",
    "frame_of_registered",
    "grid_st",
    "load_frame",
    "mean_boundary_distance",
    "read_openings",
    "render_orthophoto",
    "survey_outlines",
    "write_cityjson",
    "write_dxf_preview",
    "write_elevation_dxf",
    "write_orthophoto",
    "write_preview",
]
