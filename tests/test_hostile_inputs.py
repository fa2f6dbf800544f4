"""The catalogue of hostile but realistic inputs (issue 19), one table.

Each case mutates a small campaign a user brings (one wall, 320x240 photo, survey, control
points, all consistent) the way a new user gets it wrong, and must end with a message naming
the file and the problem before the first job, with nothing written and every user file
byte-identical. Most cases run the checks of ``facade3d check-inputs`` (the library function
the workflow runs at DAG time and in each ``inputs`` job, here with every image decoded);
brought weights run the ``check_weights`` rule's function; a few run ``snakemake -n``; one real
run checks what a run must never do (write over a brought checkpoint, lose a control point).
"""

import hashlib
import json
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import REPO
from PIL import Image
from pyproj import Transformer

from facade3d.checkpoint import SHIPPED_SEGMENTATION
from facade3d.cli import main
from facade3d.errors import InputErrors
from facade3d.models import check_brought_weights

E0, N0, H0 = 502000.0, 3931000.0, 3.0  # the wall's bottom-left corner, EPSG:2100
CAMERA = np.array([E0 + 5.0, N0 - 20.0, H0 + 4.0])  # 20 m in front of a 10 x 8 m wall, looking north
FOCAL, SIZE = 300.0, (320, 240)
CONTROLS = {"G1": (1, 1), "G2": (9, 1), "G3": (9, 7), "G4": (1, 7), "G5": (5, 4), "G6": (3, 5.5)}  # (s, t) on the wall, m
CHECKS = {"K1": (7, 3), "K2": (4, 2)}
OK = "inputs ok"


def wall_point(s: float, t: float) -> np.ndarray:
    return np.array([E0 + s, N0, H0 + t])


def project(points) -> np.ndarray:
    """Pixels (n, 2) of points (n, 3) in the campaign's photo (a pinhole camera facing the wall)."""
    points = np.atleast_2d(points)
    distance = points[:, 1] - CAMERA[1]
    u = (SIZE[0] - 1) / 2 + FOCAL * (points[:, 0] - CAMERA[0]) / distance
    v = (SIZE[1] - 1) / 2 - FOCAL * (points[:, 2] - CAMERA[2]) / distance
    return np.column_stack([u, v])


def gcp_line(name: str, geo, pixel, photo: str = "photo.jpg", role: str = "") -> str:
    return f"{geo[0]:.4f} {geo[1]:.4f} {geo[2]:.4f} {pixel[0]:.2f} {pixel[1]:.2f} {photo} {name} {role}".rstrip()


def user_campaign(root: Path, photo: str = "photo.jpg") -> Path:
    """A valid one-wall campaign as a user brings it: photo, survey (wall grid, corners), control and check points, sheet."""
    root.mkdir(parents=True)
    pixels = np.random.default_rng(0).integers(0, 255, (SIZE[1], SIZE[0], 3), dtype=np.uint8)
    Image.fromarray(pixels).save(root / photo, quality=90)
    rows = [(f"W{i:03d}", wall_point(s, t), "wall") for i, (s, t) in enumerate((s, t) for s in range(11) for t in range(9))]
    rows += [(f"C{i}", wall_point(s, t), "corner") for i, (s, t) in enumerate(((0, 0), (10, 0), (10, 8), (0, 8)))]
    (root / "survey.csv").write_text("id,E,N,H,code\n" + "".join(f"{i},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f},{code}\n" for i, p, code in rows))
    quoted = f'"{photo}"' if " " in photo else photo
    lines = [gcp_line(name, wall_point(*st), project(wall_point(*st))[0], quoted) for name, st in CONTROLS.items()]
    lines += [gcp_line(name, wall_point(*st), project(wall_point(*st))[0], quoted, "check") for name, st in CHECKS.items()]
    (root / "gcp_list.txt").write_text("EPSG:2100\n" + "\n".join(lines) + "\n")
    corners = ";".join(
        f"{x:.2f},{y:.2f}" for x, y in project(np.array([wall_point(0, 8), wall_point(10, 8), wall_point(10, 0), wall_point(0, 0)]))
    )
    (root / "samples.tsv").write_text(
        "facade\timage\tcorners\twidth_m\theight_m\tsurvey\tgcp\tfocal_px\n"
        f"wall_a\t{root / photo}\t{corners}\t10\t8\t{root / 'survey.csv'}\t{root / 'gcp_list.txt'}\t{FOCAL:g}\n"
    )
    return root


def snapshot(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder``, by relative path."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- mutations: each changes the campaign in folder c the way a user gets it wrong ----------------------------


def cells(**values) -> Callable[[Path], None]:
    """Set cells of the sheet's first row (``{c}`` is the campaign folder)."""

    def mutate(c: Path) -> None:
        table = pd.read_csv(c / "samples.tsv", sep="\t", dtype=str, keep_default_na=False)
        for column, value in values.items():
            table.loc[0, column] = value.format(c=c)
        table.to_csv(c / "samples.tsv", sep="\t", index=False)

    return mutate


def sheet_text(change: Callable[[str], str]) -> Callable[[Path], None]:
    def mutate(c: Path) -> None:
        (c / "samples.tsv").write_text(change((c / "samples.tsv").read_text()))

    return mutate


def corners(points) -> Callable[[Path], None]:
    return cells(corners=";".join(f"{x:g},{y:g}" for x, y in points))


GOOD_CORNERS = project(np.array([wall_point(0, 8), wall_point(10, 8), wall_point(10, 0), wall_point(0, 0)])).round(2)


def text(name: str, change: Callable[[str], str]) -> Callable[[Path], None]:
    def mutate(c: Path) -> None:
        (c / name).write_text(change((c / name).read_text()))

    return mutate


def data(name: str, change: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def mutate(c: Path) -> None:
        (c / name).write_bytes(change((c / name).read_bytes()))

    return mutate


def gcp_points(change: Callable[[list[str]], list[str]], header: str = "EPSG:2100") -> Callable[[Path], None]:
    """Rewrite the control file's point lines (and header)."""
    return text("gcp_list.txt", lambda t: "\n".join([header, *change(t.splitlines()[1:])]) + "\n")


def controls_at(spots: dict[str, tuple[float, float]], pixels: Callable[[np.ndarray], np.ndarray] = project) -> Callable[[Path], None]:
    """Replace the control points by points at wall positions ``spots`` (check points kept), seen at ``pixels(geo)``."""
    lines = [gcp_line(name, wall_point(*st), pixels(wall_point(*st))[0]) for name, st in spots.items()]
    return gcp_points(lambda old: lines + [line for line in old if line.endswith("check")])


def survey_in(crs: str) -> Callable[[Path], None]:
    """The survey's numbers transformed into another CRS (the config still says EPSG:2100)."""

    def mutate(c: Path) -> None:
        table = pd.read_csv(c / "survey.csv", dtype={"id": str})
        table["E"], table["N"] = Transformer.from_crs("EPSG:2100", crs, always_xy=True).transform(table["E"], table["N"])
        table.to_csv(c / "survey.csv", index=False, float_format="%.8f")

    return mutate


def exif_turned(c: Path) -> None:
    exif = Image.Exif()
    exif[0x0112] = 6  # viewers turn it 90 degrees clockwise
    Image.open(c / "photo.jpg").save(c / "photo.jpg", exif=exif)


def photo_with_spaces(c: Path) -> None:
    (c / "photo.jpg").rename(c / "north wall.jpg")
    cells(image="{c}/north wall.jpg")(c)
    text("gcp_list.txt", lambda t: t.replace(" photo.jpg ", ' "north wall.jpg" '))(c)


def shift(dx: float) -> Callable[[list[str]], list[str]]:
    """Control file lines with their easting moved by ``dx`` metres (a typo in the survey's station)."""
    return lambda lines: [" ".join([f"{float(line.split()[0]) + dx:.4f}", *line.split()[1:]]) for line in lines]


def pixels_moved(names, du: float = 400.0) -> Callable[[list[str]], list[str]]:
    """Control file lines with the pixels of points ``names`` moved ``du`` to the right (off a 320 px photo)."""

    def move(line: str) -> str:
        fields = line.split()
        return " ".join([*fields[:3], f"{float(fields[3]) + du:.2f}", *fields[4:]]) if fields[6] in names else line

    return lambda lines: [move(line) for line in lines]


@dataclass(frozen=True)
class Case:
    id: str
    mutate: Callable[[Path], None]
    expected: str | tuple[str, ...]  # fragments of the message (``{c}``: the campaign folder), or OK
    crs: str = "EPSG:2100"


CHECK_CASES = [
    # the sample sheet
    Case("sheet-missing-column", sheet_text(lambda t: t.replace("\tgcp\t", "\tcontrol\t")), "missing column(s): gcp"),
    Case("sheet-unknown-column", sheet_text(lambda t: t.replace("focal_px", "focal")), "unknown column(s): focal"),
    Case("sheet-comma-separated", sheet_text(lambda t: t.replace("\t", ",")), "missing column(s): facade, image"),
    Case("sheet-no-rows", sheet_text(lambda t: t.splitlines()[0] + "\n"), "samples.tsv: no rows"),
    Case("sheet-duplicate-id", sheet_text(lambda t: t + t.splitlines()[1] + "\n"), "facade id 'wall_a' duplicates row 1"),
    Case("sheet-id-shell-metacharacters", cells(facade="a;rm -rf ~"), "facade id 'a;rm -rf ~' must match [A-Za-z0-9_-]+"),
    Case("sheet-id-reserved", cells(facade="models"), "facade id 'models' is reserved"),
    Case("corners-three-points", corners(GOOD_CORNERS[:3]), "corners: expected 4 points"),
    Case("corners-counter-clockwise", corners(GOOD_CORNERS[[0, 3, 2, 1]]), "corners are counter-clockwise"),
    Case("corners-crossing", corners(GOOD_CORNERS[[0, 1, 3, 2]]), "self-intersecting or non-convex"),
    Case("corners-outside-the-photo", corners(GOOD_CORNERS + [150, 0]), "corners: point(s) 2, 3 outside the 320x240 image"),
    Case("corners-not-numbers", cells(corners="84,59;234,59;234,x;84,179"), "non-numeric corner"),
    Case("size-half-given", cells(height_m=""), "give both width_m and height_m or neither"),
    Case("size-negative", cells(width_m="-10"), "width_m must be a positive number"),
    Case("focal-not-a-number", cells(focal_px="300px"), "focal_px '300px' is not a number"),
    Case("stereo-without-baseline", cells(stereo_image="{c}/photo.jpg"), "stereo_image needs stereo_baseline_m"),
    # the photo
    Case("photo-missing", cells(image="{c}/phot.jpg"), "image file {c}/phot.jpg does not exist"),
    Case("photo-path-to-a-text-file", cells(image="{c}/sub/../survey.csv"), "survey.csv: not a readable image"),
    Case("photo-empty-file", data("photo.jpg", lambda b: b""), "photo.jpg: not a readable image"),
    Case("photo-truncated", data("photo.jpg", lambda b: b[: len(b) // 2]), "photo.jpg: not a readable image (image file is truncated"),
    Case("photo-exif-turned", exif_turned, "photo.jpg: EXIF orientation 6: viewers show this photo turned"),
    # the survey
    Case("survey-missing", cells(survey="{c}/survey.txt"), "survey file {c}/survey.txt does not exist"),
    Case(
        "survey-not-a-number", text("survey.csv", lambda t: t.replace(",3.0000,wall", ",x,wall", 1)), "line 2 (id 'W000'): H coordinate 'x'"
    ),
    Case("survey-missing-column", text("survey.csv", lambda t: t.replace(",code\n", ",kind\n", 1)), "missing column(s) code"),
    Case("survey-duplicate-id", text("survey.csv", lambda t: t.replace("W001,", "W000,", 1)), "duplicated point id(s): W000"),
    Case("survey-header-only", text("survey.csv", lambda t: t.splitlines()[0] + "\n"), "survey.csv: no survey points"),
    Case("survey-not-text", data("survey.csv", lambda b: b"\xff\xfe\x00" + b), "survey.csv: not a readable CSV"),
    Case("survey-in-lon-lat", survey_in("EPSG:4326"), "outside EPSG:2100's area of use"),
    Case("survey-lon-lat-named-as-degrees", survey_in("EPSG:4326"), "look like degrees: numbers of another CRS?"),
    Case("survey-in-utm", survey_in("EPSG:32635"), ("survey.csv and these control points are", "km apart: different CRS?")),
    # the control points
    Case("gcp-missing", cells(gcp="{c}/gcp.txt"), "gcp file {c}/gcp.txt does not exist"),
    Case("gcp-bad-header", gcp_points(lambda lines: lines, header="WGS99"), "gcp_list.txt, line 1: bad header"),
    Case("gcp-header-lon-lat-over-metres", gcp_points(lambda lines: lines, header="EPSG:4326"), "do not lie on the Earth in EPSG:4326"),
    Case(
        "gcp-header-utm-over-greek-grid",
        gcp_points(lambda lines: lines, header="EPSG:32635"),
        ("gcp_list.txt, row 1", "km apart: different CRS?"),
    ),
    Case("gcp-shifted-2-km", gcp_points(shift(2000.0)), "and these control points are 2.0 km apart: different CRS?"),
    Case("gcp-empty", text("gcp_list.txt", lambda t: ""), "gcp_list.txt: empty file"),
    Case("gcp-not-text", data("gcp_list.txt", lambda b: b"\xff\xfe" + b), "gcp_list.txt: not a UTF-8 text file"),
    Case("gcp-two-controls", gcp_points(lambda lines: lines[:2]), "2 control point(s); at least 3 are needed"),
    Case("gcp-only-checks", gcp_points(lambda lines: [f"{line} check" for line in lines[:6]]), "0 control point(s); at least 3"),
    Case(
        "gcp-three-controls-for-a-resection",
        gcp_points(lambda lines: lines[:3] + lines[6:]),
        "3 usable control point(s) (G1, G2, G3); at least 4 are needed, spread over the facade",
    ),
    Case(
        "gcp-collinear-along-the-bottom",
        controls_at({"B1": (1, 0.3), "B2": (4, 0.3), "B3": (7, 0.3), "B4": (9.5, 0.3)}),
        (
            "gcp_list.txt, row 1 (facade 'wall_a'): image photo.jpg: the control points B1, B2, B3, B4 lie on one line (",
            "add points above or below",
        ),
    ),
    Case(
        "gcp-bunched-in-a-corner",
        controls_at({"B1": (0.5, 0.5), "B2": (1.5, 0.6), "B3": (1.4, 1.5), "B4": (0.6, 1.3)}),
        "the control points B1, B2, B3, B4 span 10% of the facade's width and 12% of its height in the photo",
    ),
    Case(
        "gcp-seen-on-one-line",
        controls_at(CONTROLS, lambda geo: np.array([[project(geo)[0, 0], 120.0]])),
        "appear on one line in the photo",
    ),
    Case(
        "gcp-pixels-outside-the-photo",
        gcp_points(pixels_moved(("G1", "G2", "G3"))),
        "3 usable control point(s) (G4, G5, G6); at least 4 are needed",
    ),
    Case(
        "gcp-pixels-outside-named",
        gcp_points(pixels_moved(("G1", "G2", "G3", "G4", "G6"))),
        ("1 control point(s) for image photo.jpg; at least 3 are needed; not used: G1 (pixel (", "outside the photo (320x240)), G2"),
    ),
    Case(
        "gcp-other-photo",
        text("gcp_list.txt", lambda t: t.replace(" photo.jpg ", " IMG_0001.jpg ")),
        "0 control point(s) for image photo.jpg",
    ),
    Case("gcp-unknown-role", text("gcp_list.txt", lambda t: t.replace(" check", " chek", 1)), "role 'chek' is not one of control, check"),
    Case("gcp-not-finite", text("gcp_list.txt", lambda t: t.replace(f"{N0:.4f}", "nan", 1)), "line 2: coordinates must be finite"),
    Case("gcp-duplicate-point", gcp_points(lambda lines: lines + lines[:1]), "point 'G1' listed twice for image 'photo.jpg'"),
    Case("gcp-unbalanced-quotes", text("gcp_list.txt", lambda t: t.replace(" photo.jpg G1", ' "photo.jpg G1', 1)), "unbalanced quotes"),
    Case("gcp-photo-name-with-spaces-quoted", photo_with_spaces, OK),
    Case(
        "photo-name-with-semicolon",
        lambda c: ((c / "photo.jpg").rename(c / "wall;2.jpg"), cells(image="{c}/wall;2.jpg")(c)),
        "is one photo whose name holds ';', which separates a mosaic's photos: rename it",
    ),
    Case(
        "gcp-photo-name-with-spaces-unquoted",
        lambda c: (photo_with_spaces(c), text("gcp_list.txt", lambda t: t.replace('"', ""))(c)),
        "role 'G1' is not one of control, check (a photo name with spaces is quoted: \"north wall.jpg\")",
    ),
    # the configuration
    Case("crs-unknown", lambda c: None, "crs: unknown CRS 'EPSG:0'", crs="EPSG:0"),
    Case("crs-geographic", lambda c: None, "crs: EPSG:4326 is not a projected CRS", crs="EPSG:4326"),
    Case("crs-of-another-country", lambda c: None, "outside EPSG:27700's area of use", crs="EPSG:27700"),
    Case("baseline", lambda c: None, OK),
]


@pytest.mark.parametrize("case", CHECK_CASES, ids=lambda case: case.id)
def test_check_inputs_refuses_each_hostile_input_clearly(case, tmp_path, capsys, monkeypatch):
    """The mutation ends with its message (file and problem), exit code 2, nothing written and nothing changed."""
    campaign = user_campaign(tmp_path / "campaign")
    case.mutate(campaign)
    before = snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    code = main(["check-inputs", "--samples", str(campaign / "samples.tsv"), "--crs", case.crs])
    printed = capsys.readouterr()
    assert snapshot(tmp_path) == before
    if case.expected == OK:
        assert code == 0 and OK in printed.out, printed.err
    else:
        fragments = (case.expected,) if isinstance(case.expected, str) else case.expected
        assert code == 2 and all(f.format(c=campaign) in printed.err for f in fragments), printed.err


@pytest.fixture(scope="session")
def depth_checkpoint(tmp_path_factory):
    """A depth checkpoint (FCRN-18, random weights) with its provenance sidecar, as a user brings one."""
    import torch

    from facade3d.checkpoint import save_checkpoint
    from facade3d.depth.fcrn import FCRN

    torch.manual_seed(0)
    model = FCRN(18)
    path = tmp_path_factory.mktemp("weights") / "fcrn.pt"
    save_checkpoint(path, "fcrn-depth", model.config(), model.state_dict(), {"data": "a user's"}, target="relative")
    return path


def bring(source: Path, folder: Path) -> Path:
    """Copy a checkpoint and its sidecar into ``folder``."""
    folder.mkdir(exist_ok=True)
    for suffix in ("", ".json"):
        shutil.copy(f"{source}{suffix}", folder / f"{source.name}{suffix}")
    return folder / source.name


def with_changed_weights(path: Path) -> None:
    """The file's weights changed without its recorded checksum (a damaged or hand-edited file)."""
    import torch

    payload = torch.load(path, weights_only=True)
    name = next(iter(payload["state_dict"]))
    payload["state_dict"][name] = payload["state_dict"][name] + 1
    torch.save(payload, path)


WEIGHTS_CASES = [
    ("segmentation-as-depth", "depth", SHIPPED_SEGMENTATION, None, "holds a 'facade-segmentation' model, expected 'fcrn-depth'"),
    ("depth-as-segmentation", "segmentation", "depth", None, "holds a 'fcrn-depth' model, expected 'facade-segmentation'"),
    ("weights-changed", "depth", "depth", with_changed_weights, "checksum mismatch"),
    ("not-a-checkpoint", "depth", "depth", lambda p: p.write_text("weights\n"), "not a readable checkpoint"),
    ("replaced-beside-its-provenance", "segmentation", SHIPPED_SEGMENTATION, "provenance", "are not those its provenance"),
]


@pytest.mark.parametrize("case", WEIGHTS_CASES, ids=lambda case: case[0])
def test_brought_weights_are_refused_before_any_facade(case, tmp_path, depth_checkpoint):
    """check_weights' check: the problem named, the brought files byte-identical."""
    _, role, source, damage, expected = case
    path = bring(depth_checkpoint if source == "depth" else source, tmp_path / "mine")
    if damage == "provenance":  # another model's sidecar beside the file
        shutil.copy(f"{depth_checkpoint}.json", f"{path}.json")
    elif damage is not None:
        damage(path)
    before = snapshot(tmp_path)
    with pytest.raises(InputErrors, match=expected):
        check_brought_weights(**{role: path})
    assert snapshot(tmp_path) == before


# --- through Snakemake: the checks at DAG time, and one real run ------------------------------------------------


def snakemake(workdir: Path, *args: str, **popen):
    command = [sys.executable, "-m", "snakemake", "--cores", "2", *args]
    if popen:
        return subprocess.Popen(command, cwd=workdir, **popen)
    return subprocess.run(command, cwd=workdir, capture_output=True, text=True, timeout=900)


@pytest.fixture
def workdir(tmp_path):
    """A copy of the workflow (not of results) to run in."""
    folder = tmp_path / "workflow"
    folder.mkdir()
    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, folder / name)
    return folder


def user_config(path: Path, campaign: Path, **overrides) -> Path:
    """A config for the user's campaign (no demo campaign, no training set, no ground truth)."""
    config = {
        "samples": str(campaign / "samples.tsv"),
        "synthetic_campaign": {"enabled": False},
        "training_set": {"enabled": False},
        "ground_truth": "",
        **overrides,
    }
    path.write_text(yaml.safe_dump(config))
    return path


DRY_RUN_CASES = [
    (
        "depth-weights-missing",
        lambda c, w: {"depth": {"weights": str(c / "fcrm.pt")}},
        "depth.weights: the brought checkpoint {c}/fcrm.pt does not exist",
    ),
    (
        "segmentation-weights-missing",
        lambda c, w: {"segmentation": {"weights": str(c / "seg.pt")}},
        "segmentation.weights: the brought checkpoint {c}/seg.pt does not exist",
    ),
    ("crs-geographic", lambda c, w: {"crs": "EPSG:4326"}, "crs: EPSG:4326 is not a projected CRS"),
    ("ground-truth-missing", lambda c, w: {"ground_truth": str(c / "truth.csv")}, "{c}/truth.csv: ground_truth: no such file"),
    ("brought-weights-never-trained", lambda c, w: {"depth": {"weights": str(w)}}, "rule check_weights:"),
]


@pytest.mark.workflow
@pytest.mark.parametrize("case", DRY_RUN_CASES, ids=lambda case: case[0])
def test_the_workflow_refuses_at_dag_time(case, workdir, tmp_path, depth_checkpoint):
    """``snakemake -n``: a configured file that is not there is named; brought weights are checked, never trained."""
    name, overrides, expected = case
    campaign = user_campaign(tmp_path / "campaign")
    weights = bring(depth_checkpoint, campaign / "models")
    before = snapshot(campaign)
    result = snakemake(workdir, "-n", "--configfile", str(user_config(tmp_path / "user.yaml", campaign, **overrides(campaign, weights))))
    output = result.stdout + result.stderr
    assert expected.format(c=campaign) in output, output[-3000:]
    assert "rule train_depth" not in output and "rule train_segmentation" not in output
    assert (result.returncode == 0) == (name == "brought-weights-never-trained"), output[-3000:]
    assert "Empty file path" not in output  # ground_truth: "" is the documented "none"
    assert snapshot(campaign) == before and not (workdir / "results").exists()


@pytest.mark.workflow
def test_a_real_run_keeps_brought_weights_and_accounts_for_every_control_point(workdir, tmp_path, depth_checkpoint):
    """A photo named with spaces and shell metacharacters, brought depth weights, a control point outside the photo,
    one of another photo and a blunder: the depth stage runs, a second run in the same directory is refused while the
    first holds it, the brought checkpoint and every user file are byte-identical, and every control point is used or
    listed with its reason (inputs.json at check time, resection.json, and the depth scale fit the blunder stays out of)."""
    photo = "north wall $(touch pwned).jpg"
    campaign = user_campaign(tmp_path / "campaign", photo=photo)
    quoted = f'"{photo}"'
    blunder = wall_point(6, 6) + [1.0, 0, 0]  # 1 m off: 15 px from where the others put it
    extra = [
        gcp_line("OUT", wall_point(5, 2), [400.0, 150.0], quoted),
        gcp_line("OTHER", wall_point(5, 2), [100.0, 100.0], "IMG_0002.jpg"),
        gcp_line("BLUNDER", blunder, project(wall_point(6, 6))[0], quoted),
    ]
    (campaign / "gcp_list.txt").write_text((campaign / "gcp_list.txt").read_text() + "\n".join(extra) + "\n")
    weights = bring(depth_checkpoint, campaign / "models")
    before = snapshot(campaign)
    config = user_config(tmp_path / "user.yaml", campaign, depth={"weights": str(weights)})
    target = "results/wall_a/depth.npy"
    first = snakemake(workdir, target, "--configfile", str(config), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 300
    while not list((workdir / ".snakemake" / "locks").glob("*")) and first.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    second = snakemake(workdir, target, "--configfile", str(config))
    output = first.communicate(timeout=900)[0]
    assert first.returncode == 0, output[-3000:]
    # Snakemake checks its incomplete-output markers before it takes the lock: a second run that
    # builds its DAG while the first runs a job is refused for that job's output instead.
    refusal = second.stdout + second.stderr
    refused = "Directory cannot be locked" in refusal or "IncompleteFilesException" in refusal
    assert second.returncode != 0 and refused, refusal[-2000:]
    assert snapshot(campaign) == before  # the brought checkpoint's sha256 included
    assert "rule train_depth" not in output and not (workdir / "results" / "models" / "fcrn_resnet18.pt").exists()
    assert "Empty file path" not in output and not list(workdir.rglob("pwned")) and not list(tmp_path.rglob("pwned"))
    folder = workdir / "results" / "wall_a"
    checked = json.loads((folder / "inputs.json").read_text())["gcp"]
    every = {(name, "photo") for name in [*CONTROLS, *CHECKS, "OUT", "BLUNDER"]} | {("OTHER", "IMG_0002.jpg")}
    accounted = [(p["name"], "photo" if p["photo"] == photo else p["photo"]) for p in checked["used"] + checked["unused"]]
    assert sorted(accounted) == sorted(every)
    reasons = {p["name"]: p["reason"] for p in checked["unused"]}
    assert (
        reasons["OUT"] == "pixel (400.0, 150.0) outside the photo (320x240)"
        and "IMG_0002.jpg is not one of this facade's" in reasons["OTHER"]
    )
    resection = json.loads((folder / "resection.json").read_text())
    assert [p["name"] for p in resection["unused_control_points"] if "blunder" in p["reason"]] == ["BLUNDER"]
    fit = json.loads((folder / "depth.json").read_text())["scale_fit"]
    assert fit["rejected_by_resection"] == ["BLUNDER"] and "BLUNDER" not in fit["control_points"]
    assert sorted(fit["control_points"] + fit["outliers"] + fit["rejected_by_resection"] + fit["off_the_facade"]) == sorted(
        [*CONTROLS, "BLUNDER", "OUT"]
    )
    assert json.loads((workdir / "results" / "models" / "brought_weights.json").read_text())["depth"]["path"] == str(weights)
