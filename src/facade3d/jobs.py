"""What the workflow's jobs need from their environment."""

from __future__ import annotations

import os
from os import PathLike


def import_from_checkout(source: str | PathLike[str]) -> None:
    """Put the checkout's ``src/`` first on ``PYTHONPATH``, so every job (also one in a
    ``--sdm conda`` environment, which holds the dependencies but not facade3d) imports this
    checkout's facade3d."""
    paths = [os.fspath(source)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != os.fspath(source)]
    os.environ["PYTHONPATH"] = os.pathsep.join(paths)
