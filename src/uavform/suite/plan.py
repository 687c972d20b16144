"""The suite expanded into runs: every task of a tier, and the entrants that fly them.

Contract: :func:`plan_tasks` draws the first ``samples`` runs of every level of every family
(each level a sweep of :mod:`uavform.sweep.spec`, drawn from the family's seed bank with
:func:`~uavform.sweep.spec.draw_run`, so a larger tier's runs begin with a smaller one's);
a :class:`Task` is keyed ``family/level/sample``. An :class:`Entrant` is what flies them: a
built-in variant (its overrides on every scenario) or a user's controller; :meth:`Entrant.fly`
gives the scenario it flies on a task, or why it cannot (the CBF filter refuses a world of
boxes: that task is not applicable to it).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavform.compare.variants import VARIANTS, Variant, parse_variants, user_variant
from uavform.config.scenario import Scenario, ScenarioError, dump_scenario
from uavform.controllers.loader import ControllerSpec
from uavform.suite.definition import Definition, Family
from uavform.sweep.spec import draw_run, read_sweep_data

__all__ = ["Entrant", "Task", "entrants_from", "level_scenarios", "plan_tasks"]


@dataclass(frozen=True)
class Task:
    """One run of the suite before an entrant flies it: ``family``, ``level`` and ``sample``
    (its key ``family/level/sample``), the drawn ``params`` and the ``scenario``."""

    family: str
    level: int
    sample: int
    params: dict[str, Any]
    scenario: Scenario

    @property
    def key(self) -> str:
        """``family/level/sample``."""
        return f"{self.family}/{self.level}/{self.sample}"


@dataclass(frozen=True)
class Entrant:
    """What flies the suite: ``name`` (on the board), a one-line ``summary``, the
    ``overrides`` it applies to every scenario and its ``controller`` (``None``: the
    built-in one the scenario describes). ``fingerprint`` tells two entrants of one name
    apart (their overrides, or the controller's source)."""

    name: str
    summary: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    controller: ControllerSpec | None = None

    @property
    def fingerprint(self) -> str:
        """sha256 (16 hex digits) of the overrides and the controller's name and source."""
        what = {
            "overrides": dict(self.overrides),
            "controller": None
            if self.controller is None
            else [self.controller.attribute, self.controller.source],
        }
        return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def kind(self) -> str:
        """``variant`` (built in) or ``controller`` (a user's)."""
        return "variant" if self.controller is None else "controller"

    def fly(self, task: Task) -> tuple[Scenario | None, str | None]:
        """``(scenario, None)`` that this entrant flies on ``task``, or ``(None, why)`` when
        the task is not applicable to it."""
        if not self.overrides:
            return task.scenario, None
        try:
            return task.scenario.with_overrides(dict(self.overrides)), None
        except ScenarioError as exc:
            first = exc.lines[0] if exc.lines else "refused"
            return None, first.split(": ", 2)[-1]


def _entrant(variant: Variant) -> Entrant:
    return Entrant(variant.name, variant.summary, variant.overrides, variant.controller)


def entrants_from(variants: str | None, controllers: Sequence[ControllerSpec]) -> list[Entrant]:
    """The entrants of ``--variants a,b`` (``None``: ``paper`` alone, unless controllers are
    given, then none) and of each ``--controller``. Raises
    :class:`~uavform.config.scenario.ScenarioError` naming an unknown variant."""
    names = parse_variants(variants) if variants is not None else ([] if controllers else ["paper"])
    out = [_entrant(VARIANTS[n]) for n in names]
    for spec in controllers:
        out.append(_entrant(user_variant(spec, [e.name for e in out])))
    return out


def level_scenarios(
    family: Family, level: int, samples: int, start: int = 0
) -> list[tuple[dict[str, Any], Scenario]]:
    """Draws ``start … samples − 1`` of ``level`` of ``family``: ``(params, scenario)``
    each. Raises :class:`~uavform.config.scenario.ScenarioError` on a draw the sweep refuses."""
    source = f"<suite>/families/{family.name}.toml (level {level})"
    base = read_sweep_data(family.level_sweep(level, samples), source)
    children = np.random.SeedSequence(family.seed).spawn(samples)
    out = []
    for s in range(start, samples):
        spec = draw_run(base, 0, children[s], index=s)
        out.append((spec.params, spec.scenario))
    return out


def plan_tasks(
    definition: Definition,
    tier: str,
    families: Sequence[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[Task]:
    """Every task of ``tier`` for ``families`` (``None``: all), family by family, level by
    level, sample by sample. ``progress(done, total)`` is called after each level."""
    names = list(definition.families) if families is None else list(families)
    samples = definition.samples(tier)
    levels = [(n, i) for n in names for i in range(len(definition.families[n].levels))]
    tasks: list[Task] = []
    for done, (name, level) in enumerate(levels, 1):
        family = definition.families[name]
        for s, (params, scenario) in enumerate(level_scenarios(family, level, samples)):
            tasks.append(Task(name, level, s, params, scenario))
        if progress is not None:
            progress(done, len(levels))
    return tasks


def scenario_text(scenario: Scenario) -> str:
    """The resolved TOML of ``scenario`` (what is stored and what the worker reads)."""
    return dump_scenario(scenario)
