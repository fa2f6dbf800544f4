"""The sample sheet (``config/samples.tsv``) and the checks run before any job.

One row per facade view; columns are documented in ``config/README.md``.
Paths are relative to the working directory unless absolute.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image, UnidentifiedImageError

from .corners import parse_corners
from .crs import crs_label, outside_area_of_use, parse_crs
from .errors import InputError, InputErrors
from .gcp import MIN_CONTROL_POINTS, ROLES, control_geometry_problem, read_gcp_list, sort_by_use
from .survey import read_survey

REQUIRED_COLUMNS = ("facade", "image", "corners", "survey", "gcp")
OPTIONAL_COLUMNS = ("width_m", "height_m", "focal_px", "cx_px", "cy_px", "stereo_image", "stereo_baseline_m", "reference_mesh")
NUMERIC_COLUMNS = ("width_m", "height_m", "focal_px", "cx_px", "cy_px", "stereo_baseline_m")
ID_CHARACTERS = "[A-Za-z0-9_-]"
FACADE_ID = re.compile(rf"^{ID_CHARACTERS}+$")
#: Ids that would collide with campaign-wide folders under ``results/``.
RESERVED_IDS = ("campaign", "models", "training")


def facade_id_regex() -> str:
    """A regex matching any valid, unreserved facade id (Snakemake's ``facade`` wildcard constraint).

    A pattern, not the alternation of the sheet's ids: Snakemake pastes the constraint
    into every pattern it matches, and a 1 000-id alternation took ~20 % of the dry run.
    """
    reserved = "|".join(RESERVED_IDS)
    return rf"(?!(?:{reserved})(?!{ID_CHARACTERS})){ID_CHARACTERS}+"


def read_sample_sheet(path: str | PathLike[str]) -> pd.DataFrame:
    """Read the sample sheet and check its structure (columns, ids, numbers, corners).

    Returns a DataFrame indexed by ``facade`` (``drop=False``); empty optional
    cells are NaN for numbers and "" for text. Raises :class:`InputErrors`
    listing every problem with its row.
    """
    try:
        sheet = pd.read_csv(path, sep="\t", dtype=str, keep_default_na=False, comment=None)
    except FileNotFoundError:
        raise InputErrors([InputError(path, "sample sheet not found")]) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputErrors([InputError(path, f"not a readable tab-separated file ({exc})")]) from None
    sheet.columns = [c.strip() for c in sheet.columns]
    missing = [c for c in REQUIRED_COLUMNS if c not in sheet.columns]
    unknown = [c for c in sheet.columns if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    problems = []
    if missing:
        problems.append(InputError(path, f"missing column(s): {', '.join(missing)}"))
    if unknown:
        problems.append(
            InputError(path, f"unknown column(s): {', '.join(unknown)}; known: {', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)}")
        )
    if problems:
        raise InputErrors(problems)
    if sheet.empty:
        raise InputErrors([InputError(path, "no rows")])
    for column in OPTIONAL_COLUMNS:
        if column not in sheet.columns:
            sheet[column] = ""
    sheet = sheet.apply(lambda col: col.str.strip())
    seen: dict[str, int] = {}
    for i, row in sheet.iterrows():
        where = f"row {i + 1}"
        facade = row["facade"]
        if not FACADE_ID.match(facade):
            problems.append(InputError(path, f"facade id {facade!r} must match [A-Za-z0-9_-]+", row=where))
        elif facade in RESERVED_IDS:
            problems.append(InputError(path, f"facade id {facade!r} is reserved (results/{facade}/ is a campaign folder)", row=where))
        elif facade in seen:
            problems.append(InputError(path, f"facade id {facade!r} duplicates row {seen[facade]}", row=where))
        seen.setdefault(facade, i + 1)
        where = f"row {i + 1} (facade {facade!r})"
        for column in ("image", "survey", "gcp"):
            if not row[column]:
                problems.append(InputError(path, f"empty {column}", row=where))
        for column in NUMERIC_COLUMNS:
            if row[column]:
                try:
                    value = float(row[column])
                except ValueError:
                    problems.append(InputError(path, f"{column} {row[column]!r} is not a number", row=where))
                    continue
                if not np.isfinite(value) or (column != "cx_px" and column != "cy_px" and value <= 0):
                    problems.append(InputError(path, f"{column} must be a positive number, got {row[column]}", row=where))
        try:
            parse_corners(row["corners"])
        except ValueError as exc:
            problems.append(InputError(path, f"corners: {exc}", row=where))
        if bool(row["width_m"]) != bool(row["height_m"]):
            problems.append(InputError(path, "give both width_m and height_m or neither", row=where))
        if row["stereo_image"] and not row["stereo_baseline_m"]:
            problems.append(InputError(path, "stereo_image needs stereo_baseline_m", row=where))
    if problems:
        raise InputErrors(problems)
    for column in NUMERIC_COLUMNS:
        sheet[column] = pd.to_numeric(sheet[column].replace("", np.nan))
    return sheet.set_index("facade", drop=False)


def row_files(row: pd.Series) -> dict[str, str | list[str]]:
    """The files a sheet row names, by role: ``images`` (a list), ``survey``, ``gcp``, and
    ``stereo_image`` and ``reference_mesh`` when given."""
    files = {"images": row_images(row), "survey": row["survey"], "gcp": row["gcp"]}
    files.update({column: row[column] for column in ("stereo_image", "reference_mesh") if row[column]})
    return files


def sheet_files(sheet: pd.DataFrame) -> list[str]:
    """Every file a sample sheet names (photos, surveys, control points, stereo partners, reference meshes)."""
    files = []
    for _, row in sheet.iterrows():
        for named in row_files(row).values():
            files += named if isinstance(named, list) else [named]
    return files


def row_images(row: pd.Series) -> list[str]:
    """The photos of a sheet row: one, or several (``;``-separated) to stitch into a mosaic."""
    return [p.strip() for p in str(row["image"]).split(";") if p.strip()]


def oracle_depth_path(photo: str) -> Path:
    """Where the exact depth of a synthetic photo lies."""
    path = Path(photo)
    return path.with_name(f"{path.stem}_depth.npy")


def oracle_labels_path(photo: str) -> Path:
    """Where the exact labels of a synthetic photo lie."""
    path = Path(photo)
    return path.with_name(f"{path.stem}_labels.png")


#: EXIF tag of the orientation a viewer applies before showing the pixels.
EXIF_ORIENTATION = 0x0112


def image_size(path: str | PathLike[str], decode: bool = False) -> tuple[int, int]:
    """(width, height) of an image from its header (and, with ``decode``, after decoding every pixel:
    a truncated file fails here, not in a later stage); ValueError when it is not a readable image,
    or when its EXIF orientation asks viewers to turn it (corners and control points clicked in a
    viewer would then be in another pixel grid than the one every stage reads)."""
    try:
        with Image.open(path) as image:
            if decode:
                image.load()
            orientation = image.getexif().get(EXIF_ORIENTATION, 1)
            size = image.size
    except (UnidentifiedImageError, OSError) as exc:
        raise ValueError(f"not a readable image ({exc})") from None
    if orientation != 1:
        raise ValueError(
            f"EXIF orientation {orientation}: viewers show this photo turned or mirrored, facade3d reads the stored "
            "pixels; write the turn into the pixels (e.g. `exiftran -ai` or `mogrify -auto-orient`) and give corners "
            "and control points in that image"
        )
    return size


def photo_memory_mb(paths, floor_mb: int = 750, base_mb: float = 100.0, bytes_per_pixel: float = 14.0, headroom: float = 1.5) -> int:
    """Memory (MB) to request for a job holding the photos ``paths``: ``headroom`` x (``base_mb`` +
    ``bytes_per_pixel`` per pixel), at least ``floor_mb``. A photo not yet there (or unreadable) counts
    nothing: its job is checked when it runs. Measured in rectify: 120 MB at 2048x1536, 698 MB at 8000x6000."""
    pixels = 0
    for path in paths:
        try:
            with Image.open(path) as image:
                pixels += image.size[0] * image.size[1]
        except (OSError, UnidentifiedImageError):
            continue
    return max(int(floor_mb), int(np.ceil(headroom * (base_mb + bytes_per_pixel * pixels / 1e6))))


def check_campaign(
    sheet: pd.DataFrame,
    sheet_path: str | PathLike[str],
    crs: str,
    pending: Collection[str | PathLike[str]] = (),
    min_control_points: int = MIN_CONTROL_POINTS,
    decode: bool = False,
) -> None:
    """Check every input a campaign needs before any job runs.

    ``pending`` lists files the workflow itself will make (the synthetic demo
    campaign); they are checked by the rule that writes them, not here.
    ``min_control_points`` : the fewest control points the registration method needs in
    the row's first photo (4 for a resection); their geometry is checked too (not on one
    line, not seen edge-on), and the survey must lie near them (the same CRS).
    ``decode`` : decode every image fully (a truncated photo is found here; the per-facade
    ``inputs`` job does, the check at DAG time reads headers only).
    Raises :class:`InputErrors` listing every problem (file, row, problem).
    """
    pending_paths = {Path(p).resolve() for p in pending}
    problems: list[InputError] = []
    campaign_crs = None
    try:
        campaign_crs = parse_crs(crs)
    except ValueError as exc:
        problems.append(InputError("config", f"crs: {exc}"))
    if campaign_crs is not None and not campaign_crs.is_projected:
        problems.append(InputError("config", f"crs: {crs} is not a projected CRS; the survey is in metres (a national grid or UTM)"))
        campaign_crs = None
    checked: dict[Path, Exception | object] = {}
    located: dict[Path, bool] = {}
    # Rows share photos, surveys and control points: each path is resolved, each photo's size,
    # each photo's control geometry and each survey's distance to its control points found once.
    resolved_paths: dict[str, Path] = {}
    image_sizes: dict[Path, tuple[int, int] | ValueError] = {}
    geometry: dict[tuple, str | None] = {}
    distances: dict[tuple[Path, Path], float] = {}

    def in_area(resolved: Path, path: str, points_crs, points: np.ndarray, what: str) -> bool:
        """Whether a file's points lie in their CRS's area of use (the problem recorded once per file)."""
        if resolved not in located:
            problem = outside_area_of_use(points_crs, points)
            located[resolved] = problem is None
            if problem:
                problems.append(InputError(path, f"{what} {problem}: numbers of another CRS?"))
        return located[resolved]

    def existing(path: str, row: str, what: str) -> Path | None:
        if path not in resolved_paths:
            resolved_paths[path] = Path(path).resolve()
        resolved = resolved_paths[path]
        if resolved in pending_paths:
            return None
        if not resolved.is_file():
            problems.append(InputError(sheet_path, f"{what} file {path} does not exist", row=row))
            return None
        return resolved

    def parsed(resolved: Path, reader):
        if resolved not in checked:
            try:
                checked[resolved] = reader(resolved)
            except InputError as exc:
                checked[resolved] = exc
                problems.append(exc)
        result = checked[resolved]
        return None if isinstance(result, Exception) else result

    for number, (facade, row) in enumerate(zip(sheet.index, sheet.to_dict("records")), start=1):
        where = f"row {number} (facade {facade!r})"
        photos = row_images(row)
        if len(photos) > 1 and Path(str(row["image"]).strip()).is_file():
            problems.append(
                InputError(
                    sheet_path,
                    f"image {row['image']!r} is one photo whose name holds ';', which separates a mosaic's photos: rename it",
                    row=where,
                )
            )
            continue
        sizes: dict[str, tuple[int, int] | None] = {Path(p).name: None for p in photos}
        for photo in photos:
            image = existing(photo, where, "image")
            if image is None:
                continue
            if image not in image_sizes:
                try:
                    image_sizes[image] = image_size(image, decode)
                except ValueError as exc:
                    image_sizes[image] = exc
            if isinstance(image_sizes[image], ValueError):
                problems.append(InputError(photo, str(image_sizes[image])))
                continue
            width, height = sizes[Path(photo).name] = image_sizes[image]
            corners = parse_corners(row["corners"])
            # A mosaic's corners are in its first photo's frame and may lie beyond it.
            if corners is not None and len(photos) == 1:
                outside = (corners[:, 0] < -0.5) | (corners[:, 0] > width - 0.5) | (corners[:, 1] < -0.5) | (corners[:, 1] > height - 0.5)
                if outside.any():
                    problems.append(
                        InputError(
                            sheet_path,
                            f"corners: point(s) {', '.join(str(i + 1) for i in np.flatnonzero(outside))} outside the {width}x{height} image",
                            row=where,
                        )
                    )
        if row["stereo_image"]:
            existing(row["stereo_image"], where, "stereo_image")
        if row["reference_mesh"]:
            existing(row["reference_mesh"], where, "reference_mesh")
        survey = existing(row["survey"], where, "survey")
        table = parsed(survey, read_survey) if survey is not None else None
        if table is not None and campaign_crs is not None:
            points = table[["E", "N"]].to_numpy()
            if not in_area(survey, row["survey"], campaign_crs, points, f"the survey's points (in the config's crs {crs})"):
                table = None
        gcp = existing(row["gcp"], where, "gcp")
        if gcp is not None:
            gcps = parsed(gcp, read_gcp_list)
            if gcps is not None:
                # numbers of another CRS: their geometry and distance would only repeat the problem, less plainly
                gcps_located = in_area(
                    gcp,
                    row["gcp"],
                    gcps.crs,
                    np.array([p.geo for p in gcps.points]),
                    f"the control points (in {crs_label(gcps.crs)}, the file's first line)",
                )
                names = list(sizes)
                observed, unused = sort_by_use(gcps, sizes)
                controls = sum(len(observed[name]["control"]) for name in names)
                if controls < MIN_CONTROL_POINTS:
                    outside = [f"{p['name']} ({p['reason']})" for p in unused if p["photo"] in sizes and p["role"] == "control"]
                    problems.append(
                        InputError(
                            row["gcp"],
                            f"{controls} control point(s) for image {', '.join(names)}; at least {MIN_CONTROL_POINTS} are needed"
                            + (f"; not used: {', '.join(outside)}" if outside else ""),
                            row=where,
                        )
                    )
                elif gcps_located:
                    corners_text = row["corners"] if len(photos) == 1 else ""  # a mosaic's corners may lie beyond its photo
                    key = (gcp, names[0], corners_text, sizes[names[0]])
                    if key not in geometry:
                        points = observed[names[0]]["control"]
                        corners = parse_corners(corners_text)
                        geometry[key] = control_geometry_problem(
                            np.array([p.geo for p in points]),
                            np.array([p.pixel for p in points]),
                            [p.name for p in points],
                            min_control_points,
                            None if corners is None else tuple(np.ptp(corners, axis=0)),
                        )
                    problem = geometry[key]
                    if problem:
                        problems.append(InputError(row["gcp"], f"image {names[0]}: {problem}", row=where))
                if gcps_located and table is not None and campaign_crs is not None:
                    if (survey, gcp) not in distances:
                        distances[survey, gcp] = survey_distance_km(table, gcps, campaign_crs)
                    apart = distances[survey, gcp]
                    if apart > SURVEY_REACH_KM:
                        how_far = (
                            f"{apart:.1f} km apart"
                            if np.isfinite(apart)
                            else "not in one place (the control points do not transform into the campaign CRS)"
                        )
                        problems.append(
                            InputError(
                                row["gcp"],
                                f"the survey {row['survey']} and these control points are {how_far}: "
                                "different CRS? (check the first line of the gcp file and the config's crs)",
                                row=where,
                            )
                        )
    if problems:
        raise InputErrors(problems)


SURVEY_REACH_KM = 1.0


def survey_distance_km(survey: pd.DataFrame, gcps, crs) -> float:
    """Horizontal distance (km) from the control points' centre to the nearest survey point, in the campaign CRS
    (infinite when the control points do not transform into it: numbers of another CRS)."""
    from .crs import transform_points

    centre = transform_points(np.array([p.geo for p in gcps.points]), gcps.crs, crs).mean(axis=0)
    if not np.isfinite(centre).all():
        return float("inf")
    return float(np.min(np.hypot(survey["E"].to_numpy() - centre[0], survey["N"].to_numpy() - centre[1]))) / 1000.0


def input_summary(row: pd.Series, crs: str) -> dict:
    """What a checked sample row holds: image size, corners, survey, and every control point: used by the row's
    photos, or unused with the reason (``gcp.unused``; the registration may still reject blunders among the used)."""

    photos = row_images(row)
    survey = read_survey(row["survey"])
    gcps = read_gcp_list(row["gcp"])
    sizes = {Path(p).name: image_size(p) for p in photos}
    names = list(sizes)
    observed, unused = sort_by_use(gcps, sizes)
    corners = parse_corners(row["corners"])
    return {
        "facade": row["facade"],
        "crs": crs,
        "images": [{"path": p, "width": sizes[Path(p).name][0], "height": sizes[Path(p).name][1]} for p in photos],
        "corners": None if corners is None else corners.tolist(),
        "size_m": None if pd.isna(row["width_m"]) else [float(row["width_m"]), float(row["height_m"])],
        "focal_px": None if pd.isna(row["focal_px"]) else float(row["focal_px"]),
        "survey": {
            "path": row["survey"],
            "points": len(survey),
            "by_code": {str(k): int(v) for k, v in survey["code"].value_counts().sort_index().items()},
            "bounds_min": survey[["E", "N", "H"]].min().round(4).tolist(),
            "bounds_max": survey[["E", "N", "H"]].max().round(4).tolist(),
        },
        "gcp": {
            "path": row["gcp"],
            "crs": gcps.crs.to_string(),
            "control": sum(len(observed[name]["control"]) for name in names),
            "check": sum(len(observed[name]["check"]) for name in names),
            "used": [{"name": p.name, "photo": p.image, "role": p.role} for name in names for role in ROLES for p in observed[name][role]],
            "unused": unused,
        },
        "stereo": None if not row["stereo_image"] else {"image": row["stereo_image"], "baseline_m": float(row["stereo_baseline_m"])},
    }
