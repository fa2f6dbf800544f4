"""environment.yml and pyproject.toml pin the same packages at the same versions."""

import os
import re
import tomllib

import yaml
from conftest import REPO


def requirement_key(text):
    name, _, rest = text.partition("==")
    return re.sub(r"[-_.]+", "-", name.strip().lower()), rest.strip()


def test_environment_matches_pyproject():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    pinned = project["dependencies"] + project["optional-dependencies"]["test"]
    environment = yaml.safe_load((REPO / "environment.yml").read_text())
    pip_section = next(d["pip"] for d in environment["dependencies"] if isinstance(d, dict))
    assert sorted(map(requirement_key, pip_section)) == sorted(map(requirement_key, pinned))
    assert all("==" in r for r in pinned), "every dependency is pinned exactly"


def test_python_versions_agree():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    environment = yaml.safe_load((REPO / "environment.yml").read_text())
    assert "python=3.11" in environment["dependencies"]
    assert project["requires-python"] == ">=3.11,<3.12"


def test_jobs_import_facade3d_from_the_checkout(monkeypatch, tmp_path):
    from facade3d.jobs import import_from_checkout

    monkeypatch.setenv("PYTHONPATH", f"/elsewhere{os.pathsep}{tmp_path}")
    import_from_checkout(tmp_path)
    assert os.environ["PYTHONPATH"].split(os.pathsep) == [str(tmp_path), "/elsewhere"]
