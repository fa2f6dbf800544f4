"""Shared fixtures: a small synthetic campaign generated once per test session."""

import locale
from pathlib import Path

import pytest
import yaml

from facade3d.synth.campaign import CampaignSettings, generate_campaign, load_recipe

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "resources" / "demo_campaign.v1.yaml"
GENERATOR = REPO / "resources" / "generalization_campaign.v2.yaml"
SMALL = CampaignSettings(width=480, height=360, seed=2100)
#: The fixtures that render a synthetic campaign (seconds each, once per session; once per mutant under mutmut).
CAMPAIGNS = {"small_campaign", "unseen_campaign"}


def pytest_collection_modifyitems(items):
    """Mark ``campaign`` every test that needs a rendered campaign, directly or through another fixture:
    ``-m "not campaign"`` keeps the tests on small in-memory inputs (benchmarks/mutation.py's fast selections)."""
    for item in items:
        if CAMPAIGNS & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.campaign)


@pytest.fixture(scope="session")
def recipe():
    return load_recipe(RECIPE)


@pytest.fixture(scope="session")
def small_campaign(tmp_path_factory):
    """(outdir, manifest) of the demo campaign rendered at 480x360."""
    outdir = tmp_path_factory.mktemp("campaign")
    manifest = generate_campaign(RECIPE, outdir, SMALL)
    return outdir, manifest


@pytest.fixture
def one_thread():
    """One torch thread: the test machines' cores are shared, and oversubscribed threads slow torch down tenfold."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="session")
def unseen_campaign(tmp_path_factory):
    """(outdir, recipe path) of two facades of the generalization recipe, seed 7100, at 640x480."""
    outdir = tmp_path_factory.mktemp("unseen")
    generator = yaml.safe_load(GENERATOR.read_text())
    generator["draw"]["facades"] = 2
    path = outdir / "generator.yaml"
    path.write_text(yaml.safe_dump(generator))
    generate_campaign(path, outdir, CampaignSettings(width=640, height=480, seed=7100))
    return outdir, path


def browser_required() -> bool:
    """Whether the headless-browser checks must run (FACADE3D_BROWSER_TEST set, as under CI)."""
    import os

    return bool(os.environ.get("FACADE3D_BROWSER_TEST"))


def chromium(url: str, *args: str, timeout: int = 180):
    """Headless Chromium on ``url`` with software WebGL (SwiftShader) and console logging to stderr: the finished process."""
    import subprocess

    command = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"]
    command += ["--enable-logging=stderr", "--v=0", "--window-size=900,600", "--virtual-time-budget=30000", *args, url]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def console_errors(stderr: str) -> list[str]:
    """The page's console messages in Chromium's log (which does not tell their level): any but SwiftShader's
    performance notes ("GPU stall due to ReadPixels") counts, uncaught exceptions included."""
    lines = [line for line in stderr.splitlines() if ":CONSOLE" in line]
    return [line for line in lines if "GL Driver Message (OpenGL, Performance" not in line]


@pytest.fixture
def ascii_locale():
    """The C locale's ASCII as Python's default text encoding (a user's LANG=C, or Windows' cp1252 alike)."""
    saved = locale.setlocale(locale.LC_CTYPE)
    locale.setlocale(locale.LC_CTYPE, "C")
    try:
        if locale.getpreferredencoding(False).lower() in ("utf-8", "utf8"):
            pytest.skip("Python runs in UTF-8 mode here: the locale cannot change the default text encoding")
        yield
    finally:
        locale.setlocale(locale.LC_CTYPE, saved)
