"""Worst-case search: where does a family fail? The cross-entropy method over the family's
search parameters, then each entrant's safety envelope over the first two.

Contract: a family's ``[search]`` table names a level and two or more parameters with their
ranges (:class:`~uavform.suite.definition.SearchSpace`). :func:`candidate` turns a parameter
point into that level's sweep with the point fixed and draws one run of it from a search seed
bank of its own. :func:`write_search` runs, for every entrant, the cross-entropy method
(:data:`ITERATIONS` rounds of :data:`POPULATION` points from a Gaussian clipped to the ranges,
refitted to the :data:`ELITE` share with the lowest safety margin), then a
:data:`GRID` × :data:`GRID` grid of the first two parameters (the others at mid-range) with
:data:`SEEDS` runs per cell, and writes ``DIR/search/FAMILY/``: ``search.json``,
``envelope.png`` and ``worst-ENTRANT.toml`` (the run of lowest margin found, for ``uavform
run``). Every run goes through the engine as the suite's runs do; the search is seeded, so it
repeats exactly.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavform.config.scenario import dump_scenario
from uavform.suite.definition import Definition, Family, merged
from uavform.suite.figures import envelope_figure
from uavform.suite.plan import Entrant, Task
from uavform.suite.runner import limits_of
from uavform.suite.worker import scenario_work
from uavform.sweep.engines import Batch, Engine
from uavform.sweep.spec import draw_run, read_sweep_data

__all__ = [
    "ELITE",
    "GRID",
    "ITERATIONS",
    "POPULATION",
    "SEEDS",
    "candidate",
    "margin",
    "write_search",
]

#: Cross-entropy rounds, points per round and the share kept to refit the Gaussian.
ITERATIONS, POPULATION, ELITE = 4, 24, 0.25
#: Envelope cells per axis and runs per cell.
GRID, SEEDS = 6, 3
#: Tables of a sweep whose ranges a search parameter fixes (others are scenario keys).
_FIELDS = ("obstacles", "route")


def candidate(family: Family, point: Mapping[str, float], index: int) -> Task:
    """The run ``index`` of the search bank at parameter ``point`` (key → value) of
    ``family``'s search level. A point that sets ``leader.speed_ref`` keeps the distance the
    leader flies, not the time: the duration scales with the level's speed over the point's
    (else a slow leader would fall short of the goal by construction, a failure of the task's
    clock rather than of the controller)."""
    assert family.search is not None
    level = family.search.level
    extra: dict[str, Any] = {}
    if "leader.speed_ref" in point:
        source = f"<suite>/families/{family.name}.toml (search)"
        nominal = read_sweep_data(family.level_sweep(level, 1), source).scenarios[0]
        scale = nominal.leader.speed_ref / float(point["leader.speed_ref"])
        extra["set"] = {"simulation.duration": nominal.simulation.duration * scale}
    for key, value in point.items():
        table, _, rest = key.partition(".")
        if table in _FIELDS:
            extra.setdefault(table, {})[rest] = [float(value), float(value)]
        else:
            extra.setdefault("set", {})[key] = float(value)
    sweep = merged(family.level_sweep(level, 1), extra)
    base = read_sweep_data(sweep, f"<suite>/families/{family.name}.toml (search)")
    child = np.random.SeedSequence([family.seed, 1, index])
    spec = draw_run(base, 0, child, index=index)
    return Task(family.name, level, index, {**spec.params, **point}, spec.scenario)


def margin(
    outcome_metrics: Mapping[str, Any], assessment: Mapping[str, Any], d_col: float
) -> float:
    """The safety margin of a run, m: the least of its obstacle clearance and its separation
    above ``d_col``; a run that fails another way counts ``−1`` below its margin when that
    is positive (so every failure scores below every success)."""
    sep = outcome_metrics.get("min_separation")
    value = float(outcome_metrics["min_obstacle_clearance"])
    if sep is not None:
        value = min(value, float(sep) - d_col)
    if not assessment["success"]:
        value = min(value, 0.0) - 1.0
    return value


def _fly(
    definition: Definition,
    family: Family,
    entrant: Entrant,
    points: Sequence[Mapping[str, float]],
    start: int,
    engine: Engine,
    backend: str,
) -> list[dict[str, Any]]:
    """Fly ``entrant`` on one run per point (bank indices from ``start``)."""
    tasks = [candidate(family, p, start + i) for i, p in enumerate(points)]
    flown = [(t, entrant.fly(t.scenario)[0]) for t in tasks]
    todo = [(i, t, sc) for i, (t, sc) in enumerate(flown) if sc is not None]
    limits = limits_of(definition, family)
    batches = [
        Batch(b, tuple(str(i) for i, _, _ in todo[b0 : b0 + 32]),
              tuple(dump_scenario(sc) for _, _, sc in todo[b0 : b0 + 32]), context=limits)
        for b, b0 in enumerate(range(0, len(todo), 32))
    ]  # fmt: skip
    results: dict[int, dict[str, Any]] = {}
    for _, outcomes in engine.run(batches, backend, entrant.controller, work=scenario_work):
        for o in outcomes:
            i = int(o.run_id)
            if o.status != "done" or o.metrics is None or o.assessment is None:
                continue
            sc = flown[i][1]
            assert sc is not None
            results[i] = {
                "x": dict(points[i]), "index": start + i, "success": o.assessment["success"],
                "primary": o.assessment["primary"],
                "margin": margin(o.metrics, o.assessment, sc.control.d_col),
                "scenario": dump_scenario(sc),
            }  # fmt: skip
    return [results[i] for i in sorted(results)]


def _cem(
    definition: Definition, family: Family, entrant: Entrant, engine: Engine, backend: str
) -> list[dict[str, Any]]:
    assert family.search is not None
    keys = list(family.search.parameters)
    lo = np.array([family.search.parameters[k][0] for k in keys])
    hi = np.array([family.search.parameters[k][1] for k in keys])
    mean, std = (lo + hi) / 2, (hi - lo) / 2
    rng = np.random.default_rng([family.seed, 2])
    samples: list[dict[str, Any]] = []
    for it in range(ITERATIONS):
        xs = np.clip(rng.normal(mean, std, size=(POPULATION, len(keys))), lo, hi)
        points = [dict(zip(keys, map(float, x), strict=True)) for x in xs]
        got = _fly(definition, family, entrant, points, it * POPULATION, engine, backend)
        for g in got:
            g["iteration"] = it
        samples += got
        if not got:
            break
        elite = sorted(got, key=lambda g: g["margin"])[: max(2, int(ELITE * len(got)))]
        pts = np.array([[g["x"][k] for k in keys] for g in elite])
        mean, std = pts.mean(axis=0), np.maximum(pts.std(axis=0), 0.02 * (hi - lo))
    return samples


def _envelope(
    definition: Definition, family: Family, entrant: Entrant, engine: Engine, backend: str
) -> dict[str, Any]:
    assert family.search is not None
    params = family.search.parameters
    keys = list(params)
    axes = [np.linspace(*params[k], GRID) for k in keys[:2]]
    rest = {k: (params[k][0] + params[k][1]) / 2 for k in keys[2:]}
    cells = [(i, j) for i in range(GRID) for j in range(GRID)]
    points = [{keys[0]: float(axes[0][i]), keys[1]: float(axes[1][j]), **rest}
              for i, j in cells for _ in range(SEEDS)]  # fmt: skip
    got = _fly(definition, family, entrant, points, 10_000, engine, backend)
    rate = np.full((GRID, GRID), np.nan)
    wins = np.zeros((GRID, GRID))
    count = np.zeros((GRID, GRID))
    where = {(float(axes[0][i]), float(axes[1][j])): (i, j) for i, j in cells}
    for g in got:
        i, j = where[(g["x"][keys[0]], g["x"][keys[1]])]
        count[i, j] += 1
        wins[i, j] += g["success"]
    np.divide(wins, count, out=rate, where=count > 0)
    return {"x": axes[0].tolist(), "y": axes[1].tolist(),
            "rate": [[None if np.isnan(v) else float(v) for v in row] for row in rate],
            "runs": int(count.sum())}  # fmt: skip


def write_search(
    definition: Definition,
    family_name: str,
    entrants: Sequence[Entrant],
    out: Path,
    engine: Engine,
    backend: str = "auto",
) -> Path:
    """Search ``family_name`` for each entrant and write ``out/search/FAMILY/`` (see the
    module docstring); returns that folder."""
    family = definition.families[family_name]
    assert family.search is not None
    folder = out / "search" / family_name
    folder.mkdir(parents=True, exist_ok=True)
    samples, envelope, worst = {}, {}, {}
    for entrant in entrants:
        found = _cem(definition, family, entrant, engine, backend)
        samples[entrant.name] = [{k: v for k, v in s.items() if k != "scenario"} for s in found]
        envelope[entrant.name] = _envelope(definition, family, entrant, engine, backend)
        if found:
            low = min(found, key=lambda s: s["margin"])
            (folder / f"worst-{entrant.name}.toml").write_text(low["scenario"], encoding="utf-8")
            worst[entrant.name] = {k: v for k, v in low.items() if k != "scenario"}
    data = {
        "suite": definition.name, "version": definition.version, "family": family_name,
        "level": family.search.level, "parameters": list(family.search.parameters),
        "ranges": {k: list(v) for k, v in family.search.parameters.items()},
        "method": {"iterations": ITERATIONS, "population": POPULATION, "elite": ELITE,
                   "grid": GRID, "seeds_per_cell": SEEDS},
        "samples": samples, "envelope": envelope, "worst": worst,
    }  # fmt: skip
    (folder / "search.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    envelope_figure(data).savefig(folder / "envelope.png", dpi=110)
    return folder
