"""The variants over a sweep's scenarios, through the sweep engine, with success rates.

Contract: :func:`variant_plan` derives, from an expanded :class:`~uavform.sweep.spec.SweepPlan`,
the plan of one variant — the same runs (optionally the first ``limit``) with the variant's
overrides of :data:`~uavform.compare.variants.VARIANTS` applied, so every variant meets the same
draws. :func:`run_variant_sweeps` runs each variant's plan with
:func:`~uavform.sweep.runner.run_sweep` into its own SQLite database (``sweep/<variant>.sqlite``
in the comparison folder: stop and rerun to resume) and returns the summary that goes into
``comparison.json``: per variant the success count, rate and Wilson 95 % interval of every
criterion of :data:`~uavform.sweep.criteria.CRITERIA`, paired wins and losses against ``paper``,
and the spread of the main metrics. :func:`sweep_markdown` and :func:`plot_success_rates`
present it.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes

from uavform.compare.variants import Variant, resolve_variant, variant_scenario
from uavform.config.scenario import dump_scenario
from uavform.figures import style as ps
from uavform.sweep.criteria import CRITERIA, bounds_of, judge, wilson
from uavform.sweep.engines import Engine
from uavform.sweep.runner import Tally, open_store, run_sweep
from uavform.sweep.spec import RunSpec, SweepPlan, run_id
from uavform.sweep.store import read_runs

__all__ = [
    "SWEEP_METRICS",
    "plot_success_rates",
    "run_variant_sweeps",
    "summarise_variant",
    "sweep_markdown",
    "variant_plan",
]

#: Metrics whose spread over the sweep's runs is reported (those present in the database).
SWEEP_METRICS: tuple[str, ...] = (
    "obstacle_contacts",
    "min_obstacle_clearance",
    "separation_violations",
    "min_separation",
    "peak_control_accel",
    "mean_control_accel",
    "max_position_error",
    "recovery_time_max",
    "mode_switches",
    "chattering_switches",
    "single_file_fraction",
    "stalls",
)


#: Metrics whose worst value over the runs is the smallest.
_LOW_IS_BAD = frozenset({"min_obstacle_clearance", "min_separation"})


def variant_plan(plan: SweepPlan, variant: Variant | str, limit: int | None = None) -> SweepPlan:
    """The runs of ``plan`` (the first ``limit``; ``None``: all) with ``variant`` applied;
    named ``<sweep>-<variant>``. Raises :class:`~uavform.config.scenario.ScenarioError` when a
    run's scenario does not take the variant."""
    name = resolve_variant(variant).name
    runs = plan.runs if limit is None else plan.runs[:limit]
    derived = []
    for r in runs:
        sc = variant_scenario(r.scenario, variant)
        toml = dump_scenario(sc)
        derived.append(RunSpec(r.index, r.grid_point, r.sample, r.params, sc, toml, run_id(toml)))
    return replace(plan, name=f"{plan.name}-{name}", runs=tuple(derived))


def _spread(values: Sequence[float]) -> dict[str, Any]:
    if not values:
        return {"n": 0, "mean": None, "median": None, "min": None, "max": None}
    return {
        "n": len(values),
        "mean": float(statistics.fmean(values)),
        "median": float(statistics.median(values)),
        "min": float(min(values)),
        "max": float(max(values)),
    }


def summarise_variant(plan: SweepPlan, db: Path) -> dict[str, Any]:
    """Success rates (with Wilson 95 % intervals) and metric spreads of one variant's runs
    in ``db``; ``simulation_time_s`` sums the runs' simulation times (s, a batch's time shared
    by its members); ``per_run`` holds each done run's ``all`` verdict by run index."""
    by_id = {r.run_id: r for r in plan.runs}
    rows = [row for row in read_runs(db) if row["run_id"] in by_id]
    done = [row for row in rows if row["status"] == "done"]
    verdicts = {
        int(row["run_index"]): judge(row, bounds_of(by_id[row["run_id"]].scenario)) for row in done
    }
    success = {}
    for key in CRITERIA:
        k = sum(v[key] for v in verdicts.values())
        lo, hi = wilson(k, len(verdicts))
        success[key] = {
            "count": k,
            "rate": k / len(verdicts) if verdicts else None,
            "wilson95": [lo, hi],
        }
    metrics = {}
    for key in SWEEP_METRICS:
        if done and key in done[0]:
            vals = [float(row[key]) for row in done if row[key] is not None]
            metrics[key] = {**_spread(vals), "missing": len(done) - len(vals)}
    return {
        "runs": len(plan.runs),
        "simulation_time_s": float(sum(row["wall_time_s"] or 0.0 for row in done)),
        "done": len(done),
        "failed": sum(row["status"] == "failed" for row in rows),
        "success": success,
        "metrics": metrics,
        "per_run": {str(i): v["all"] for i, v in sorted(verdicts.items())},
    }


def run_variant_sweeps(
    plan: SweepPlan,
    names: Sequence[str | Variant],
    folder: Path,
    engine: Engine,
    *,
    limit: int | None = None,
    batch_size: int = 8,
    progress: Callable[[str, Tally], None] | None = None,
) -> dict[str, Any]:
    """Run every variant in ``names`` over ``plan`` (numpy path) into
    ``folder/sweep/<variant>.sqlite`` and return the sweep summary of ``comparison.json``.

    Runs already done in a database are skipped (resume). ``progress(variant, tally)`` is
    called after every batch.
    """
    (folder / "sweep").mkdir(parents=True, exist_ok=True)
    entries = []
    for entry in names:
        variant = resolve_variant(entry)
        name = variant.name
        vplan = variant_plan(plan, variant, limit)
        db = folder / "sweep" / f"{name}.sqlite"
        bar: Callable[[Tally], None] | None = None
        if progress is not None:

            def bar(t: Tally, _name: str = name) -> None:
                progress(_name, t)

        with open_store(vplan, db, controller=variant.controller) as store:
            result = run_sweep(
                vplan, store, engine, batch_size=batch_size, backend="numpy", progress=bar,
                controller=variant.controller,
            )  # fmt: skip
        summary = summarise_variant(vplan, db)
        entries.append(
            {
                "name": name,
                "db": str(db.relative_to(folder)),
                "invocation_wall_time_s": result.wall_time_s,
                **summary,
            }
        )
    _paired(entries)
    return {
        "file": str(plan.path),
        "sweep": plan.name,
        "runs": len(plan.runs) if limit is None else min(limit, len(plan.runs)),
        "criteria": dict(CRITERIA),
        "variants": entries,
    }


def _paired(entries: list[dict[str, Any]]) -> None:
    """Add ``vs_paper``: runs where the variant meets every criterion and ``paper`` does not
    (``better``), and the reverse (``worse``), over the runs both finished."""
    base = next((e for e in entries if e["name"] == "paper"), None)
    if base is None:
        return
    ref = base["per_run"]
    for e in entries:
        common = ref.keys() & e["per_run"].keys()
        e["vs_paper"] = {
            "runs": len(common),
            "better": sum(e["per_run"][i] and not ref[i] for i in common),
            "worse": sum(ref[i] and not e["per_run"][i] for i in common),
        }


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f} %"


def sweep_markdown(sweep: Mapping[str, Any]) -> list[str]:
    """Markdown lines of the sweep section: success rates with Wilson 95 % intervals per
    variant and criterion, paired wins/losses against ``paper``, and metric medians."""
    variants = sweep["variants"]
    lines = [
        f"## Over the sweep `{sweep['sweep']}` ({sweep['runs']} runs, file `{sweep['file']}`)",
        "",
        "Success rate per criterion, with the Wilson 95 % interval; criteria: "
        + "; ".join(f"`{k}` — {v}" for k, v in sweep["criteria"].items())
        + ".",
        "",
        "| variant | done | failed | " + " | ".join(sweep["criteria"]) + " | better / worse "
        "than paper |",
        "|---|---:|---:|" + "---|" * len(sweep["criteria"]) + "---:|",
    ]
    for v in variants:
        cells = []
        for key in sweep["criteria"]:
            s = v["success"][key]
            lo, hi = s["wilson95"]
            cells.append(f"{_pct(s['rate'])} [{100 * lo:.1f}, {100 * hi:.1f}]")
        vp = v.get("vs_paper")
        paired = "–" if vp is None else f"{vp['better']} / {vp['worse']}"
        lines.append(f"| {v['name']} | {v['done']} | {v['failed']} | {' | '.join(cells)} | "
                     f"{paired} |")  # fmt: skip
    keys = [k for k in SWEEP_METRICS if any(k in v["metrics"] for v in variants)]
    lines += ["", "Median over the runs (in brackets the worst run: the minimum of a clearance or "
              "separation, the maximum of anything else):", ""]  # fmt: skip
    lines += ["| variant | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
    for v in variants:
        cells = []
        for k in keys:
            m = v["metrics"].get(k)
            if m is None or m["n"] == 0:
                cells.append("–")
            else:
                worst = m["min"] if k in _LOW_IS_BAD else m["max"]
                cells.append(f"{m['median']:.3g} ({worst:.3g})")
        lines.append(f"| {v['name']} | " + " | ".join(cells) + " |")
    return lines


def plot_success_rates(sweep: Mapping[str, Any], ax: Axes | None = None) -> Axes:
    """Success rate (%) per variant and criterion as bars with Wilson 95 % error bars."""
    variants = sweep["variants"]
    criteria = list(sweep["criteria"])
    ax = ps.new_axes(ax, (11.0, 4.8))
    width = 0.8 / len(criteria)
    x = np.arange(len(variants))
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    for c, key in enumerate(criteria):
        rates = np.array([100 * (v["success"][key]["rate"] or 0.0) for v in variants])
        lo = np.array([100 * v["success"][key]["wilson95"][0] for v in variants])
        hi = np.array([100 * v["success"][key]["wilson95"][1] for v in variants])
        ax.bar(x + (c - (len(criteria) - 1) / 2) * width, rates, width, color=cmap(c),
               yerr=np.vstack([rates - lo, hi - rates]), capsize=2, label=key)  # fmt: skip
    ax.set_xticks(x)
    ax.set_xticklabels([v["name"] for v in variants], rotation=20)
    ax.set_ylabel("runs meeting the criterion (%)")
    ax.set_ylim(0, 105)
    ax.set_title(f"{sweep['sweep']}: success rate per variant ({sweep['runs']} runs, "
                 "Wilson 95 % intervals)")  # fmt: skip
    ax.grid(True, axis="y", alpha=0.3)
    ps.outside_legend(ax)
    return ax
