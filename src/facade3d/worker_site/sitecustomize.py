"""Site hook of the facade3d worker's jobs (``facade3d.worker.SITE``, first on their PYTHONPATH).

A Snakemake job script is handed to the worker before its Snakemake preamble runs; any other
program starts as usual. A ``sitecustomize`` later on the path runs after this one, as it would
have without it."""

import importlib.machinery
import importlib.util
import os
import sys

try:
    from facade3d.handover import hand_over_at_start
except ImportError:  # an interpreter without facade3d: its jobs run where they are
    pass
else:
    hand_over_at_start()

_here = os.path.dirname(os.path.abspath(__file__))
_next = importlib.machinery.PathFinder.find_spec("sitecustomize", [p for p in sys.path if os.path.abspath(p or os.curdir) != _here])
if _next is not None and _next.loader is not None:
    _module = importlib.util.module_from_spec(_next)
    sys.modules[__name__] = _module
    _next.loader.exec_module(_module)
