"""The job's side of the job worker (:mod:`facade3d.worker`): hand a job over and wait for its status.

Imported by every job process before its work (as the interpreter starts, from the worker's site
hook, and as a job script's first statement), so it imports no more than the standard library's
socket handling: about 20 ms less per job than the worker's module."""

from __future__ import annotations

import json
import os
import socket
import struct
import sys

#: The environment variable that tells a job where the worker listens: ``host:socket path``.
ADDRESS_VARIABLE = "FACADE3D_WORKER"
#: The job's standard streams, sent to the worker with the request.
STREAMS = (0, 1, 2)
#: The request's length, then the child's exit status, on the socket.
HEADER = struct.Struct("!Q")
STATUS = struct.Struct("!i")


def hand_over() -> None:
    """Run this job in the worker and exit with its status; return if there is no worker to run it.

    Called first in a job script. In the worker's child it returns at once: the child's
    environment has no worker address, and it runs the script itself."""
    status = _run_in_worker()
    if status is not None:
        sys.exit(status)


def hand_over_at_start() -> None:
    """The worker's site hook: hand a Snakemake job script (one in ``.snakemake/scripts``) over
    before its first line and end the interpreter with the job's status; return for any other
    program, or if there is no worker to run it."""
    script = os.path.abspath(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    if os.path.dirname(script).split(os.sep)[-2:] != [".snakemake", "scripts"]:
        return
    status = _run_in_worker()
    if status is not None:  # os._exit: a SystemExit while the site hook runs is a fatal error
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)


def _run_in_worker() -> int | None:
    """Send this job to the worker and wait: the child's exit status, or None if there is no worker."""
    host, _, path = os.environ.get(ADDRESS_VARIABLE, "").partition(":")
    if not path or host != socket.gethostname():
        return None
    connection = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        connection.connect(path)
    except OSError:
        connection.close()
        return None
    request = json.dumps({"argv": sys.argv, "cwd": os.getcwd(), "environ": dict(os.environ)}).encode()
    with connection:
        socket.send_fds(connection, [HEADER.pack(len(request))], list(STREAMS))
        connection.sendall(request)
        reply = receive_exactly(connection, STATUS.size)
    if reply is None:
        sys.stderr.write(f"facade3d worker at {path} ended before the job did\n")
        return 1
    return STATUS.unpack(reply)[0]


def receive_exactly(connection: socket.socket, size: int) -> bytes | None:
    """``size`` bytes from ``connection``, or None if it closes first."""
    data = b""
    while len(data) < size:
        chunk = connection.recv(size - len(data))
        if not chunk:
            return None
        data += chunk
    return data
