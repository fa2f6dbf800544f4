"""The job worker: jobs handed over run in a forked child with their own streams, directory,
environment, thread count and exit status; without a worker they run where they are."""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from facade3d import handover, worker

JOB = '''\
"""A job script as the workflow's are: hand over first, then the work."""

from facade3d.handover import hand_over

hand_over()

import json
import os
import sys
import tempfile
import time

record = {"pid": os.getpid(), "parent": os.getppid(), "cwd": os.getcwd(), "argv": sys.argv[1:], "answer": os.environ.get("ANSWER")}
print(json.dumps(record), flush=True)
print("to stderr", file=sys.stderr)
if os.environ.get("PID_FILE"):
    open(os.environ["PID_FILE"], "w").write(str(os.getpid()))
    time.sleep(60)
if os.environ.get("RAISE"):
    raise ValueError("the job failed")
sys.exit(os.environ.get("EXIT", 0) and (int(os.environ["EXIT"]) if os.environ["EXIT"].isdigit() else os.environ["EXIT"]))
'''


def wait_for(condition, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.05)


def ended(pid):
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.fixture
def scripts(tmp_path):
    folder = tmp_path / "scripts"
    folder.mkdir()
    (folder / "job.py").write_text(JOB)
    return folder


@pytest.fixture
def started(scripts):
    """A worker for ``scripts``, listening; stopped after the test."""
    worker.start(scripts)
    path = Path(os.environ[handover.ADDRESS_VARIABLE].partition(":")[2])
    wait_for(path.exists)
    assert path.parent.stat().st_mode & 0o777 == 0o700  # no other user can reach the socket
    yield path
    worker.stop()
    assert not path.parent.exists()


def run_job(scripts, cwd, *args, **env):
    """(exit status, stderr, what the job printed, the job process's pid)."""
    return run_script(scripts / "job.py", cwd, *args, **env)


def run_script(script, cwd, *args, **env):
    job = subprocess.Popen(
        [sys.executable, str(script), *args],
        cwd=cwd,
        env={**os.environ, **env},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stdout, stderr = job.communicate(timeout=60)
    return job.returncode, stderr, json.loads(stdout.splitlines()[0]) if stdout else None, job.pid


def test_a_job_runs_in_a_child_of_the_worker(started, scripts, tmp_path):
    status, stderr, record, pid = run_job(scripts, tmp_path, "a", "b", ANSWER="42")
    assert status == 0, stderr
    assert record["pid"] != pid and record["parent"] != pid  # a child of the worker, not of the job process
    assert record["cwd"] == str(tmp_path) and record["argv"] == ["a", "b"] and record["answer"] == "42"
    assert "to stderr" in stderr


@pytest.mark.parametrize(
    ("env", "status", "message"),
    [({"EXIT": "3"}, 3, ""), ({"EXIT": "stopped here"}, 1, "stopped here"), ({"RAISE": "1"}, 1, "ValueError: the job failed")],
)
def test_the_job_process_exits_with_the_childs_status(started, scripts, tmp_path, env, status, message):
    returned, stderr, _, _ = run_job(scripts, tmp_path, **env)
    assert returned == status and message in stderr


def test_killing_the_job_process_kills_its_child(started, scripts, tmp_path):
    pid_file = tmp_path / "child.pid"
    job = subprocess.Popen([sys.executable, str(scripts / "job.py")], cwd=tmp_path, env={**os.environ, "PID_FILE": str(pid_file)})
    wait_for(lambda: pid_file.exists() and pid_file.read_text())
    child = int(pid_file.read_text())
    assert child != job.pid
    job.send_signal(signal.SIGKILL)
    job.wait()
    wait_for(lambda: ended(child), timeout=10)


@pytest.mark.parametrize("address", ["", "another-host:{socket}", "{host}:{socket}"])
def test_without_a_worker_the_job_runs_where_it_is(scripts, tmp_path, address):
    """No worker named, one on another host (a cluster node), or a socket nobody listens on."""
    status, stderr, record, pid = run_job(
        scripts, tmp_path, **{handover.ADDRESS_VARIABLE: address.format(host=socket.gethostname(), socket=tmp_path / "gone.sock")}
    )
    assert status == 0 and record["pid"] == pid, stderr


SNAKEMAKE_JOB = """\
import json, os, sys
print(json.dumps({"pid": os.getpid(), "imported": sorted(m for m in ("torch", "snakemake.iocontainers") if m in sys.modules)}), flush=True)
sys.exit(int(os.environ.get("EXIT", 0)))
"""


def run_snakemake_job(folder, **env):
    """Run a script from ``folder/.snakemake/scripts`` (where Snakemake writes its job scripts), no
    hand_over() in it: (exit status, stderr, what it printed, the job process's pid)."""
    scripts = folder / ".snakemake" / "scripts"
    scripts.mkdir(parents=True, exist_ok=True)
    (scripts / "tmpabc.job.py").write_text(SNAKEMAKE_JOB)
    return run_script(scripts / "tmpabc.job.py", folder, **env)


def test_the_site_hook_hands_a_snakemake_job_over_before_its_first_line(started, tmp_path):
    assert os.environ["PYTHONPATH"].split(os.pathsep)[0] == str(worker.SITE)
    status, stderr, record, pid = run_snakemake_job(tmp_path, EXIT="3")
    assert status == 3, stderr
    assert record["pid"] != pid  # the worker's child ran it, with what the preamble imports already there
    assert "snakemake.iocontainers" in record["imported"]


def test_the_site_hook_leaves_other_programs_and_other_sitecustomize_alone(started, scripts, tmp_path):
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "sitecustomize.py").write_text("import os\nos.environ['THEIRS'] = 'ran'\n")
    env = {"PYTHONPATH": os.pathsep.join([os.environ["PYTHONPATH"], str(theirs)])}
    program = [sys.executable, "-c", "import os, sys; print(os.getpid(), os.environ.get('THEIRS'))"]
    pid, theirs_ran = subprocess.run(program, env={**os.environ, **env}, capture_output=True, text=True, check=True).stdout.split()
    assert theirs_ran == "ran"
    status, stderr, record, job_pid = run_snakemake_job(tmp_path, **env)
    assert status == 0 and record["pid"] != job_pid, stderr


def test_stopping_the_worker_takes_the_site_hook_off_the_path(scripts, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", "/somewhere")
    worker.start(scripts)
    assert os.environ["PYTHONPATH"] == os.pathsep.join([str(worker.SITE), "/somewhere"])
    worker.stop()
    assert os.environ["PYTHONPATH"] == "/somewhere"


def test_without_a_worker_the_site_hook_lets_the_job_run_where_it_is(tmp_path):
    status, stderr, record, pid = run_snakemake_job(tmp_path, PYTHONPATH=str(worker.SITE))
    assert status == 0 and record["pid"] == pid and record["imported"] == [], stderr


def test_the_worker_stops_with_the_process_that_started_it(scripts):
    starter = textwrap.dedent(
        f"""
        from facade3d import worker
        worker.start({str(scripts)!r})
        print(worker._started[0][0].pid)
        """
    )
    pid = int(subprocess.run([sys.executable, "-c", starter], capture_output=True, text=True, check=True).stdout)
    wait_for(lambda: ended(pid))


def test_the_worker_preloads_what_the_scripts_import_also_inside_the_functions_of_facade3d(tmp_path):
    (tmp_path / "a.py").write_text("import os, json\nfrom facade3d.deviation import distances\n\ndef f():\n    import torch\n")
    (tmp_path / "b.py").write_text('"""doc"""\nimport json\nfrom facade3d.heritage.orthophoto import render_orthophoto\n')
    modules = worker.preload_modules([tmp_path / "a.py", tmp_path / "b.py"])
    assert modules[:4] == ["os", "json", "facade3d", "facade3d.deviation"] and "torch" in modules  # a script's own, anywhere
    assert {"facade3d.deviation.distances", "facade3d.heritage", "facade3d.heritage.orthophoto"} <= set(modules)
    assert {"scipy.spatial", "open3d"} <= set(modules)  # imported inside the functions that need them
    assert {"facade3d.crs", "facade3d.heritage.elevation_frame"} <= set(modules)  # relative imports, two levels and one


def test_a_module_that_does_not_import_is_left_to_the_job(scripts, tmp_path):
    (scripts / "broken.py").write_text("import no_such_module_here\n")
    worker.start(scripts)
    try:
        path = Path(os.environ[handover.ADDRESS_VARIABLE].partition(":")[2])
        wait_for(path.exists)
        status, stderr, record, pid = run_job(scripts, tmp_path)
        assert status == 0 and record["pid"] != pid, stderr
    finally:
        worker.stop()


def test_the_child_runs_with_the_jobs_thread_count(tmp_path):
    folder = tmp_path / "scripts"
    folder.mkdir()
    (folder / "threads.py").write_text(
        "from facade3d.handover import hand_over\n\nhand_over()\n\nimport torch\n\nprint(torch.get_num_threads())\n"
    )
    worker.start(folder)
    try:
        wait_for(Path(os.environ[handover.ADDRESS_VARIABLE].partition(":")[2]).exists)
        for threads in ("1", "2"):
            result = subprocess.run(
                [sys.executable, str(folder / "threads.py")],
                env={**os.environ, "OMP_NUM_THREADS": threads},
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert result.stdout.strip() == threads, result.stderr
    finally:
        worker.stop()


def test_a_worker_that_cannot_listen_leaves_every_job_to_run_on_its_own(scripts, tmp_path, monkeypatch, capfd):
    long = tmp_path / ("d" * 100)  # a socket path longer than AF_UNIX allows
    long.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(long))
    worker.start(scripts)
    try:
        assert worker._started[0][0].wait(60) == 0
        status, stderr, record, pid = run_job(scripts, tmp_path)
        assert status == 0 and record["pid"] == pid, stderr
    finally:
        worker.stop()
    assert "cannot listen" in capfd.readouterr().err


def test_a_worker_stopped_while_it_imports_leaves_no_folder(tmp_path):
    folder = tmp_path / "scripts"
    folder.mkdir()
    (folder / "heavy.py").write_text("import torch\n")  # seconds to import: stopped before it listens
    worker.start(folder)
    path = Path(os.environ[handover.ADDRESS_VARIABLE].partition(":")[2])
    worker.stop()
    assert not path.parent.exists()
