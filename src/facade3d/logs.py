"""Logging setup for the workflow's entry points (the library itself attaches no handlers)."""

from __future__ import annotations

import logging
import sys
from os import PathLike


def log_to(path: str | PathLike[str], level: int = logging.INFO) -> None:
    """Send log records to ``path`` and also record an uncaught exception there (it still reaches stderr)."""
    logging.basicConfig(filename=str(path), level=level, format="%(asctime)s %(name)s %(levelname)s %(message)s", force=True)
    previous = sys.excepthook

    def hook(kind, value, traceback):
        logging.getLogger("facade3d").error("stopped: %s", value, exc_info=(kind, value, traceback))
        previous(kind, value, traceback)

    sys.excepthook = hook
