"""The engine a single run takes when its compiled kernels are not built yet.

Contract: :func:`pick_backend` turns ``--backend auto`` into ``numpy`` for a run that the
numpy reference flies sooner than numba would compile the kernels (a first ``uavform run paper``
on a fresh install: about 1 s on numpy against half a minute of compiling the whole-run loop, two
minutes with the per-sample kernels the background compile adds), says so on stderr,
and starts the compile in the background so that later runs fly compiled
(:func:`uavform.engine.numba.warm.start_background_warm`). Any other request — ``numpy``,
``numba``, a run too large for numpy, kernels already in numba's cache, no numba — is left as
it is. Both engines give the same numbers to 1e-12 of each quantity's scale (docs/model.md);
``metrics.json`` names the one that flew.
"""

from __future__ import annotations

import sys

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario
from uavform.engine.loop import compiled_batch

__all__ = ["NUMPY_BUDGET", "numpy_seconds", "pick_backend"]

#: Seconds of a numpy run beyond which compiling the whole-run loop (about half a minute, once)
#: is worth the wait.
NUMPY_BUDGET = 20.0


def numpy_seconds(sc: Scenario) -> float:
    """A rough wall time (s) of ``sc`` on the numpy reference path on a machine of this
    project's kind: about 0.35 ms of fixed cost per sample and 0.12 µs per UAV pair and per
    UAV-obstacle part (measured on ``paper``, ``urban-corner`` and a 1,000-UAV ``swarm``)."""
    n = sc.formation.count
    parts = sum(len(o.parts()) for o in sc.obstacles)
    per_sample = 3.5e-4 + 1.2e-7 * n * (n + parts)
    return (sc.steps + 1) * per_sample


def pick_backend(sc: Scenario, backend: str, *, custom: bool = False) -> str:
    """The backend ``uavform run`` asks for: ``backend``, or ``numpy`` in place of ``auto``
    when the kernels are not compiled yet and numpy flies ``sc`` within
    :data:`NUMPY_BUDGET` (then the compile starts in the background, and a line on stderr
    says both). ``custom``: a controller of the user's (it flies on numpy anyway)."""
    if backend != "auto" or custom:
        return backend
    try:
        from uavform.engine.numba.warm import kernels_cached, start_background_warm
    except ImportError:  # no numba: auto is numpy already
        return backend
    if kernels_cached() or not compiled_batch("auto", BatchParams.from_scenarios([sc]), False):
        return backend
    estimate = numpy_seconds(sc)
    if estimate > NUMPY_BUDGET:
        return backend  # compiling is worth it; the engine says "compiling …" while it does
    pid = start_background_warm()
    later = (
        f"they compile in the background now (process {pid}, one to two minutes, once)"
        if pid is not None
        else "the first compiled run compiles them (about half a minute, once)"
    )
    print(
        f"note: numba's kernels are not compiled yet, so this run flies on numpy (about "
        f"{max(estimate, 1.0):.0f} s; the same numbers to 1e-12) and {later}; "
        "--backend numba compiles them now",
        file=sys.stderr,
        flush=True,
    )
    return "numpy"
