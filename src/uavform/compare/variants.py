"""Named controller variants and their side-by-side comparison on one scenario.

Contract: :data:`VARIANTS` is the one table mapping a variant's name to the ``--set``-style
overrides it applies on top of a scenario (docs/comparison.md shows it); :func:`compare_scenario`
simulates each variant — or a user's controller, :func:`user_variant` — on the numpy path and
returns one :class:`VariantResult` each; :func:`comparison_data` turns results (and,
optionally, the sweep summaries of :mod:`uavform.compare.sweep`) into ``comparison.json``.
The Markdown table is :mod:`uavform.compare.markdown`'s, the folder
:mod:`uavform.compare.folder`'s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from uavform.config.scenario import Scenario, ScenarioError
from uavform.controllers.loader import ControllerSpec, VehicleSpec, WorldSpec, made_for
from uavform.engine.loop import simulate
from uavform.results.run import Run

__all__ = [
    "ACCEL_2G",
    "COMPARE_ENTRIES",
    "COMPARE_METRICS",
    "VARIANTS",
    "CompareFolderError",
    "Variant",
    "VariantResult",
    "compare_scenario",
    "comparison_data",
    "parse_variants",
    "resolve_variant",
    "user_variant",
    "variant_scenario",
]

#: Two standard gravities, m/s²: the ``accel-limit`` variant's bound, about what a multirotor
#: can fly.
ACCEL_2G = 2 * 9.80665


@dataclass(frozen=True)
class Variant:
    """A named variant: what it tests, the overrides (dotted key → value) it applies, the
    controller it flies (``None``: the built-in one the scenario describes) and whether it
    needs a ``[leader] route`` to differ from the paper's."""

    name: str
    summary: str
    overrides: Mapping[str, Any]
    controller: ControllerSpec | None = None
    #: Only meaningful on a route (left out of the default list elsewhere).
    needs_route: bool = False


def user_variant(spec: ControllerSpec, taken: Sequence[str] = ()) -> Variant:
    """A user's controller as one more variant, named by its ``name`` (made unique against
    ``taken`` with a numeric suffix)."""
    base = spec.display_name()
    name, i = base, 2
    while name in taken or name in VARIANTS:
        name, i = f"{base}-{i}", i + 1
    return Variant(name, f"{spec.attribute} of {spec.path} (--controller)", {}, spec)


def resolve_variant(variant: Variant | str) -> Variant:
    """A :class:`Variant` from itself or from its name in :data:`VARIANTS`."""
    return VARIANTS[variant] if isinstance(variant, str) else variant


#: Every variant of ``uavform compare``, in report order.
VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("paper", "the paper's controller (docs/model.md) as the scenario sets it", {}),
        Variant("fixed-v", "never switch: always the V", {"controller.switching": "fixed-v"}),
        Variant("single-file", "always single file", {"controller.switching": "single-file"}),
        Variant("abrupt", "no smoothing of the switch: λ_f = 1", {"formation.smoothing": 1.0}),
        Variant(
            "formation-aware",
            "flag held until every UAV has passed the flagged obstacles (+5 m, then 0.5 s)",
            {"controller.detection": "formation-aware"},
        ),
        Variant(
            "accel-limit", "‖u_i‖ clamped to 2 g = 19.61 m/s²", {"controller.accel_max": ACCEL_2G}
        ),
        Variant(
            "escape",
            "APF plus the tangential escape term, k_esc = 1",
            {"controller.escape_gain": 1.0},
        ),
        Variant(
            "cbf",
            "CBF-QP filter on the tracking command instead of APF (δ = 1 m, d_s = d_col)",
            {"controller.safety_filter": "cbf"},
        ),
        Variant(
            "leader-velocity",
            "on a route, followers track v_l (eq. 8) instead of their slot's velocity",
            {"control.follower_velocity": "leader"},
            needs_route=True,
        ),
    )
}

#: Metrics of the comparison table, in order (those a run does not report are left out).
COMPARE_METRICS: tuple[str, ...] = (
    "obstacle_contacts",
    "min_obstacle_clearance",
    "separation_violations",
    "min_separation",
    "peak_control_accel",
    "mean_control_accel",
    "max_position_error",
    "final_position_error_max",
    "recovery_time_max",
    "mode_switches",
    "chattering_switches",
    "single_file_fraction",
    "stalls",
    "speed_min",
    "speed_max",
    "cross_track_max",
    "route_time",
)

Progress = Callable[[int, int], None]

#: What a comparison folder holds; a folder with anything else is never written into.
COMPARE_ENTRIES = frozenset({"comparison.json", "comparison.md", "figures", "sweep"})


class CompareFolderError(ValueError):
    """A folder that is not a uavform comparison and may not be written to."""


def parse_variants(text: str | None) -> list[str]:
    """Variant names from ``a,b,…`` (``None``: all of :data:`VARIANTS`), in the given order.

    Raises :class:`~uavform.config.scenario.ScenarioError` naming an unknown or repeated variant.
    """
    if text is None:
        return list(VARIANTS)
    names = [n.strip() for n in text.split(",") if n.strip()]
    lines = [
        f"error: --variants: unknown variant {n!r} (known: {', '.join(VARIANTS)})"
        for n in names
        if n not in VARIANTS
    ]
    lines += [f"error: --variants: {n!r} is given twice" for n in set(names) if names.count(n) > 1]
    if not names:
        lines.append("error: --variants: must name at least one variant")
    if lines:
        raise ScenarioError(sorted(lines))
    return names


def variant_scenario(scenario: Scenario, variant: Variant | str) -> Scenario:
    """``scenario`` with the overrides of ``variant`` (or of the variant of that name)
    applied (validated; name kept). A built-in variant flies without the scenario's
    ``[controller.params]``: those are the arguments of a controller of the user's."""
    v = resolve_variant(variant)
    out = scenario.with_overrides(v.overrides)
    if v.controller is None and out.controller.params:
        options = out.controller.model_copy(update={"params": {}})
        out = out.model_copy(update={"controller": options})
    return out


def variant_problem(scenario: Scenario, variant: Variant | str) -> str | None:
    """Why ``variant`` cannot run on ``scenario`` (the first refusal of its options, such as
    the CBF filter on a world of boxes), or ``None`` when it can."""
    if resolve_variant(variant).needs_route and scenario.leader.route is None:
        return "needs a [leader] route (on a straight line it is the paper's controller)"
    try:
        variant_scenario(scenario, variant)
    except ScenarioError as exc:
        first = exc.lines[0] if exc.lines else "refused"
        return first.split(": ", 2)[-1]
    return None


@dataclass(frozen=True)
class VariantResult:
    """One variant's run on the scenario: its :class:`Run`, metrics and wall time (s), and
    the :class:`Variant` it ran."""

    name: str
    run: Run
    metrics: dict[str, Any]
    wall_time_s: float
    variant: Variant | None = None


def compare_scenario(
    scenario: Scenario,
    names: Sequence[str | Variant],
    progress: Callable[[str, int, int], None] | None = None,
    *,
    vehicle: VehicleSpec | None = None,
    world: WorldSpec | None = None,
) -> list[VariantResult]:
    """Simulate every variant in ``names`` (names of :data:`VARIANTS`, or variants such as
    :func:`user_variant`) on ``scenario`` (numpy path, every sample recorded), each with a
    new ``vehicle`` and ``world`` of the user's when given (``None``: the scenario's).

    ``progress(variant, done, total)`` is called as samples are computed.
    """
    out = []
    for entry in names:
        variant = resolve_variant(entry)
        name = variant.name
        sc = variant_scenario(scenario, variant)
        bar: Progress | None = None
        if progress is not None:

            def bar(done: int, total: int, _name: str = name) -> None:
                progress(_name, done, total)

        t0 = time.perf_counter()
        made = made_for(variant.controller, sc.controller.params)
        run = simulate(
            sc,
            progress=bar,
            backend="numpy",
            controller=made,
            vehicle=None if vehicle is None else vehicle.make(),
            world=None if world is None else world.make(),
        )
        wall = time.perf_counter() - t0
        out.append(VariantResult(name, run, run.metrics(), wall, variant))
    return out


def comparison_data(
    scenario: Scenario, results: Sequence[VariantResult], sweep: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The content of ``comparison.json``: the scenario name and one entry per variant (name,
    summary, overrides, wall time in s, metrics), plus ``sweep`` when given."""
    data: dict[str, Any] = {
        "scenario": scenario.name,
        "variants": [
            {
                "name": r.name,
                "summary": resolve_variant(r.variant or r.name).summary,
                "overrides": dict(resolve_variant(r.variant or r.name).overrides),
                "wall_time_s": r.wall_time_s,
                "metrics": r.metrics,
            }
            for r in results
        ],
    }
    if sweep is not None:
        data["sweep"] = dict(sweep)
    return data
