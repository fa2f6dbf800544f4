"""Each job imports only what its stage uses: every job is a fresh interpreter, and torch, open3d
or matplotlib cost it about a second each to import."""

import ast
import json
import os
import subprocess
import sys

import pytest
from conftest import REPO

HEAVY = ("torch", "open3d", "pymeshlab", "trimesh", "matplotlib", "ezdxf", "laspy", "shapely")
#: The heavy packages each script of a facade or campaign job may load with its imports; a stage
#: that uses another one imports it inside the call that needs it.
ALLOWED = {
    "check_inputs": set(),
    "mosaic": set(),
    "rectify": set(),
    "resect": set(),
    "depth": set(),
    "segment": {"torch"},
    "elements": set(),
    "cloud": set(),
    "features": set(),
    "register": {"matplotlib"},
    "mesh": set(),
    "evaluate": set(),
    "heritage": {"ezdxf", "shapely"},
    "viewer": set(),
    "table1": set(),
    "summary": set(),
}


def loaded(code: str) -> set[str]:
    """The packages of HEAVY in ``sys.modules`` after ``code`` ran in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps([p for p in {HEAVY!r} if p in sys.modules]))"
    path = os.pathsep.join(p for p in (str(REPO / "src"), os.environ.get("PYTHONPATH", "")) if p)
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env={**os.environ, "PYTHONPATH": path}, timeout=300
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return set(json.loads(result.stdout.splitlines()[-1]))


@pytest.mark.parametrize("script", sorted(ALLOWED))
def test_a_job_script_imports_no_heavy_package_its_stage_does_not_use(script):
    tree = ast.parse((REPO / "workflow" / "scripts" / f"{script}.py").read_text())
    imports = "\n".join(ast.unparse(node) for node in tree.body if isinstance(node, (ast.Import, ast.ImportFrom)))
    assert loaded(imports) <= ALLOWED[script]


def test_feature_clearing_and_the_depth_preview_run_without_open3d_matplotlib_or_torch():
    code = """
import numpy as np
from facade3d.classes import ETRIMS
from facade3d.cloud import VERTEX
from facade3d.depth.facade import preview
from facade3d.features import FeatureSettings, identify_features
rng = np.random.default_rng(0)
cloud = np.zeros(3000, dtype=VERTEX)
cloud["x"], cloud["y"], cloud["z"] = rng.uniform(0, 5, 3000), rng.uniform(0, 4, 3000), rng.normal(10, 0.01, 3000)
cloud["class"], cloud["u"], cloud["v"] = ETRIMS.index("window"), rng.integers(0, 256, 3000), rng.integers(0, 256, 3000)
identify_features(cloud, ETRIMS, (0.02, 0.02), FeatureSettings())
preview(rng.uniform(5, 10, (8, 8)))
"""
    assert not loaded(code) & {"open3d", "matplotlib", "torch"}
