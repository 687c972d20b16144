"""Compiling the compiled backend ahead of use, knowing whether it is compiled, and saying so.

Contract: numba compiles a kernel on its first call and keeps the machine code in its disk
cache, so a kernel costs its compile once per installation (tens of seconds on two cores) and
a cache load (well under a second) after that. :func:`kernels_cached` says whether the
whole-run loop is in the cache already; :func:`compile_notice`
(:mod:`uavform.engine.numba.notice`) says "compiling …" on stderr when a call inside it
compiles; :func:`warm` compiles every kernel a built-in path flies — the whole-run loop, the
per-sample kernels of the stepper and the learning environments, and the threaded versions —
by flying tiny batches. ``python -m uavform.engine.numba.warm`` runs it (the command line
starts it in the background after a first run it flew on numpy; the tests run it before
their workers start, so that no two of them compile the same kernel). Importing this module
compiles nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from uavform.engine.numba import loop
from uavform.engine.numba.notice import compile_notice, noticed

__all__ = ["PARTS", "compile_notice", "kernels_cached", "start_background_warm", "warm"]

#: What :func:`warm` compiles, by part: ``loop`` the whole-run loop (every plain scenario
#: flies it; with and without the neighbour searches of members of more than 32 UAVs or
#: obstacles), ``step`` the per-sample kernels (stepper, learning environments), ``threads``
#: the kernels that spread members over threads, ``wide`` those that spread one member's UAVs
#: over threads (more than ``UAV_PARALLEL`` of them); the last two only with several threads.
PARTS = ("loop", "step", "threads", "wide")

#: Set to ``0`` to keep the command line from compiling in the background.
BACKGROUND_ENV = "UAVFORM_BACKGROUND_COMPILE"


def kernels_cached() -> bool:
    """Whether numba's disk cache holds the whole-run loop compiled from this source (then a
    compiled run loads it in under a second; else its first call compiles it). Reads numba's
    cache index, which it keeps stamped with the source file's time and size."""
    try:
        index = loop.member_steps._cache._cache_file._load_index()  # type: ignore[attr-defined]
    except (AttributeError, OSError):  # another numba's layout, or no cache to read
        return False
    return bool(index)


def warm(parts: tuple[str, ...] = PARTS) -> None:
    """Compile (or load from the cache) the kernels of ``parts`` (see :data:`PARTS`) by
    flying tiny batches."""
    import uavform

    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        raise ValueError(f"`parts`: unknown {', '.join(unknown)} (known: {', '.join(PARTS)})")
    sc = uavform.load_scenario("paper", {"simulation.duration": 0.02})
    # more UAVs and obstacles than all pairs take: the loop with its grid and tree searches
    crowd = uavform.load_scenario("swarm", {"formation.count": 40, "simulation.duration": 0.02})
    for scenario in (sc, crowd):
        if "loop" in parts:
            uavform.simulate(scenario, backend="numba", metrics_only=True)
        if "step" in parts:
            stepper = uavform.make_stepper([scenario], backend="numba")
            stepper.reset()
            stepper.step()
    if "step" in parts:
        _warm_envs()
    if "threads" in parts or "wide" in parts:
        _warm_threads(sc, "threads" in parts, "wide" in parts)


def _warm_envs() -> None:
    """The learning environments' own kernels (features, rewards, endings), where Gymnasium
    is installed."""
    import numpy as np

    try:
        from uavform.envs import FormationVectorEnv
    except ImportError:  # no gymnasium: no environments to fly
        return
    env = FormationVectorEnv(2, "paper")
    env.reset(seed=0)
    shape = env.single_action_space.shape or ()
    env.step(np.zeros((2, *shape), dtype=np.float32))


def _warm_threads(sc: Any, members: bool, wide: bool) -> None:
    """The threaded kernels: members spread over threads (a batch of many), and one member's
    UAV tasks across threads (``wide``: a member of more than ``UAV_PARALLEL`` UAVs on its
    grid)."""
    import numba

    import uavform

    if numba.get_num_threads() < 2:
        return  # one thread: the threaded kernels never run
    if members:
        uavform.simulate_batch([sc] * loop.PARALLEL_MEMBERS, backend="numba", metrics_only=True)
        stepper = uavform.make_stepper([sc] * 64, backend="numba")
        stepper.reset()
        stepper.step()
    if wide:
        one = uavform.load_scenario(
            "swarm", {"formation.count": loop.UAV_PARALLEL + 1, "simulation.duration": 0.02}
        )
        uavform.simulate(one, backend="numba", metrics_only=True)


def _warming_file() -> Path | None:
    """Where a background compile writes its process id: beside numba's cache of the loop
    (``None`` where that is unknown)."""
    path = getattr(getattr(loop.member_steps, "_cache", None), "_cache_path", None)
    return None if path is None else Path(path) / "uavform-warming.pid"


def _running(pid: int) -> bool:
    """Whether process ``pid`` is alive (and not a zombie of ours)."""
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    return True


def start_background_warm() -> int | None:
    """Start ``python -m uavform.engine.numba.warm`` detached (it outlives this process and
    prints nothing), unless :data:`BACKGROUND_ENV` is ``0``; returns its process id, or
    ``None`` when none was started. A background compile still running (its process id
    beside numba's cache) is not started twice: its id is returned."""
    if os.environ.get(BACKGROUND_ENV, "1") == "0":
        return None
    marker = _warming_file()
    try:
        pid = int(marker.read_text()) if marker is not None else 0
    except (OSError, ValueError):
        pid = 0
    if pid > 0 and _running(pid):
        return pid
    try:
        child = subprocess.Popen(
            [sys.executable, "-m", "uavform.engine.numba.warm", "--parts", "loop,step"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError:
        return None
    if marker is not None:
        with contextlib.suppress(OSError):
            marker.write_text(str(child.pid))
    return child.pid


def main(argv: list[str] | None = None) -> int:
    """``python -m uavform.engine.numba.warm [--parts loop,step,threads,wide]``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--parts", default=",".join(PARTS), help="comma-separated: " + ", ".join(PARTS)
    )
    args = parser.parse_args(argv)
    parts = tuple(p for p in args.parts.split(",") if p)
    noticed(warm, parts)
    return 0


if __name__ == "__main__":
    sys.exit(main())
