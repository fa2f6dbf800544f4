"""Each job imports only what its stage uses: every job is a fresh interpreter, and torch, open3d
or matplotlib cost it about a second each to import. And no facade3d module imports one that imports it back."""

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


def import_graph(src) -> dict[str, set[str]]:
    """{module: the facade3d modules it imports}, imports inside functions included, of the package under ``src``."""
    paths = {}
    for path in (src / "facade3d").rglob("*.py"):
        parts = path.relative_to(src).with_suffix("").parts
        paths[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module
                if node.level:  # relative: from the package, one level up per dot after the first
                    anchor = package.split(".")[: len(package.split(".")) + 1 - node.level]
                    base = ".".join(anchor + ([node.module] if node.module else []))
                targets |= {f"{base}.{a.name}" if f"{base}.{a.name}" in paths else base for a in node.names}
        graph[name] = targets & set(paths) - {name}
    return graph


def a_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its modules in order, the first repeated at the end), None when there is none."""
    done, path = set(), []

    def visit(module):
        if module in path:
            return path[path.index(module) :] + [module]
        if module in done:
            return None
        path.append(module)
        found = next((c for c in map(visit, sorted(graph[module])) if c), None)
        path.pop()
        done.add(module)
        return found

    return next((c for c in map(visit, sorted(graph)) if c), None)


def test_no_module_imports_a_module_that_imports_it_back():
    graph = import_graph(REPO / "src")
    assert "facade3d.depth.stereo" in graph["facade3d.depth.facade"]  # imported inside a function
    assert "facade3d.rectify" in graph["facade3d.grid"] and "facade3d.rectify.homography" in graph["facade3d.rectify"]
    assert a_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"] and a_cycle({"a": {"b"}, "b": set()}) is None
    assert a_cycle(graph) is None
