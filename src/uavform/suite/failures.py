"""Failure forensics on disk: for every entrant and cause, its worst run as a scenario file, a
replay page and the facts of its failure, in ``DIR/failures/``.

Contract: :func:`worst_runs` picks, among the ``done`` rows of one tier, the run of largest
severity for each ``(entrant, cause)`` present (any run whose causes include it).
:func:`write_failures` simulates each again in this process with every sample recorded (the
scenario is the stored resolved TOML, so ``uavform run DIR/failures/E/C/scenario.toml`` gives
the same run; a user's controller needs its ``--controller`` again) and writes
``scenario.toml``, ``replay.html`` and ``forensics.json`` per case, and ``README.md`` listing
them with the command that reruns each. An entrant whose controller is not at hand gets the
scenario and the facts, and no replay. The folder is rebuilt whole each time.
"""

from __future__ import annotations

import json
import math
import shutil
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from uavform.config.scenario import Scenario
from uavform.controllers.loader import ControllerSpec, made_for
from uavform.engine.loop import simulate
from uavform.replay.page import write_replay

__all__ = ["FAILURES", "worst_runs", "write_failures"]

#: The folder's name inside a results folder.
FAILURES = "failures"


def worst_runs(
    rows: Sequence[Mapping[str, Any]], samples: int
) -> dict[tuple[str, str], Mapping[str, Any]]:
    """``(entrant, cause)`` → the ``done`` row (sample below ``samples``) of largest
    severity for that cause; ties go to the first in task order."""
    out: dict[tuple[str, str], Mapping[str, Any]] = {}
    best: dict[tuple[str, str], float] = {}
    for r in rows:
        if r["status"] != "done" or r["sample"] >= samples:
            continue
        a = r["assessment"]
        for cause in a["causes"]:
            key = (str(r["entrant"]), str(cause))
            given = a["severity"][cause]  # None: not finite (stored as JSON null)
            value = math.inf if given is None else float(given)
            if key not in best or value > best[key]:
                best[key], out[key] = value, r
    return out


def _case(
    folder: Path,
    row: Mapping[str, Any],
    cause: str,
    controller: ControllerSpec | None,
    needs_controller: bool,
) -> dict[str, Any]:
    folder.mkdir(parents=True)
    text = str(row["scenario"])
    (folder / "scenario.toml").write_text(text, encoding="utf-8")
    a = row["assessment"]
    facts = {
        "entrant": row["entrant"], "cause": cause,
        "task": f"{row['family']}/{row['level']}/{row['sample']}",
        "params": row["params"], "severity": a["severity"][cause], "details": a["details"][cause],
        "causes": a["causes"], "passed": a["passed"],
    }  # fmt: skip
    (folder / "forensics.json").write_text(json.dumps(facts, indent=2) + "\n", encoding="utf-8")
    replay = None
    if controller is not None or not needs_controller:
        scenario = Scenario.model_validate(tomllib.loads(text))
        run = simulate(scenario, controller=made_for(controller, scenario.controller.params))
        replay = write_replay(run, folder / "replay.html", run.metrics()).name
    return {**facts, "replay": replay}


def _command(entrant: Mapping[str, Any], where: Path) -> str:
    spec = entrant.get("controller")
    extra = f" --controller {spec}" if spec else ""
    return f"uavform run {where / 'scenario.toml'}{extra}"


def write_failures(
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    samples: int,
    entrants: Sequence[Mapping[str, Any]],
    controllers: Mapping[str, ControllerSpec],
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Rebuild ``out/failures/`` from the results ``rows`` of a tier of ``samples`` per
    level; ``entrants`` the database's entrant rows, ``controllers`` the user controllers at
    hand by entrant name. Returns one summary per case written."""
    root = out / FAILURES
    tmp = out / f".{FAILURES}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    by_name = {str(e["name"]): e for e in entrants}
    cases = []
    for (entrant, cause), row in sorted(worst_runs(rows, samples).items()):
        if progress is not None:
            progress(f"{entrant}/{cause}")
        needs = by_name.get(entrant, {}).get("kind") == "controller"
        case = _case(tmp / entrant / cause, row, cause, controllers.get(entrant), needs)
        case["command"] = _command(by_name.get(entrant, {}), root / entrant / cause)
        cases.append(case)
    lines = ["# Failures: the worst run of each cause, per entrant", "",
             "Each folder holds `scenario.toml` (the run, resolved), `forensics.json` (what "
             "failed, where and when) and `replay.html` (open it in a browser).", ""]  # fmt: skip
    for c in cases:
        sev = "not finite" if c["severity"] is None else f"{c['severity']:.3g}"
        head = f"## {c['entrant']}: {c['cause']} (task {c['task']}, severity {sev})"
        lines += [head,
                  "", f"- facts: `{json.dumps(c['details'])}`", f"- rerun: `{c['command']}`",
                  f"- replay: {'`replay.html`' if c['replay'] else 'needs the --controller again'}",
                  ""]  # fmt: skip
    if not cases:
        lines.append("No run failed.")
    (tmp / "README.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    shutil.rmtree(root, ignore_errors=True)
    tmp.rename(root)
    return cases
