"""The leaderboard: success rates per family and level for every entrant, with Wilson
intervals, the mean effort, tracking error and time to pass, and the count of each cause.

Contract: :func:`board_data` reads the rows of a results database
(:func:`~uavform.suite.store.read_results`) of one tier (the tasks whose sample is below the
tier's size) and returns the board as plain JSON data (``leaderboard.json``);
:func:`board_markdown` renders it (``leaderboard.md``). A cell's rate is ``successes / n`` over
the ``done`` runs of that entrant, family and level; runs that raised (``failed``) and tasks the
entrant cannot fly (``n/a``) are counted apart and never enter a rate.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from uavform.suite.definition import Definition
from uavform.suite.forensics import CAUSES
from uavform.sweep.criteria import wilson

__all__ = ["BOARD_CAUSES", "MEASURES", "board_data", "board_markdown", "cell_of"]

#: The causes the board counts: the forensics' causes, and ``error`` for a run that raised.
BOARD_CAUSES: dict[str, str] = {
    **CAUSES,
    "error": "the simulation raised (the traceback is in the results database)",
}

#: Means shown per cell: key → (what, unit, where it comes from).
MEASURES: dict[str, tuple[str, str]] = {
    "effort": ("mean control acceleration ‖u‖ (metric mean_control_accel), mean over runs", "m/s²"),
    "tracking": ("largest position error (metric max_position_error), mean over runs", "m"),
    "time_to_pass": ("time until every UAV is past the goal, mean over successful runs", "s"),
}


def _mean(values: Iterable[float | None]) -> float | None:
    kept = [float(v) for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def cell_of(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The board's numbers over ``rows`` (results rows of one entrant, any tasks): ``n``
    flown (done or raised), ``success``, ``rate`` and its 95 % Wilson interval
    ``low``/``high``, ``failed`` (raised), ``na``, the :data:`MEASURES` (over the done runs)
    and the count of each primary cause of :data:`BOARD_CAUSES` (``causes``)."""
    done = [r for r in rows if r["status"] == "done"]
    raised = sum(r["status"] == "failed" for r in rows)
    wins = sum(bool(r["success"]) for r in done)
    n = len(done) + raised
    low, high = wilson(wins, n)
    causes = {c: 0 for c in BOARD_CAUSES}
    for r in done:
        if r["primary"] is not None:
            causes[str(r["primary"])] += 1
    causes["error"] = raised
    return {
        "n": n,
        "success": wins,
        "rate": wins / n if n else None,
        "low": low,
        "high": high,
        "failed": raised,
        "na": sum(r["status"] == "n/a" for r in rows),
        "effort": _mean(r["metrics"].get("mean_control_accel") for r in done),
        "tracking": _mean(r["metrics"].get("max_position_error") for r in done),
        "time_to_pass": _mean(r["assessment"]["time_to_pass"] for r in done if r["success"]),
        "causes": causes,
    }


def board_data(
    definition: Definition,
    tier: str,
    rows: Sequence[Mapping[str, Any]],
    entrants: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """The board of ``tier`` over the results ``rows`` of ``entrants`` (the database's
    ``entrants`` rows, board order), as JSON data."""
    samples = definition.samples(tier)
    kept = [r for r in rows if r["sample"] < samples and r["family"] in definition.families]
    by: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for r in kept:
        by.setdefault((r["entrant"], r["family"], r["level"]), []).append(r)
    names = [str(e["name"]) for e in entrants]
    families, cells, totals = [], [], []
    for fname, family in definition.families.items():
        levels = [{"index": i, "label": family.label(i), "difficulty": dict(lv.difficulty)}
                  for i, lv in enumerate(family.levels)]  # fmt: skip
        families.append({
            "name": fname, "title": family.title, "why": family.why, "goal": family.goal,
            "axis": family.axis, "axis_label": family.axis_label, "series": family.series,
            "series_label": family.series_label, "levels": levels,
        })  # fmt: skip
        for name in names:
            for i in range(len(family.levels)):
                cells.append({"entrant": name, "family": fname, "level": i,
                              **cell_of(by.get((name, fname, i), []))})  # fmt: skip
            mine = [r for (e, f, _), rs in by.items() if e == name and f == fname for r in rs]
            totals.append({"entrant": name, "family": fname, **cell_of(mine)})
    overall = [
        {"entrant": name, **cell_of([r for r in kept if r["entrant"] == name])} for name in names
    ]
    versions = sorted({str((r.get("provenance") or {}).get("uavform_version")) for r in kept
                       if r["status"] == "done"})  # fmt: skip
    return {
        "suite": definition.name,
        "version": definition.version,
        "tier": tier,
        "samples_per_level": samples,
        "uavform_versions": versions,
        "causes": dict(BOARD_CAUSES),
        "measures": {k: {"what": w, "unit": u} for k, (w, u) in MEASURES.items()},
        "entrants": [dict(e) for e in entrants],
        "families": families,
        "overall": overall,
        "totals": totals,
        "cells": cells,
    }


def _rate(cell: Mapping[str, Any]) -> str:
    if cell["n"] == 0:
        return "n/a" if cell["na"] else "–"
    rate, low, high = (100 * cell[k] for k in ("rate", "low", "high"))
    return f"{rate:.0f} % [{low:.0f}, {high:.0f}] ({cell['n']})"


def _num(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _table(head: Sequence[str], body: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return [*lines, ""]


def board_markdown(board: Mapping[str, Any], figures: Sequence[str] = ()) -> str:
    """``leaderboard.md`` of :func:`board_data`'s ``board``; ``figures`` are file names
    under ``figures/`` to show."""
    names = [e["name"] for e in board["entrants"]]
    total = {(t["entrant"], t["family"]): t for t in board["totals"]}
    flown = {t["family"] for t in board["totals"] if t["n"] or t["na"] or t["failed"]}
    families = [f for f in board["families"] if f["name"] in flown]
    fams = [f["name"] for f in families]
    lines = [
        f"# Leaderboard: {board['suite']} {board['version']}, tier {board['tier']}",
        "",
        f"Up to {board['samples_per_level']} runs per level of every family (an entrant flown "
        "with --first has fewer: each cell gives its number of runs in brackets). Rates are the "
        "share of runs meeting every criterion (docs/suite.md), with 95 % Wilson intervals; a "
        "run that raised counts as failed (cause error). The totals pool every run of a family, "
        "so where levels have unequal numbers of runs they weigh unequally. n/a: the entrant "
        "cannot fly that family's worlds.",
        "",
        "## Overall",
        "",
    ]
    lines += _table(
        ["entrant", "all families", *fams],
        ([e, _rate(o)] + [_rate(total[(e, f)]) for f in fams]
         for e, o in zip(names, board["overall"], strict=True)),
    )  # fmt: skip
    lines += ["## Causes of failure (primary cause, count)", ""]
    causes = list(board["causes"])
    lines += _table(["entrant", *causes],
                    ([o["entrant"], *(str(o["causes"][c]) for c in causes)]
                     for o in board["overall"]))  # fmt: skip
    lines += ["## Effort, tracking and time to pass (per family)", ""]
    lines += _table(
        ["entrant", "family", "effort m/s²", "tracking m", "time to pass s"],
        ([e, f, _num(total[(e, f)]["effort"]), _num(total[(e, f)]["tracking"]),
          _num(total[(e, f)]["time_to_pass"])] for e in names for f in fams),
    )  # fmt: skip
    cells = {(c["entrant"], c["family"], c["level"]): c for c in board["cells"]}
    for fam in families:
        lines += [f"## {fam['title']} ({fam['name']})", "", fam["why"], ""]
        lines += _table(
            ["level", *names],
            ([lv["label"], *(_rate(cells[(e, fam["name"], lv["index"])]) for e in names)]
             for lv in fam["levels"]),
        )  # fmt: skip
        shown = f"curve-{fam['name']}.png"
        if shown in figures:
            lines += [f"![success against {fam['axis_label']}](figures/{shown})", ""]
    if "causes.png" in figures:
        lines += ["## Causes", "", "![causes of failure per entrant](figures/causes.png)", ""]
    lines += [
        "## Causes of failure, what they mean",
        "",
        *(f"- **{k}**: {v}" for k, v in board["causes"].items()),
        "",
        f"uavform {', '.join(board['uavform_versions']) or '–'}.",
        "",
    ]
    return "\n".join(lines)
