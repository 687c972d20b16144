"""Named controller variants and their side-by-side comparison on one scenario.

Contract: :data:`VARIANTS` is the one table mapping a variant's name to the ``--set``-style
overrides it applies on top of a scenario (docs/comparison.md shows it); :func:`compare_scenario`
simulates each variant on the numpy path and returns one :class:`VariantResult` each;
:func:`comparison_data` and :func:`comparison_markdown` turn results (and, optionally, the
sweep summaries of :mod:`uavform.compare.sweep`) into ``comparison.json`` and the Markdown
table; :func:`write_compare_folder` writes the folder (``comparison.json``, ``comparison.md``,
``figures/``).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavform.config.scenario import Scenario, ScenarioError
from uavform.engine.loop import simulate
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.run import Run

__all__ = [
    "ACCEL_2G",
    "COMPARE_ENTRIES",
    "COMPARE_METRICS",
    "VARIANTS",
    "CompareFolderError",
    "Variant",
    "VariantResult",
    "check_compare_folder",
    "compare_scenario",
    "comparison_data",
    "comparison_markdown",
    "parse_variants",
    "variant_scenario",
    "write_compare_folder",
]

#: Two standard gravities, m/s²: the ``accel-limit`` variant's bound, about what a multirotor
#: can fly.
ACCEL_2G = 2 * 9.80665


@dataclass(frozen=True)
class Variant:
    """A named variant: what it tests and the overrides (dotted key → value) it applies."""

    name: str
    summary: str
    overrides: Mapping[str, Any]


#: Every variant of ``uavform compare``, in report order.
VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("paper", "the paper's controller (SPEC §1) as the scenario sets it", {}),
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


def variant_scenario(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` with the overrides of variant ``name`` applied (validated; name kept)."""
    return scenario.with_overrides(VARIANTS[name].overrides)


@dataclass(frozen=True)
class VariantResult:
    """One variant's run on the scenario: its :class:`Run`, metrics and wall time (s)."""

    name: str
    run: Run
    metrics: dict[str, Any]
    wall_time_s: float


def compare_scenario(
    scenario: Scenario,
    names: Sequence[str],
    progress: Callable[[str, int, int], None] | None = None,
) -> list[VariantResult]:
    """Simulate every variant in ``names`` on ``scenario`` (numpy path, every sample recorded).

    ``progress(variant, done, total)`` is called as samples are computed.
    """
    out = []
    for name in names:
        sc = variant_scenario(scenario, name)
        bar: Progress | None = None
        if progress is not None:

            def bar(done: int, total: int, _name: str = name) -> None:
                progress(_name, done, total)

        t0 = time.perf_counter()
        run = simulate(sc, bar, backend="numpy")
        wall = time.perf_counter() - t0
        out.append(VariantResult(name, run, run.metrics(), wall))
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
                "summary": VARIANTS[r.name].summary,
                "overrides": dict(VARIANTS[r.name].overrides),
                "wall_time_s": r.wall_time_s,
                "metrics": r.metrics,
            }
            for r in results
        ],
    }
    if sweep is not None:
        data["sweep"] = dict(sweep)
    return data


def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) >= 1000 or 0 < abs(value) < 0.01 else f"{value:.2f}"
    if isinstance(value, list):
        return "; ".join(f"[{a:.2f}, {b:.2f}]" for a, b in value) or "none"
    return str(value)


def _recoveries(times: list[float | None] | None) -> str:
    if not times:
        return "none"
    return "; ".join("–" if t is None else f"{t:.2f}" for t in times)


def comparison_markdown(data: Mapping[str, Any]) -> str:
    """``comparison.md``: the variants and their overrides, the metrics side by side (one
    column per variant) and, for a sweep, success rates with Wilson 95 % intervals."""
    variants = data["variants"]
    names = [v["name"] for v in variants]
    lines = [f"# Controller variants on `{data['scenario']}`", ""]
    lines += ["| variant | what it is | overrides | wall time (s) |", "|---|---|---|---:|"]
    for v in variants:
        sets = ", ".join(f"`{k}={json.dumps(val)}`" for k, val in v["overrides"].items())
        lines.append(f"| {v['name']} | {v['summary']} | {sets or '–'} | {v['wall_time_s']:.2f} |")
    lines += ["", "| measure | unit | " + " | ".join(names) + " |"]
    lines.append("|---|---|" + "---:|" * len(names))
    for key in COMPARE_METRICS:
        if not any(key in v["metrics"] for v in variants):
            continue
        label, unit = METRIC_DESCRIPTIONS.get(key, (key, ""))
        cells = " | ".join(_cell(v["metrics"].get(key)) for v in variants)
        lines.append(f"| {label} | {unit} | {cells} |")
    windows = " | ".join(_cell(v["metrics"].get("single_file_windows")) for v in variants)
    lines.append(f"| Single-file windows | s | {windows} |")
    if any("recovery_times" in v["metrics"] for v in variants):
        rec = " | ".join(_recoveries(v["metrics"].get("recovery_times")) for v in variants)
        lines.append(f"| Recovery after each window (–: not recovered) | s | {rec} |")
    sweep = data.get("sweep")
    if sweep is not None:
        from uavform.compare.sweep import sweep_markdown

        lines += ["", *sweep_markdown(sweep)]
    return "\n".join(lines) + "\n"


def check_compare_folder(path: Path) -> None:
    """Raise :class:`CompareFolderError` unless a comparison may be written at ``path``: a
    path that does not exist, or a folder holding nothing but :data:`COMPARE_ENTRIES` (an
    earlier or interrupted comparison)."""
    if path.exists() and not path.is_dir():
        raise CompareFolderError(f"{path}: exists and is not a folder")
    if path.is_dir() and not {p.name for p in path.iterdir()} <= COMPARE_ENTRIES:
        raise CompareFolderError(
            f"{path}: exists and is not a uavform comparison; refusing to write into it "
            "(choose --out)"
        )


def write_compare_folder(
    folder: Path,
    data: Mapping[str, Any],
    results: Sequence[VariantResult],
    *,
    figures: bool = True,
    sweep_figure: Callable[[Path], None] | None = None,
) -> Path:
    """Write ``comparison.json``, ``comparison.md`` and ``figures/`` into ``folder``.

    The three are written into a temporary folder first and moved into place together, so an
    earlier comparison is replaced only once the new one is complete; other files in
    ``folder`` (a sweep's databases) are kept. ``sweep_figure(figures_dir)`` draws the sweep's
    figure. Returns ``folder``.
    """
    check_compare_folder(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".compare-", dir=folder))
    try:
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        (tmp / "comparison.json").write_text(text, encoding="utf-8")
        (tmp / "comparison.md").write_text(comparison_markdown(data), encoding="utf-8")
        if figures:
            from uavform.compare.figures import save_compare_figures

            (tmp / "figures").mkdir()
            save_compare_figures(results, tmp / "figures")
            if sweep_figure is not None:
                sweep_figure(tmp / "figures")
            old = folder / "figures"
            if old.exists():
                shutil.rmtree(old)
            os.replace(tmp / "figures", old)
        for name in ("comparison.md", "comparison.json"):  # the marker file last
            os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
