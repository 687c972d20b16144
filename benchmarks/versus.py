"""This tree against an older commit, measured in the same run: the benchmark's speed rows.

    python benchmarks/versus.py                          # every row against dd7977d, 3 rounds
    python benchmarks/versus.py --rows batch-1024 paper --rounds 5
    python benchmarks/versus.py --commit abc1234
    python benchmarks/versus.py measure ROW              # (child) one figure, one JSON line

The older commit is checked out into a temporary ``git worktree`` under the system's temporary
folder (removed at the end, never committed). Every figure comes from a fresh interpreter whose
``PYTHONPATH`` points at one tree's ``src``; the two trees take turns (which goes first
alternates by round), so a change in the machine's load falls on both. Each child warms up
(the first child of each tree also fills its numba cache, untimed) and reports the best of
``--repeats`` calls. The ratio is *this tree's speed over the old tree's*: above 1 is faster.
The rows are those of ``benchmarks/README.md``: ``batch-B`` (``simulate_batch`` of ``B`` paper
members, metrics only, agent-steps/s), ``paper`` (``simulate(paper)``, s) and ``swarm-N``
(``swarm`` with ``N`` UAVs, 0.6 s, metrics only, s per sample).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
ROWS = ("batch-1", "batch-64", "batch-1024", "paper", "swarm-1000", "swarm-10000", "swarm-100000")
BASE_COMMIT = "dd7977d"


def _best(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def measure(row: str, repeats: int) -> dict[str, Any]:
    """One row in this interpreter (whichever ``uavform`` it imports): value, unit, larger
    is faster or not."""
    import uavform

    try:
        from uavform.engine.loop import simulate_batch
    except ImportError:  # the layout before the role packages
        from uavform.engine import simulate_batch  # type: ignore[attr-defined,no-redef]

    kind, _, size = row.partition("-")
    if kind == "batch":
        sys.path.insert(0, str(HERE))
        from _members import batch_members

        members = batch_members(int(size), 32.0)
        warm = [m.with_overrides({"simulation.duration": m.simulation.dt}) for m in members[:16]]
        simulate_batch(warm, metrics_only=True)
        t = _best(lambda: simulate_batch(members, metrics_only=True), repeats)
        agent_steps = int(size) * members[0].formation.count * (members[0].steps + 1)
        return {"value": agent_steps / t, "unit": "agent-steps/s", "higher_is_faster": True}
    if kind == "paper":
        sc = uavform.load_scenario("paper")
        uavform.simulate(sc)
        return {"value": _best(lambda: uavform.simulate(sc), repeats), "unit": "s",
                "higher_is_faster": False}  # fmt: skip
    if kind == "swarm":
        sc = uavform.load_scenario("swarm", {"formation.count": int(size),
                                             "simulation.duration": 0.6})  # fmt: skip
        uavform.simulate(sc.with_overrides({"simulation.duration": sc.simulation.dt}),
                         metrics_only=True)  # fmt: skip
        t = _best(lambda: uavform.simulate(sc, metrics_only=True), repeats)
        return {"value": t / (sc.steps + 1), "unit": "s/step", "higher_is_faster": False}
    raise SystemExit(f"unknown row {row!r}; rows: {', '.join(ROWS)}")


def _child(src: Path, row: str, repeats: int) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "measure", row, "--repeats", str(repeats)],
        capture_output=True, text=True, env=env, cwd=str(src.parent), check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"{row} in {src}: {done.stderr.strip()[-400:]}")
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


#: The speed targets against the default commit: each row at least this ratio (this tree's speed
#: over dd7977d's, same run), and the swarm's cost per tenfold N at most SWARM_GROWTH.
RATIO_TARGETS = {"batch-1": 1.0, "batch-64": 1.0, "batch-1024": 1.5, "paper": 1.0}
SWARM_GROWTH = 6.0


def verdicts(results: list[dict[str, Any]]) -> list[str]:
    """One line per target of :data:`RATIO_TARGETS` and :data:`SWARM_GROWTH` that ``results``
    (of :func:`compare`) measured: the figure, the target and pass or miss."""
    lines = []
    for r in results:
        need = RATIO_TARGETS.get(r["row"])
        if need is not None:
            ok = "pass" if r["ratio"] >= need else "miss"
            lines.append(
                f"{r['row']:>13}: {r['ratio']:.2f}x the old tree (target >= {need:g}x): {ok}"
            )
    swarm = {
        int(r["row"].split("-")[1]): r["this"] for r in results if r["row"].startswith("swarm")
    }
    for n in sorted(swarm):
        if 10 * n in swarm:
            growth = swarm[10 * n] / swarm[n]
            ok = "pass" if growth <= SWARM_GROWTH else "miss"
            lines.append(f"  swarm {n:,} -> {10 * n:,}: cost x{growth:.1f} per sample "
                         f"(target <= {SWARM_GROWTH:g}x): {ok}")  # fmt: skip
    return lines


def _speed(r: dict[str, Any]) -> float:
    return float(r["value"]) if r["higher_is_faster"] else 1.0 / float(r["value"])


def compare(commit: str, rows: list[str], rounds: int, repeats: int) -> list[dict[str, Any]]:
    """Both trees, row by row, alternating; prints each pair and the ratio of speeds, and
    returns them: per row ``row``, ``unit``, ``this`` and ``old`` (best of the rounds, in the
    row's unit) and ``ratio`` (this tree's speed over the old one's, best/best)."""
    results: list[dict[str, Any]] = []
    tmp = Path(tempfile.mkdtemp(prefix="uavform-versus-"))
    old = tmp / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), commit],
                   check=True, capture_output=True)  # fmt: skip
    trees = {"this": ROOT / "src", commit: old / "src"}
    try:
        print(f"this tree {ROOT} vs {commit}; load {os.getloadavg()[0]:.2f}", flush=True)
        for src in trees.values():  # fill each tree's numba cache, untimed
            _child(src, "batch-1", 1)
        for row in rows:
            got: dict[str, list[float]] = {name: [] for name in trees}
            unit = ""
            for rnd in range(rounds):
                order = list(trees) if rnd % 2 == 0 else list(trees)[::-1]
                for name in order:
                    r = _child(trees[name], row, repeats)
                    got[name].append(_speed(r))
                    unit = r["unit"]
            ratios = [a / b for a, b in zip(got["this"], got[commit], strict=True)]
            best = {n: max(v) for n, v in got.items()}
            show = {n: (s if unit == "agent-steps/s" else 1.0 / s) for n, s in best.items()}
            print(f"{row:>13}: this {show['this']:.4g} {unit}, {commit} {show[commit]:.4g} "
                  f"{unit}; speed ratio best/best {best['this'] / best[commit]:.3f}, per round "
                  f"{', '.join(f'{x:.3f}' for x in ratios)} (median "
                  f"{statistics.median(ratios):.3f}); load {os.getloadavg()[0]:.2f}",
                  flush=True)  # fmt: skip
            results.append({"row": row, "unit": unit, "this": show["this"],
                            "old": show[commit], "ratio": best["this"] / best[commit]})  # fmt: skip
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                       check=False, capture_output=True)  # fmt: skip
        subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], check=False)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", nargs="?", default="compare", choices=("compare", "measure"))
    parser.add_argument("row", nargs="?", help="(measure) the row to measure")
    parser.add_argument("--commit", default=BASE_COMMIT)
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=ROWS)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    if args.what == "measure":
        print(json.dumps(measure(args.row, args.repeats)))
        return 0
    results = compare(args.commit, args.rows, args.rounds, args.repeats)
    if args.commit == BASE_COMMIT:
        print("targets (this tree against the tree before the open engine, same run):")
        for line in verdicts(results):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
