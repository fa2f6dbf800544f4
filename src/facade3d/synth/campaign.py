"""The demo campaign: scenes from a recipe rendered into a survey campaign with exact truth.

Layout under ``outdir`` (results/campaign/ in the workflow)::

    samples.tsv            sample sheet of the campaign (what config/samples.tsv holds)
    ground_truth.csv       facade,element,protrusion_m (+ class, hollow, extent)
    manifest.json          every file with its size and sha256
    {scene}/mesh_true.ply  true mesh in the campaign CRS (double), face property `class`
    {scene}/scene.json     walls, elements, local origin
    {scene}/survey.csv     id,E,N,H,code with survey noise
    {scene}/gcp_list.txt   ODM-style control and check points for every photo
    {scene}/{view}.jpg, {view}_right.jpg        photo and its stereo partner
    {scene}/{view}_depth.npy                    exact depth (float32 m, NaN = sky)
    {scene}/{view}_labels.png, _labels_rgb.png  exact eTRIMS labels and preview
    {scene}/{view}_camera.json                  both cameras, local origin, CRS
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from os import PathLike
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ..camera import PinholeCamera
from ..classes import ETRIMS
from ..crs import crs_label, geographic_position, parse_crs
from ..errors import InputError
from ..exchange import atomic_path, sha256_file, write_jpeg, write_json, write_labelled_mesh_ply, write_npy, write_png
from ..gcp import GcpList, GroundControlPoint, write_gcp_list
from ..survey import write_survey
from .geometry import Facade
from .render import Renderer
from .scene import Scene, build_scene

log = logging.getLogger(__name__)

GCP_INSET_M = 0.4
CHECK_POINT_EVERY = 4
SURVEY_GRID_M = 1.0
OUTLINE_STEP_M = 0.4
PER_VIEW_FILES = ("{view}.jpg", "{view}_right.jpg", "{view}_depth.npy", "{view}_labels.png", "{view}_labels_rgb.png", "{view}_camera.json")
PER_SCENE_FILES = ("mesh_true.ply", "scene.json", "survey.csv", "gcp_list.txt")
CAMPAIGN_FILES = ("samples.tsv", "ground_truth.csv", "manifest.json")


def load_recipe(path: str | PathLike[str], seed: int | None = None, photo: tuple[int, int] = (2048, 1536)) -> dict:
    """Read a campaign recipe (YAML); InputError when it lacks what the generator needs.

    A generator recipe (a ``draw`` section, :mod:`facade3d.synth.variety`) is drawn with
    ``seed`` for photos of size ``photo`` into a concrete one.
    """
    from .variety import draw_recipe, is_generator

    recipe = _read_yaml(path)
    if is_generator(recipe):
        if seed is None:
            raise InputError(path, "a generator recipe (with a draw section) needs a seed")
        recipe = draw_recipe(read_generator(path), seed, photo)
    for key in ("version", "crs", "scenes", "survey_sigma_m", "gcp_pixel_sigma_px", "stereo_baseline_m"):
        if key not in (recipe or {}):
            raise InputError(path, f"missing key {key!r}")
    for name, scene in recipe["scenes"].items():
        for key in ("corner", "bearing_deg", "size", "material", "walls", "views"):
            if key not in scene:
                raise InputError(path, f"scene {name!r} lacks {key!r}")
        for view_name, view in scene["views"].items():
            for wall in [view.get("wall")] + list(view.get("facades", [])):
                if wall not in scene["walls"]:
                    raise InputError(path, f"view {name}/{view_name} names unknown wall {wall!r}")
    return recipe


def _read_yaml(path: str | PathLike[str]) -> dict:
    try:
        with open(path, encoding="utf-8") as handle:
            return yaml.safe_load(handle)
    except FileNotFoundError:
        raise InputError(path, "campaign recipe not found") from None
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML ({exc})") from None


def read_generator(path: str | PathLike[str]) -> dict:
    """A generator recipe (with a ``draw`` section, :mod:`facade3d.synth.variety`); InputError when it is not one."""
    recipe = _read_yaml(path)
    if not isinstance(recipe, dict) or not isinstance(recipe.get("draw"), dict):
        raise InputError(path, "not a generator recipe (no draw section)")
    for key in (
        "facades",
        "materials",
        "storeys",
        "storey_height_m",
        "width_m",
        "openings",
        "recess_m",
        "yaw_deg",
        "pitch_deg",
        "focal_px_per_1600",
    ):
        if key not in recipe["draw"]:
            raise InputError(path, f"draw section lacks {key!r}")
    return recipe


def campaign_files(recipe: dict) -> list[str]:
    """Relative paths of every file :func:`generate_campaign` writes."""
    files = list(CAMPAIGN_FILES)
    for scene, spec in recipe["scenes"].items():
        files += [f"{scene}/{name}" for name in PER_SCENE_FILES]
        for view in spec["views"]:
            files += [f"{scene}/" + name.format(view=view) for name in PER_VIEW_FILES]
    return files


def facade_id(scene: str, wall: str) -> str:
    """Sample-sheet id of a wall of a scene."""
    return f"{scene}_{wall}"


def view_camera(scene: Scene, view: dict, width: int, height: int) -> PinholeCamera:
    """Camera of a recipe view; eye and target are in the named wall's (s, t, d) metres."""
    wall = scene.walls[view["wall"]]
    focal = (width / 2.0) / np.tan(np.radians(float(view["hfov_deg"])) / 2.0)
    return PinholeCamera.look_at(wall.point(*view["eye"]), wall.point(*view["target"]), width, height, focal)


@dataclass(frozen=True)
class CampaignSettings:
    """Generation settings from config: image size, seed, antialiasing."""

    width: int = 2048
    height: int = 1536
    seed: int = 2100
    supersample: int = 1


def generate_campaign(recipe_path: str | PathLike[str], outdir: str | PathLike[str], settings: CampaignSettings) -> dict:
    """Render the campaign of ``recipe_path`` into ``outdir``; returns the manifest."""
    recipe = load_recipe(recipe_path, settings.seed, (settings.width, settings.height))
    outdir = Path(outdir)
    crs = parse_crs(recipe["crs"])
    truth_rows = []
    for scene_index, (scene_name, spec) in enumerate(recipe["scenes"].items()):
        rng = np.random.default_rng([settings.seed, scene_index])
        scene = build_scene(scene_name, spec)
        renderer = Renderer(scene.mesh, scene.lighting, seed=settings.seed)
        scene_dir = outdir / scene_name
        log.info("scene %s: %d triangles", scene_name, len(scene.mesh.triangles))
        write_labelled_mesh_ply(
            scene_dir / "mesh_true.ply",
            scene.origin.to_campaign(scene.mesh.vertices),
            scene.mesh.triangles,
            scene.mesh.classes,
            comments=[f"crs {crs_label(crs)}", "face property class: ETRIMS index (facade3d.classes.ETRIMS)"],
        )
        survey, survey_ids = _survey(scene, spec, rng, recipe["survey_sigma_m"], SurveyOptions.of(recipe))
        gcp_points = []
        for view_index, (view_name, view) in enumerate(spec["views"].items()):
            camera = view_camera(scene, view, settings.width, settings.height)
            right = camera.shifted(recipe["stereo_baseline_m"])
            log.info("rendering %s/%s at %dx%d", scene_name, view_name, camera.width, camera.height)
            left = renderer.render(camera, settings.supersample, noise_seed=2 * view_index)
            partner = renderer.render(right, settings.supersample, noise_seed=2 * view_index + 1)
            write_jpeg(scene_dir / f"{view_name}.jpg", left.photo, camera.focal_px)
            write_jpeg(scene_dir / f"{view_name}_right.jpg", partner.photo, camera.focal_px)
            write_npy(scene_dir / f"{view_name}_depth.npy", left.depth)
            write_png(scene_dir / f"{view_name}_labels.png", left.labels)
            write_png(scene_dir / f"{view_name}_labels_rgb.png", ETRIMS.colorize(left.labels))
            write_json(
                scene_dir / f"{view_name}_camera.json",
                {
                    "crs": crs_label(crs),
                    "local_origin": scene.origin.as_dict(),
                    "camera": camera.as_dict(),
                    "stereo_camera": right.as_dict(),
                    "stereo_baseline_m": recipe["stereo_baseline_m"],
                    "depth": "z along the optical axis, metres, float32, NaN where no surface",
                },
            )
            for wall_name in view["facades"]:
                wall = scene.walls[wall_name]
                gcp_points += _gcps(
                    renderer,
                    camera,
                    wall,
                    survey,
                    survey_ids[wall_name],
                    f"{view_name}.jpg",
                    rng,
                    recipe["gcp_pixel_sigma_px"],
                    SurveyOptions.of(recipe),
                )
                truth_rows += _truth(facade_id(scene_name, wall_name), wall)
        gcp_ids = {p.name for p in gcp_points}
        survey.loc[survey["id"].isin(gcp_ids), "code"] = "gcp"
        survey_table = survey.copy()
        survey_table[["E", "N", "H"]] = scene.origin.to_campaign(survey[["E", "N", "H"]].to_numpy())
        with atomic_path(scene_dir / "survey.csv") as tmp:
            write_survey(tmp, survey_table)
        campaign_gcps = [
            GroundControlPoint(p.name, tuple(scene.origin.to_campaign(np.array([p.geo]))[0]), p.pixel, p.image, p.role) for p in gcp_points
        ]
        with atomic_path(scene_dir / "gcp_list.txt") as tmp:
            write_gcp_list(tmp, GcpList(crs, tuple(campaign_gcps)))
        lon, lat = geographic_position(crs, *spec["corner"][:2])
        write_json(
            scene_dir / "scene.json",
            {
                "crs": crs_label(crs),
                "local_origin": scene.origin.as_dict(),
                "corner_wgs84_lon_lat": [round(lon, 7), round(lat, 7)],
                "walls": {name: _wall_record(wall) for name, wall in scene.walls.items()},
                "mesh_true": "mesh_true.ply: campaign CRS, double precision, face class = ETRIMS index",
            },
        )
    with atomic_path(outdir / "samples.tsv") as tmp:
        sample_sheet(recipe, outdir, settings).to_csv(tmp, sep="\t", index=False, lineterminator="\n")
    with atomic_path(outdir / "ground_truth.csv") as tmp:
        pd.DataFrame(truth_rows).to_csv(tmp, index=False, lineterminator="\n", float_format="%.4f")
    manifest = {
        "recipe": str(recipe_path),
        "recipe_version": recipe["version"],
        "settings": settings.__dict__,
        "files": {
            name: {"bytes": (outdir / name).stat().st_size, "sha256": sha256_file(outdir / name)}
            for name in campaign_files(recipe)
            if name != "manifest.json"
        },
    }
    write_json(outdir / "manifest.json", manifest)
    log.info(
        "campaign written to %s: %d files, %.1f MB",
        outdir,
        len(manifest["files"]) + 1,
        sum(f["bytes"] for f in manifest["files"].values()) / 1e6,
    )
    return manifest


def sample_sheet(recipe: dict, outdir: str | PathLike[str], settings: CampaignSettings) -> pd.DataFrame:
    """The campaign's sample sheet (one row per wall of each view), computed without rendering."""
    outdir = Path(outdir)
    rows = []
    for scene_name, spec in recipe["scenes"].items():
        scene = build_scene(scene_name, spec)
        scene_dir = outdir / scene_name
        for view_name, view in spec["views"].items():
            camera = view_camera(scene, view, settings.width, settings.height)
            for wall_name in view["facades"]:
                wall = scene.walls[wall_name]
                corners = _visible_corners(camera, wall, f"{scene_name}/{view_name}")
                rows.append(
                    {
                        "facade": facade_id(scene_name, wall_name),
                        "image": str(scene_dir / f"{view_name}.jpg"),
                        "corners": ";".join(f"{x:.2f},{y:.2f}" for x, y in corners),
                        "width_m": f"{wall.width:g}",
                        "height_m": f"{wall.height:g}",
                        "survey": str(scene_dir / "survey.csv"),
                        "gcp": str(scene_dir / "gcp_list.txt"),
                        "focal_px": f"{camera.focal_px:.3f}",
                        "cx_px": "",
                        "cy_px": "",
                        "stereo_image": str(scene_dir / f"{view_name}_right.jpg"),
                        "stereo_baseline_m": f"{recipe['stereo_baseline_m']:g}",
                        "reference_mesh": str(scene_dir / "mesh_true.ply"),
                    }
                )
    return pd.DataFrame(rows)


def check_sheet_matches(configured: pd.DataFrame, generated: pd.DataFrame, configured_path: str) -> None:
    """InputError when the configured sheet's rows for campaign facades differ from the generated ones
    (e.g. after changing the image size: copy results/campaign/samples.tsv into the sheet)."""
    configured = configured.set_index("facade", drop=False)
    for _, row in generated.iterrows():
        facade = row["facade"]
        if facade not in configured.index:
            continue
        mine = configured.loc[facade]
        for column in ("image", "survey", "gcp", "stereo_image"):
            if str(mine[column]) != row[column]:
                raise InputError(
                    configured_path,
                    f"{column} {mine[column]!r} differs from the generated campaign's {row[column]!r}",
                    row=f"facade {facade!r}",
                )
        expected = np.array([[float(v) for v in p.split(",")] for p in row["corners"].split(";")])
        given = np.array([[float(v) for v in p.split(",")] for p in str(mine["corners"]).split(";")]) if mine["corners"] else None
        if given is None or given.shape != expected.shape or np.abs(given - expected).max() > 0.01:
            raise InputError(
                configured_path,
                f"corners {mine['corners']!r} differ from the generated {row['corners']!r}; "
                "the campaign was generated with other settings: copy results/campaign/samples.tsv into the sheet",
                row=f"facade {facade!r}",
            )
        for column in ("width_m", "height_m", "focal_px", "stereo_baseline_m"):
            if abs(float(mine[column]) - float(row[column])) > 1e-3:
                raise InputError(
                    configured_path, f"{column} {mine[column]} differs from the generated {row[column]}", row=f"facade {facade!r}"
                )


def _visible_corners(camera: PinholeCamera, wall: Facade, where: str) -> np.ndarray:
    """The wall rectangle's corners (TL, TR, BR, BL) in the photo; ValueError when outside it."""
    pixels, depth = camera.project(wall.corners())
    inside = (
        (depth > 0) & (pixels[:, 0] >= 0) & (pixels[:, 0] <= camera.width - 1) & (pixels[:, 1] >= 0) & (pixels[:, 1] <= camera.height - 1)
    )
    if not inside.all():
        raise ValueError(f"{where}: corners of wall {wall.name} fall outside the photo: {pixels.round(1).tolist()}")
    return pixels


def _wall_record(wall: Facade) -> dict:
    record = wall.as_dict()
    record["openings"] = [
        {
            "name": o.name,
            "kind": o.kind,
            "s0": o.s0,
            "t0": o.t0,
            "width": o.width,
            "height": o.height,
            "depth": o.depth,
            "arch": o.arch,
            "hollow": o.hollow,
        }
        for o in wall.openings
    ]
    record["ledges"] = [
        {"name": ledge.name, "s0": ledge.s0, "t0": ledge.t0, "width": ledge.width, "height": ledge.height, "depth": ledge.depth}
        for ledge in wall.ledges
    ]
    return record


def _truth(facade: str, wall: Facade) -> list[dict]:
    """Ground-truth rows: protrusion positive into the wall (the paper's Table 1 sign);
    ledges negative (they stand proud); hollow openings have none (NaN)."""
    rows = []
    for o in wall.openings:
        rows.append(
            {
                "facade": facade,
                "element": o.name,
                "class": o.kind,
                "description": o.description,
                "protrusion_m": np.nan if o.hollow else o.depth,
                "hollow": o.hollow,
                "s_min_m": o.s0,
                "s_max_m": o.s0 + o.width,
                "t_min_m": o.t0,
                "t_max_m": o.t0 + o.height,
            }
        )
    for ledge in wall.ledges:
        rows.append(
            {
                "facade": facade,
                "element": ledge.name,
                "class": "ledge",
                "description": ledge.description,
                "protrusion_m": -ledge.depth,
                "hollow": False,
                "s_min_m": ledge.s0,
                "s_max_m": ledge.s0 + ledge.width,
                "t_min_m": ledge.t0,
                "t_max_m": ledge.t0 + ledge.height,
            }
        )
    return rows


@dataclass(frozen=True)
class SurveyOptions:
    """How a recipe's surveyor works (recipe keys of the same names; the defaults are the demo's).

    corners : also survey the wall's four corners; outlines : survey the openings' outlines;
    back_points : survey each closed opening's back face (3 x 3 points); gcp_inset_m : how far inside the wall's corners the control
    points are sought; gcp_at_openings : also put control points at openings' corners.
    """

    corners: bool = False
    outlines: bool = True
    back_points: bool = False
    gcp_inset_m: float = GCP_INSET_M
    gcp_at_openings: bool = False

    @classmethod
    def of(cls, recipe: dict) -> SurveyOptions:
        keys = {
            "corners": "survey_corners",
            "outlines": "survey_outlines",
            "back_points": "survey_back_points",
            "gcp_inset_m": "gcp_inset_m",
            "gcp_at_openings": "gcp_at_openings",
        }
        return cls(**{field: recipe[key] for field, key in keys.items() if key in recipe})


def _survey(
    scene: Scene, spec: dict, rng: np.random.Generator, sigma: float, options: SurveyOptions = SurveyOptions()
) -> tuple[pd.DataFrame, dict[str, list[int]]]:
    """Survey points on every wall a view shows (local metres, noisy), and the control point candidates per wall
    (its wall points, and with ``gcp_at_openings`` the openings' corners)."""
    shown = sorted({w for view in spec["views"].values() for w in view["facades"]}, key=list(scene.walls).index)
    rows, wall_points = [], {}
    for name in shown:
        wall = scene.walls[name]
        s, t = np.meshgrid(
            np.arange(SURVEY_GRID_M / 2, wall.width, SURVEY_GRID_M), np.arange(SURVEY_GRID_M / 2, wall.height, SURVEY_GRID_M)
        )
        st = np.column_stack([s.ravel(), t.ravel()])
        free = np.ones(len(st), dtype=bool)
        for element in wall.openings + wall.ledges:
            free &= ~element.contains(st, margin=0.1)
        start = len(rows)
        rows += [(wall.point(a, b), "wall") for a, b in st[free]]
        if options.corners:
            rows += [
                (wall.point(a, b), "corner") for a, b in [(0.0, 0.0), (wall.width, 0.0), (wall.width, wall.height), (0.0, wall.height)]
            ]
        wall_points[name] = list(range(start, len(rows)))
        for opening in wall.openings:
            outline = opening.outline()
            first = len(rows)
            for a, b in _densify(np.vstack([outline, outline[:1]]), OUTLINE_STEP_M) if options.outlines else ():
                rows.append((wall.point(a, b), "opening"))
            if options.gcp_at_openings and options.outlines:  # the outline's first two vertices: the opening's bottom corners
                wall_points[name] += [
                    first + k
                    for k, (a, b) in enumerate(_densify(np.vstack([outline, outline[:1]]), OUTLINE_STEP_M))
                    if min(np.hypot(a - outline[:2, 0], b - outline[:2, 1])) < 1e-9
                ]
            if options.back_points and not opening.hollow:
                for a in np.linspace(opening.s0 + 0.25 * opening.width, opening.s0 + 0.75 * opening.width, 3):
                    for b in np.linspace(opening.t0 + 0.2 * opening.height, opening.t0 + 0.6 * opening.height, 3):
                        rows.append((wall.point(a, b, -opening.depth), "opening"))
        for ledge in wall.ledges:
            a = np.array([ledge.s0 + 0.02, ledge.s0 + ledge.width - 0.02])
            for b in np.linspace(ledge.t0 + 0.1, ledge.t0 + ledge.height - 0.02, 5):
                rows += [(wall.point(x, b, ledge.depth), "ledge") for x in a]
    points = np.array([p for p, _ in rows]) + rng.normal(0.0, sigma, (len(rows), 3))
    table = pd.DataFrame(
        {
            "id": [f"P{i + 1:04d}" for i in range(len(rows))],
            "E": points[:, 0],
            "N": points[:, 1],
            "H": points[:, 2],
            "code": [c for _, c in rows],
        }
    )
    return table, wall_points


def _densify(polyline: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` metres along a polyline (its vertices included, the closing one not)."""
    out = []
    for a, b in zip(polyline[:-1], polyline[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out += [a + (b - a) * k / n for k in range(n)]
    return np.array(out)


def _gcps(
    renderer,
    camera,
    wall: Facade,
    survey: pd.DataFrame,
    candidates: list[int],
    image: str,
    rng,
    pixel_sigma: float,
    options: SurveyOptions = SurveyOptions(),
) -> list[GroundControlPoint]:
    """Up to 8 control points among the wall's survey points (corners of the wall first,
    then spread over it), each visible in the photo; every 4th is a check point."""
    local = survey[["E", "N", "H"]].to_numpy()[candidates]
    st = wall.to_facade(local)[:, :2]
    inset = options.gcp_inset_m
    targets = [
        (inset, inset),
        (wall.width - inset, inset),
        (wall.width - inset, wall.height - inset),
        (inset, wall.height - inset),
        (wall.width / 2, wall.height / 2),
        (wall.width / 4, wall.height * 0.7),
        (wall.width * 0.75, wall.height * 0.3),
        (wall.width / 2, wall.height * 0.85),
    ]
    chosen: list[int] = []
    for target in targets:
        order = np.argsort(np.linalg.norm(st - np.array(target), axis=1))
        for k in order:
            index = candidates[k]
            if index in chosen:
                continue
            exact = wall.point(*st[k])
            pixel, depth = camera.project(exact[None, :])
            direction = (exact - camera.center) / np.linalg.norm(exact - camera.center)
            t, _, _ = renderer.cast(camera.center, direction[None, :])
            if depth[0] > 0 and abs(t[0] - np.linalg.norm(exact - camera.center)) < 0.01:
                chosen.append(index)
                break
    points = []
    for n, index in enumerate(chosen):
        row = survey.iloc[index]
        exact = wall.point(*wall.to_facade(local[candidates.index(index)][None, :])[0, :2])
        pixel = camera.project(exact[None, :])[0][0] + rng.normal(0.0, pixel_sigma, 2)
        role = "check" if n % CHECK_POINT_EVERY == CHECK_POINT_EVERY - 1 else "control"
        points.append(GroundControlPoint(row["id"], (row["E"], row["N"], row["H"]), (float(pixel[0]), float(pixel[1])), image, role))
    return points
