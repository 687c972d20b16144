"""``comparison.md``: a comparison's measures side by side, as Markdown.

Contract: :func:`comparison_markdown` renders the content of ``comparison.json`` (see
:func:`uavform.compare.variants.comparison_data`), with the sweep section of
:func:`uavform.compare.sweep.sweep_markdown` when there is one.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from uavform.compare.sweep import sweep_markdown
from uavform.compare.variants import COMPARE_METRICS
from uavform.results.metrics import METRIC_DESCRIPTIONS

__all__ = ["comparison_markdown"]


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
        lines += ["", *sweep_markdown(sweep)]
    return "\n".join(lines) + "\n"
