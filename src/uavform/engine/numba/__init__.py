"""The compiled backend (numba): docs/model.md once, for every plain batch.

Records (:mod:`~uavform.engine.numba.records`) → the per-UAV command and the member's phases
(:mod:`~uavform.engine.numba.command`, with the neighbour searches of
:mod:`~uavform.engine.numba.neighbours` and :mod:`~uavform.engine.numba.obstacle_tree` and the
scalar terms of :mod:`~uavform.engine.numba.terms`, the routes of
:mod:`~uavform.engine.numba.route`, the vehicle step of :mod:`~uavform.engine.numba.vehicle`) →
the measures (:mod:`~uavform.engine.numba.measures`) → the time loop
(:mod:`~uavform.engine.numba.loop`) and the per-sample entry points
(:mod:`~uavform.engine.numba.step`).

numba's disk cache notices edits of a function's own file only, not of the jitted functions
it calls in other files; so that an edit of :mod:`~uavform.engine.numba.terms` (say) cannot
leave a cached caller running the old code, importing this package drops its cached kernels
whenever the kernel sources changed (:func:`_drop_stale_caches`). It imports no numba.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: The modules whose jitted functions call one another across files.
KERNEL_MODULES = (
    "terms",
    "obstacles",
    "route",
    "vehicle",
    "neighbours",
    "obstacle_tree",
    "records",
    "command",
    "measures",
    "tasks",
    "loop",
    "step",
)


def _drop_stale_caches() -> None:
    """Delete the package's in-tree numba cache files when the sources of
    :data:`KERNEL_MODULES` changed since the last import (a stamp in ``__pycache__`` holds
    their hash). Every cache file goes, so that those of a renamed module do too."""
    here = Path(__file__).parent
    digest = hashlib.sha256(
        b"".join((here / f"{m}.py").read_bytes() for m in KERNEL_MODULES)
    ).hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "uavform-kernels.stamp"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        for f in cache.glob("*.nb[ic]"):
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba caches elsewhere, and a reinstall is whole
        pass


_drop_stale_caches()
