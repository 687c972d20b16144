"""The suite's tasks and the entrants that fly them.

Contract: a task is one draw of one level of one family, keyed ``family/level/sample``
(:func:`task_keys` lists a tier's). Each level is a sweep of :mod:`uavform.sweep.spec`;
:func:`draw_task` draws sample ``s`` of a level from child ``s`` of the family's seed bank
(``SeedSequence(seed).spawn``) with :func:`~uavform.sweep.spec.draw_run`, so a task is the
same wherever it is drawn, and a larger tier's tasks begin with a smaller one's. The workers
draw their own tasks (the submitting process only lists keys); :func:`check_levels` validates
every level's sweep before anything runs. An :class:`Entrant` is what flies them: a built-in
variant (its overrides on every scenario) or a user's controller; :meth:`Entrant.fly` gives
the scenario it flies, or why it cannot (the CBF filter refuses a world of boxes: that task is
not applicable to it).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavform.compare.variants import VARIANTS, Variant, parse_variants, user_variant
from uavform.config.scenario import Scenario, ScenarioError
from uavform.controllers.loader import ControllerSpec
from uavform.suite.definition import Definition, Family
from uavform.sweep.spec import SweepBase, draw_run, read_sweep_data

__all__ = [
    "Entrant",
    "Task",
    "check_levels",
    "draw_task",
    "entrants_from",
    "level_base",
    "level_scenarios",
    "plan_tasks",
    "task_keys",
]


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
    built-in one the scenario describes); ``needs_route``: it flies only tasks on a route
    (elsewhere it is another entrant's controller). ``fingerprint`` tells two entrants of
    one name apart (their overrides, or the controller's source)."""

    name: str
    summary: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    controller: ControllerSpec | None = None
    needs_route: bool = False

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

    def fly(self, scenario: Scenario) -> tuple[Scenario | None, str | None]:
        """``(scenario, None)`` that this entrant flies on a task's ``scenario``, or
        ``(None, why)`` when the task is not applicable to it."""
        if self.needs_route and scenario.leader.route is None:
            return None, "needs a [leader] route (on a straight line it is the paper's controller)"
        if not self.overrides:
            return scenario, None
        try:
            return scenario.with_overrides(dict(self.overrides)), None
        except ScenarioError as exc:
            first = exc.lines[0] if exc.lines else "refused"
            return None, first.split(": ", 2)[-1]


def _entrant(variant: Variant) -> Entrant:
    return Entrant(
        variant.name, variant.summary, variant.overrides, variant.controller, variant.needs_route
    )


def entrants_from(variants: str | None, controllers: Sequence[ControllerSpec]) -> list[Entrant]:
    """The entrants of ``--variants a,b`` (``None``: ``paper`` alone, unless controllers are
    given, then none) and of each ``--controller``. Raises
    :class:`~uavform.config.scenario.ScenarioError` naming an unknown variant."""
    names = parse_variants(variants) if variants is not None else ([] if controllers else ["paper"])
    out = [_entrant(VARIANTS[n]) for n in names]
    for spec in controllers:
        out.append(_entrant(user_variant(spec, [e.name for e in out])))
    return out


def level_base(family: Family, level: int) -> SweepBase:
    """The validated sweep of ``level`` of ``family`` (read once, drawn from many times)."""
    source = f"<suite>/families/{family.name}.toml (level {level})"
    return read_sweep_data(family.level_sweep(level, 1), source)


def check_levels(definition: Definition, families: Sequence[str] | None = None) -> None:
    """Validate every level's sweep of ``families`` (``None``: all); raises
    :class:`~uavform.config.scenario.ScenarioError` naming the family file and level."""
    for name in definition.families if families is None else families:
        family = definition.families[name]
        for level in range(len(family.levels)):
            level_base(family, level)


def draw_task(
    family: Family, level: int, sample: int, base: SweepBase | None = None
) -> tuple[dict[str, Any], Scenario, str]:
    """Task ``sample`` of ``level`` of ``family``: its drawn ``params``, scenario and resolved
    TOML. ``base``: the level's validated sweep, when already read. Raises
    :class:`~uavform.config.scenario.ScenarioError` on a draw the sweep refuses."""
    base = base if base is not None else level_base(family, level)
    child = np.random.SeedSequence(family.seed, spawn_key=(sample,))  # = spawn(n)[sample]
    spec = draw_run(base, 0, child, index=sample)
    return spec.params, spec.scenario, spec.toml


def level_scenarios(
    family: Family, level: int, samples: int, start: int = 0
) -> list[tuple[dict[str, Any], Scenario]]:
    """Tasks ``start … samples − 1`` of ``level`` of ``family``: ``(params, scenario)`` each."""
    base = level_base(family, level)
    return [draw_task(family, level, s, base)[:2] for s in range(start, samples)]


def task_keys(
    definition: Definition, tier: str, families: Sequence[str] | None = None
) -> list[tuple[str, int, int]]:
    """``(family, level, sample)`` of every task of ``tier`` for ``families`` (``None``:
    all), family by family, level by level, sample by sample."""
    samples = definition.samples(tier)
    names = list(definition.families) if families is None else list(families)
    return [(n, lv, s) for n in names for lv in range(len(definition.families[n].levels))
            for s in range(samples)]  # fmt: skip


def plan_tasks(
    definition: Definition, tier: str, families: Sequence[str] | None = None
) -> list[Task]:
    """Every task of ``tier`` for ``families`` drawn in this process (for studies and tests;
    the suite's workers draw their own)."""
    out, bases = [], {}
    for name, level, s in task_keys(definition, tier, families):
        family = definition.families[name]
        if (name, level) not in bases:
            bases[name, level] = level_base(family, level)
        params, scenario, _ = draw_task(family, level, s, bases[name, level])
        out.append(Task(name, level, s, params, scenario))
    return out
