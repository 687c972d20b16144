"""Measurements that need a fresh process; run by ``benchmarks/run.py``, one JSON line out.

python benchmarks/_probe.py first-call --backend numba
    import time, then the first and second ``simulate`` of ``paper`` in this process
    (the first includes numba's compile or cache load; set ``NUMBA_CACHE_DIR`` outside).
python benchmarks/_probe.py swarm --count N --duration S --backend B [--record-every M]
    one ``swarm`` run (metrics only unless ``--record-every``), after a two-sample warm-up.
python benchmarks/_probe.py rss -- CMD...
    run CMD as the only child and report its peak RSS (``RUSAGE_CHILDREN.ru_maxrss``).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def _first_call(backend: str) -> dict[str, float]:
    t0 = time.perf_counter()
    import uavform

    t1 = time.perf_counter()
    if backend == "numba":
        import uavform.engine.numba.step  # timed: an eager compile would happen here

    t2 = time.perf_counter()
    sc = uavform.load_scenario("paper")
    t3 = time.perf_counter()
    uavform.simulate(sc, backend=backend)
    t4 = time.perf_counter()
    uavform.simulate(sc, backend=backend)
    t5 = time.perf_counter()
    return {
        "import_s": t1 - t0,
        "import_backend_s": t2 - t1,
        "load_s": t3 - t2,
        "first_simulate_s": t4 - t3,
        "second_simulate_s": t5 - t4,
    }


def _swarm(count: int, duration: float, backend: str, record_every: int | None) -> dict[str, float]:
    import uavform

    sc = uavform.load_scenario("swarm", {"formation.count": count, "simulation.duration": duration})
    warm = sc.with_overrides({"simulation.duration": sc.simulation.dt})
    uavform.simulate(warm, backend=backend, metrics_only=True)
    t0 = time.perf_counter()
    if record_every is None:
        run = uavform.simulate(sc, backend=backend, metrics_only=True)
    else:
        run = uavform.simulate(sc, backend=backend, record_every=record_every)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "samples": sc.steps + 1, "recorded": len(run.t)}


def _rss(cmd: list[str]) -> dict[str, object]:
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    lines = done.stdout.strip().splitlines()
    return {
        "returncode": done.returncode,
        "peak_rss_mb": peak_kib * 1024 / 1e6,
        "child": json.loads(lines[-1]) if done.returncode == 0 and lines else None,
        "stderr": done.stderr[-2000:],
    }


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run one probe, print its JSON result on one line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="probe", required=True)
    first = sub.add_parser("first-call")
    first.add_argument("--backend", default="numba")
    swarm = sub.add_parser("swarm")
    swarm.add_argument("--count", type=int, required=True)
    swarm.add_argument("--duration", type=float, required=True)
    swarm.add_argument("--backend", default="numba")
    swarm.add_argument("--record-every", type=int, default=None)
    rss = sub.add_parser("rss")
    rss.add_argument("cmd", nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    if args.probe == "first-call":
        out: dict[str, object] = dict(_first_call(args.backend))
    elif args.probe == "swarm":
        out = dict(_swarm(args.count, args.duration, args.backend, args.record_every))
    else:
        cmd = args.cmd[1:] if args.cmd[:1] == ["--"] else args.cmd
        out = _rss(cmd)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
