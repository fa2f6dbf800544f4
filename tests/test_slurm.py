"""The workflow through SLURM (a real one-node cluster, tests/cluster) gives the local run's results.

Opt-in: runs when FACADE3D_SLURM_TEST=1 (then it starts the cluster as root into a tmp dir
and stops it afterwards) or when a cluster answers `sinfo` already (then it is used and left
running). `pytest -s` prints the timings.
"""

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import REPO
from test_workflow import small_config

pytestmark = pytest.mark.slurm

CLUSTER = REPO / "tests" / "cluster"
FACADES = ("historic_front",)
# One facade up to its registration: the synthetic campaign, the training set, the
# training, then rectify ... register (one SLURM group job per facade).
TARGETS = [f"results/{facade}/registration.json" for facade in FACADES]
# The only values that differ between two runs: durations, recorded under this key.
DURATION_KEY = "seconds"


def cluster_answers():
    """Whether a SLURM cluster answers on this machine (sinfo shows a usable node)."""
    if shutil.which("sinfo") is None:
        return False
    try:
        result = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return False
    return result.returncode == 0 and bool({"idle", "mix", "alloc"} & set(result.stdout.split()))


def without_slurm_env():
    """This environment without SLURM_* variables (the test may itself run inside a job)."""
    return {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}


@pytest.fixture(scope="module")
def slurm_cluster(tmp_path_factory):
    """The cluster's directory when started here (None: one was running); stopped afterwards."""
    if cluster_answers():
        yield None
        return
    if os.environ.get("FACADE3D_SLURM_TEST") != "1":
        pytest.skip("no SLURM cluster running; FACADE3D_SLURM_TEST=1 starts one (root, Debian)")
    directory = tmp_path_factory.mktemp("slurm")
    started_at = time.monotonic()
    try:
        started = subprocess.run(["bash", str(CLUSTER / "start_slurm.sh"), str(directory)], capture_output=True, text=True, timeout=900)
        print(f"\ncluster start: {time.monotonic() - started_at:.1f} s")
        assert started.returncode == 0, started.stdout + started.stderr
        yield directory
    finally:
        stopped = subprocess.run(["bash", str(CLUSTER / "stop_slurm.sh"), str(directory)], capture_output=True, text=True, timeout=300)
        print(stopped.stdout, stopped.stderr)
        assert stopped.returncode == 0, stopped.stdout + stopped.stderr


def copy_workflow(target):
    """A copy of the workflow (not of results) to run in, as tests/test_workflow.py does."""
    target.mkdir()
    for name in ("Snakefile", "workflow", "config", "resources", "environment.yml"):
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, target / name)
    return target


def run_snakemake(workdir, *args):
    started_at = time.monotonic()
    command = [sys.executable, "-m", "snakemake", *args]
    result = subprocess.run(command, cwd=workdir, capture_output=True, text=True, timeout=900, env=without_slurm_env())
    return result, time.monotonic() - started_at


def slurm_logs(workdir):
    """The tails of the SLURM job logs the plugin kept (those of failed jobs)."""
    logs = sorted((workdir / ".snakemake" / "slurm_logs").rglob("*.log"))
    return "".join(f"\n--- {log.relative_to(workdir)}\n" + "\n".join(log.read_text(errors="replace").splitlines()[-40:]) for log in logs)


def digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def without_durations(value):
    """A JSON-like value without its DURATION_KEY entries, at any depth."""
    if isinstance(value, dict):
        return {k: without_durations(v) for k, v in value.items() if k != DURATION_KEY}
    if isinstance(value, list):
        return [without_durations(v) for v in value]
    return value


def assert_same_output(a, b, name):
    """Byte-equal, except JSON records and checkpoints, which also hold their durations."""
    if name.suffix == ".json":
        assert without_durations(json.loads(a.read_text())) == without_durations(json.loads(b.read_text())), name
    elif name.suffix == ".pt":
        from facade3d.checkpoint import load_checkpoint

        first, second = (load_checkpoint(p, kind="fcrn-depth") for p in (a, b))
        assert first["sha256"] == second["sha256"], f"{name}: the weights differ"
        assert without_durations({k: v for k, v in first.items() if k != "state_dict"}) == without_durations(
            {k: v for k, v in second.items() if k != "state_dict"}
        ), name
    else:
        assert digest(a) == digest(b), f"{name} differs between the local and the SLURM run"


def test_slurm_run_equals_local_run(slurm_cluster, tmp_path, recipe):
    on_slurm = copy_workflow(tmp_path / "slurm")
    local = copy_workflow(tmp_path / "local")
    config = small_config(on_slurm, recipe)
    shutil.copy(config, local / "config" / config.name)
    shutil.copy(on_slurm / "config" / "small.tsv", local / "config" / "small.tsv")
    profile = ["--executor", "slurm", "--profile", "workflow/profiles/slurm", "--slurm-init-seconds-before-status-checks", "2"]

    slurm_run, slurm_seconds = run_snakemake(on_slurm, *TARGETS, *profile, "--configfile", "config/small.yaml")
    assert slurm_run.returncode == 0, slurm_run.stderr[-3000:] + slurm_logs(on_slurm)
    local_run, local_seconds = run_snakemake(local, *TARGETS, "--cores", "2", "--configfile", "config/small.yaml")
    assert local_run.returncode == 0, local_run.stderr[-4000:]
    print(f"\nSLURM run {slurm_seconds:.1f} s, local run {local_seconds:.1f} s")

    # Every job went through sbatch and ended COMPLETED in accounting.
    jobids = re.findall(r"submitted with SLURM jobid (\d+)", slurm_run.stderr)
    local_jobs = int(re.search(r"(\d+) of \1 steps \(100%\) done", local_run.stderr).group(1))
    assert jobids and local_jobs > len(jobids), "the groups merge the facade stages into fewer SLURM jobs"
    states = subprocess.run(
        ["sacct", "-n", "-X", "-P", "-o", "JobID,State,Elapsed", "-j", ",".join(jobids)],
        capture_output=True,
        text=True,
        env=without_slurm_env(),
    )
    assert states.returncode == 0, states.stderr
    rows = [line.split("|") for line in states.stdout.split()]
    assert sorted(r[0] for r in rows) == sorted(jobids) and {r[1] for r in rows} == {"COMPLETED"}, states.stdout
    print(f"{len(jobids)} SLURM jobs for {local_jobs} local jobs; elapsed " + ", ".join(f"{r[0]}: {r[2]}" for r in rows))

    # The same files, byte for byte, except the records of run-specific values.
    files = sorted(p.relative_to(local / "results") for p in (local / "results").rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(on_slurm / "results") for p in (on_slurm / "results").rglob("*") if p.is_file())
    assert {"historic_front/cloud_registered.ply", "historic_front/registration.json", "models/fcrn_resnet18.pt"} <= {str(f) for f in files}
    for name in files:
        assert_same_output(local / "results" / name, on_slurm / "results" / name, name)
    for facade in FACADES:
        registration = json.loads((on_slurm / "results" / facade / "registration.json").read_text())
        assert (
            registration["crs"] == "EPSG:2100"
            and registration["method"] == "resection"
            and np.all(np.isfinite(registration["camera_centre_local"]))
        )
