"""A job worker: one process that has imported what the workflow's jobs use and forks a child per job.

Snakemake runs every ``script:`` job in a new interpreter, which imports numpy, torch, open3d,
... again: about 10 of a façade's 15 s (docs/performance.md). With the worker running, a job
script's first statement, :func:`.handover.hand_over`, sends the job to the worker over a Unix socket
with its standard streams; the worker forks, and the child, which finds every package
imported, runs the same script in the job's directory, environment and thread count. The job
process waits and exits with the child's status; if the job process is killed, so is the child.
Each job still runs in its own process (its own logging, exception hook, threads), and the DAG
keeps one rule per stage.

A job is handed over earlier still, before the Snakemake preamble of its script imports
snakemake (about 0.1 s a job): :func:`start` puts :data:`SITE` first on the jobs' ``PYTHONPATH``,
whose ``sitecustomize`` calls :func:`.handover.hand_over_at_start` as the interpreter starts; the worker has
imported what the preamble needs (:data:`PREAMBLE_MODULES`). The script's own ``hand_over()``
is then a no-op in the child, and stays the way in where the interpreter skipped the site hook.

Without a worker (none started, another host, the socket gone) ``hand_over()`` returns and
the job runs where it is, as before. :func:`start` and :func:`stop` are the Snakefile's
``onstart`` / ``onsuccess`` hooks; the worker also stops when the process that started it ends.
"""

from __future__ import annotations

import ast
import atexit
import contextlib
import importlib
import json
import logging
import os
import runpy
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

from .handover import ADDRESS_VARIABLE, HEADER, STATUS, STREAMS, receive_exactly

#: The folder :func:`start` puts first on the jobs' ``PYTHONPATH``: its only module, ``sitecustomize``,
#: hands a Snakemake job script over as its interpreter starts (:func:`.handover.hand_over_at_start`).
SITE = Path(__file__).resolve().parent / "worker_site"
#: What the Snakemake preamble of a Python job script imports, preloaded for the children.
PREAMBLE_MODULES = ("snakemake.iocontainers", "snakemake.logging")
_started: list[tuple[subprocess.Popen, str]] = []  # the worker this process started, and its socket
log = logging.getLogger(__name__)


def preload_modules(scripts: Iterable[str | os.PathLike[str]]) -> list[str]:
    """What the job ``scripts`` may import, in first-seen order: their own imports, and those of
    the facade3d modules they reach, also inside functions (where a module serving several stages
    imports its heavy packages), and those of their packages' ``__init__``. Relative imports
    resolve; modules outside facade3d are not read."""
    root = Path(__file__).resolve().parent
    found: dict[str, None] = {}
    queue = [(Path(script), "") for script in scripts]
    read = set()
    while queue:
        path, package = queue.pop(0)
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _absolute(node.module, node.level, package)
                names = [base, *(f"{base}.{alias.name}" for alias in node.names if _source(root, f"{base}.{alias.name}"))]
            else:
                continue
            for name in [prefix for imported in names for prefix in _with_packages(imported)]:
                source = _source(root, name)
                if source is None and name.partition(".")[0] != root.name:
                    found[name] = None
                elif source is not None and name not in read:
                    read.add(name)
                    found[name] = None
                    queue.append((source, name if source.name == "__init__.py" else name.rpartition(".")[0]))
    return list(found)


def _with_packages(name: str) -> list[str]:
    """``a.b.c`` and the packages importing it runs first: ``a``, ``a.b``, ``a.b.c``."""
    parts = name.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


def _absolute(module: str | None, level: int, package: str) -> str:
    if not level:
        return module or ""
    base = package.rsplit(".", level - 1)[0] if level > 1 else package
    return f"{base}.{module}" if module else base


def _source(root: Path, name: str) -> Path | None:
    """The file of the facade3d module ``name``, or None if it is not one."""
    head, _, rest = name.partition(".")
    if head != root.name:
        return None
    path = root.joinpath(*rest.split(".")) if rest else root
    for candidate in (path / "__init__.py", path.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def serve(path: str, modules: Iterable[str], parent: int) -> None:
    """Import ``modules``, listen on the Unix socket ``path`` and fork a child per job until
    SIGTERM or until the process ``parent`` ends."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as error:  # the job that needs it will say so in its own process
            log.warning("worker: not preloaded %s: %s", name, error)
    stopping = []
    signal.signal(signal.SIGTERM, lambda *_: stopping.append(True))
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        listener.bind(path)
    except OSError as error:  # a TMPDIR path too long for a socket, or not writable
        log.warning("worker: cannot listen on %s (%s); every job runs on its own", path, error)
        listener.close()
        _remove(path)
        return
    listener.listen(64)
    jobs: dict[int, socket.socket] = {}
    selector = selectors.DefaultSelector()
    selector.register(listener, selectors.EVENT_READ)
    ended, wake = socket.socketpair()  # a child's end wakes the loop at once (SIGCHLD)
    ended.setblocking(False)
    wake.setblocking(False)
    signal.set_wakeup_fd(wake.fileno(), warn_on_full_buffer=False)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    selector.register(ended, selectors.EVENT_READ)
    try:
        while not stopping and os.getppid() == parent:
            for key, _ in selector.select(timeout=0.25):
                if key.fileobj is ended:
                    ended.recv(4096)
                elif key.fileobj is listener:
                    connection, _ = listener.accept()
                    pid = _fork_job(connection, selector, wake)
                    if pid is not None:
                        jobs[pid] = connection
                        selector.register(connection, selectors.EVENT_READ, pid)
                else:  # the job process ended or was killed: so is its child
                    _kill(key.data)
            _report_ended(jobs, selector)
    finally:
        for pid in jobs:
            _kill(pid)
        signal.set_wakeup_fd(-1)
        for sock in (listener, ended, wake):
            sock.close()
        _remove(path)


def start(scripts: str | os.PathLike[str]) -> None:
    """Start a worker that preloads what the job scripts in the folder ``scripts`` import, and
    point this process's later jobs at it (:data:`ADDRESS_VARIABLE`). Jobs started before it
    listens run on their own."""
    stop()
    # in a folder only this user may enter: whoever can connect has the worker run a script
    path = os.path.join(tempfile.mkdtemp(prefix="facade3d-worker-"), "socket")
    command = [sys.executable, "-m", "facade3d.worker", path, str(os.getpid()), *map(str, sorted(Path(scripts).glob("*.py")))]
    _started.append((subprocess.Popen(command, stdin=subprocess.DEVNULL), path))
    os.environ[ADDRESS_VARIABLE] = f"{socket.gethostname()}:{path}"
    os.environ["PYTHONPATH"] = os.pathsep.join([str(SITE), *_python_path()])


def stop(timeout: float = 10.0) -> None:
    """Stop the worker :func:`start` started, if any; later jobs run on their own."""
    os.environ.pop(ADDRESS_VARIABLE, None)
    if rest := _python_path():
        os.environ["PYTHONPATH"] = os.pathsep.join(rest)
    else:
        os.environ.pop("PYTHONPATH", None)
    while _started:
        process, path = _started.pop()
        process.terminate()
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        _remove(path)  # a worker stopped while it was still importing leaves its folder


def _python_path() -> list[str]:
    """This process's ``PYTHONPATH`` without :data:`SITE`."""
    return [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(SITE)]


def _remove(path: str) -> None:
    """The socket and the private folder :func:`start` made for it."""
    Path(path).unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # not empty: not ours to remove
        Path(path).parent.rmdir()


def _fork_job(connection: socket.socket, selector: selectors.BaseSelector, wake: socket.socket) -> int | None:
    """Read a job's request and fork its child, which closes the worker's sockets (those of
    ``selector`` and ``wake``); None if the request is incomplete."""
    connection.settimeout(10)
    body, fds = None, []
    try:
        header, fds, _, _ = socket.recv_fds(connection, HEADER.size, len(STREAMS))
        if len(header) == HEADER.size:
            body = receive_exactly(connection, HEADER.unpack(header)[0])
    except OSError:
        body = None
    if body is None or len(fds) != len(STREAMS):
        for fd in fds:
            os.close(fd)
        connection.close()
        return None
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        for key in list(selector.get_map().values()):
            key.fileobj.close()
        selector.close()
        wake.close()
        connection.close()
        _run_child(json.loads(body), fds)
    for fd in fds:
        os.close(fd)
    return pid


def _run_child(request: dict, fds: list[int]) -> None:
    """Become the job: its streams, directory, environment and threads; run its script; exit."""
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, signal.SIG_DFL)
    for target, fd in zip(STREAMS, fds):
        os.dup2(fd, target)
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["environ"])
    os.environ.pop(ADDRESS_VARIABLE, None)
    sys.argv = request["argv"]
    _limit_threads(int(os.environ.get("OMP_NUM_THREADS", os.cpu_count() or 1)))
    status = 0
    try:
        runpy.run_path(sys.argv[0], run_name="__main__")  # the job's script, in the job's directory
    except SystemExit as exit_:  # as the interpreter ends on it: None is 0, a message goes to stderr and is 1
        status = exit_.code if isinstance(exit_.code, int) else int(exit_.code is not None)
        if exit_.code is not None and not isinstance(exit_.code, int):
            sys.stderr.write(f"{exit_.code}\n")
    except BaseException:
        status = 1
        sys.excepthook(*sys.exc_info())
    finally:
        atexit._run_exitfuncs()  # as the interpreter's exit would (logging's flush among them)
        sys.stdout.flush()
        sys.stderr.flush()
    os._exit(status)  # not SystemExit: it would unwind into the worker's own loop


def _limit_threads(threads: int) -> None:
    """The job's thread count for the thread pools the worker loaded with its own."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(threads)


def _kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)


def _report_ended(jobs: dict[int, socket.socket], selector: selectors.BaseSelector) -> None:
    """Send each ended child's exit status to its job process."""
    while jobs:
        try:
            pid, wait_status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        connection = jobs.pop(pid)
        selector.unregister(connection)
        try:
            connection.sendall(STATUS.pack(os.waitstatus_to_exitcode(wait_status)))
        except OSError:
            pass
        connection.close()


def main(arguments: list[str]) -> None:
    """``python -m facade3d.worker SOCKET PARENT_PID SCRIPT...``: serve the jobs of ``SCRIPT...``."""
    logging.basicConfig(level=logging.WARNING, format="%(name)s %(levelname)s %(message)s")
    serve(arguments[0], [*PREAMBLE_MODULES, *preload_modules(arguments[2:])], int(arguments[1]))


if __name__ == "__main__":
    from facade3d.worker import main as main_of_module  # one module object, also in the children

    main_of_module(sys.argv[1:])
