"""``sweep-report``: success rates, distributions and worst runs of a sweep database.

Contract: :func:`write_report` reads a database written by :func:`~uavform.sweep.runner.run_sweep`
(it never writes to it) and fills a folder with ``report.md``, PNG figures, the resolved
scenario of every worst and failed run under ``scenarios/`` (each reruns as a single run
folder with ``uavform run``), and the runs table as ``runs.parquet`` and ``runs.csv``.
Success rates are over ``done`` runs, with Wilson 95 % intervals, per grid point.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from uavform.figures.style import DPI
from uavform.sweep.criteria import CRITERIA, bounds_of_toml, judge, wilson
from uavform.sweep.figures import distribution_figure, success_figure
from uavform.sweep.labels import value_label
from uavform.sweep.store import read_runs, read_sweep

__all__ = ["DISTRIBUTIONS", "ReportFolderError", "SweepReport", "write_report"]

#: Metric → (title, unit, threshold key) of the distribution figures.
DISTRIBUTIONS: dict[str, tuple[str, str, str | None]] = {
    "min_separation": ("minimum inter-UAV distance", "m", "d_col"),
    "min_obstacle_clearance": ("minimum obstacle clearance", "m", "contact"),
    "mean_control_accel": ("mean control acceleration ‖u‖", "m/s²", None),
}

#: Measures summarised by quantiles in the report.
_SUMMARY = ("min_separation", "min_obstacle_clearance", "mean_control_accel",
            "peak_control_accel", "max_position_error", "single_file_fraction",
            "mode_switches")  # fmt: skip


@dataclass(frozen=True)
class SweepReport:
    """What :func:`write_report` wrote: the folder, the Markdown file and the figures."""

    folder: Path
    markdown: Path
    figures: tuple[Path, ...]
    exports: tuple[Path, ...]


def _pct(k: int, n: int) -> str:
    if n == 0:
        return "–"
    lo, hi = wilson(k, n)
    return f"{100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _point_labels(rows: list[dict[str, Any]], grid_keys: Sequence[str]) -> dict[int, str]:
    labels: dict[int, str] = {}
    for row in rows:
        g = row["grid_point"]
        if g not in labels:
            labels[g] = (
                ", ".join(value_label(k, _fmt(row["params"].get(k))) for k in grid_keys)
                or "all runs"
            )
    return labels


def _export(rows: list[dict[str, Any]], folder: Path) -> tuple[Path, ...]:
    """The runs table, params spread into one column per key, as Parquet and CSV."""
    keys = sorted({k for r in rows for k in r["params"]})
    flat = []
    for row in rows:
        out = {k: v for k, v in row.items() if not k.startswith("_") and k != "params"}
        for k in keys:
            v = row["params"].get(k)
            out[k] = json.dumps(v) if isinstance(v, list | dict) else v
        for c, ok in (row.get("_ok") or {}).items():
            out[f"ok_{c}"] = ok
        flat.append(out)
    table = pa.Table.from_pylist(flat)
    parquet, csv = folder / "runs.parquet", folder / "runs.csv"
    pq.write_table(table, parquet)
    # CSV: nested lists as JSON text, and no scenario TOML (multi-line; it is in the Parquet)
    cols = {}
    for name in table.column_names:
        if name == "scenario":
            continue
        col = table.column(name)
        if pa.types.is_list(col.type) or pa.types.is_large_list(col.type):
            col = pa.array([None if v is None else json.dumps(v) for v in col.to_pylist()])
        cols[name] = col
    pacsv.write_csv(pa.table(cols), csv)
    return parquet, csv


class ReportFolderError(ValueError):
    """An output folder that exists and is not a sweep report (it is never replaced)."""


def _is_report(folder: Path) -> bool:
    md = folder / "report.md"
    return md.is_file() and md.read_text(encoding="utf-8").startswith("# Sweep `")


def write_report(
    db: str | Path, out: str | Path, *, worst: int = 10, export: bool = True
) -> SweepReport:
    """Write the report of the sweep database ``db`` into the folder ``out``.

    The folder is written whole, to a temporary sibling first, then put in place of ``out``;
    an existing ``out`` is replaced only when it is a sweep report (else
    :class:`ReportFolderError`). ``worst`` runs are listed per ranking; ``export`` writes
    ``runs.parquet`` and ``runs.csv``.
    """
    db, final = Path(db), Path(out)
    if final.exists() and not (final.is_dir() and (_is_report(final) or not any(final.iterdir()))):
        raise ReportFolderError(f"{final}: exists and is not a sweep report; choose another --out")
    sweep = read_sweep(db)
    rows = read_runs(db)
    final.parent.mkdir(parents=True, exist_ok=True)
    out = final.with_name(f".{final.name}.tmp-{os.getpid()}")
    shutil.rmtree(out, ignore_errors=True)
    (out / "scenarios").mkdir(parents=True)
    try:
        report = _write(sweep, rows, out, worst, export)
    except BaseException:
        shutil.rmtree(out, ignore_errors=True)
        raise
    if final.exists():
        old = final.with_name(f".{final.name}.old-{os.getpid()}")
        final.rename(old)
        out.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        out.rename(final)
    return SweepReport(
        final,
        final / report.markdown.name,
        tuple(final / p.name for p in report.figures),
        tuple(final / p.name for p in report.exports),
    )


def _write(
    sweep: dict[str, Any], rows: list[dict[str, Any]], out: Path, worst: int, export: bool
) -> SweepReport:
    grid_keys = list(sweep["grid"])
    done = [r for r in rows if r["status"] == "done"]
    failed = [r for r in rows if r["status"] == "failed"]
    for row in done:
        row["_bounds"] = bounds_of_toml(row["scenario"])
        row["_ok"] = judge(row, row["_bounds"])
    labels = _point_labels(rows, grid_keys)
    points = sorted(labels)

    md: list[str] = [f"# Sweep `{sweep['name']}`", ""]
    md += _header(sweep, rows, done, failed)
    md += ["## Success rates", "",
           "Share of `done` runs meeting each criterion, with its Wilson 95 % interval "
           "in brackets. " + "; ".join(f"**{k}**: {v}" for k, v in CRITERIA.items()) + ".",
           ""]  # fmt: skip
    head = ["grid point", *(f"`{k}`" for k in grid_keys), "done", "failed", *CRITERIA]
    md += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rates: dict[str, list[tuple[float, float, float]]] = {c: [] for c in CRITERIA}
    for g in points + ([-1] if len(points) > 1 else []):
        mine = [r for r in done if g in (-1, r["grid_point"])]
        n_failed = sum(1 for r in failed if g in (-1, r["grid_point"]))
        params: dict[str, Any] = next((r["params"] for r in rows if r["grid_point"] == g), {})
        cells = ["**all**" if g == -1 else str(g),
                 *("" if g == -1 else _fmt(params.get(k)) for k in grid_keys),
                 str(len(mine)), str(n_failed)]  # fmt: skip
        for c in CRITERIA:
            k = sum(r["_ok"][c] for r in mine)
            cells.append(_pct(k, len(mine)))
            if g != -1:
                lo, hi = wilson(k, len(mine))
                rates[c].append((k / len(mine) if mine else 0.0, lo, hi))
        md.append("| " + " | ".join(cells) + " |")
    md.append("")

    figures: list[Path] = []
    if len(points) > 1:
        fig = success_figure([labels[g] for g in points], rates)
        figures.append(_save(fig, out / "success_rates.png"))
        md += ["![success rates per grid point](success_rates.png)", ""]
    md += ["## Distributions", ""]
    md += _quantiles(done)
    for key, (title, unit, threshold) in DISTRIBUTIONS.items():
        groups = {labels[g]: [float(r[key]) for r in done
                              if r["grid_point"] == g and r[key] is not None]
                  for g in points}  # fmt: skip
        if not any(groups.values()):
            md += [f"No values of `{key}` (e.g. no obstacles, or a single UAV).", ""]
            continue
        line, line_label = _threshold(threshold, done)
        fig = distribution_figure(groups, title=title, unit=unit, threshold=line,
                                  threshold_label=line_label)  # fmt: skip
        figures.append(_save(fig, out / f"{key}.png"))
        md += [f"![{title}]({key}.png)", ""]
    md += _worst(done, failed, worst, out, _controller_option(sweep.get("entrant")))
    exports: tuple[Path, ...] = ()
    if export and rows:
        exports = _export(rows, out)
        md += ["## Exports", "",
               "The runs table, one column per metric and per grid or random key, plus "
               "`ok_*` columns for the criteria: [runs.parquet](runs.parquet) (with the "
               "resolved scenario TOML of every run) and [runs.csv](runs.csv) (without it).",
               ""]  # fmt: skip
    markdown = out / "report.md"
    markdown.write_text("\n".join(md), encoding="utf-8")
    return SweepReport(out, markdown, tuple(figures), exports)


def _header(
    sweep: dict[str, Any], rows: list[Any], done: list[Any], failed: list[Any]
) -> list[str]:
    missing = sweep["runs"] - len(rows)
    lines = [
        f"Sweep file `{Path(sweep['file']).name}` (seed {sweep['seed']}), created "
        f"{sweep['created']} with uavform {sweep['version']}: **{sweep['runs']} runs**, "
        f"{len(done)} done, {len(failed)} failed"
        + (f", **{missing} not run yet** (rerun the sweep to finish it)" if missing else "")
        + ".",
        "",
        _flown_by(sweep.get("entrant")),
        "",
    ]
    sessions = [s for s in sweep["sessions"] if s["done"] or s["failed"]]
    if sessions:
        lines += ["| session | engine | workers | batch | backend | runs | runs/s |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        for s in sessions:
            rate = f"{s['runs_per_s']:.2f}" if s["runs_per_s"] else "–"
            lines.append(
                f"| {s['started']} | {s['engine']} | {_fmt(s['workers'])} | {s['batch_size']} "
                f"| {s['backend']} | {s['done'] + s['failed']} | {rate} |"
            )
        lines.append("")
    lines += ["<details><summary>sweep file</summary>", "", "```toml",
              sweep["file_text"].rstrip(), "```", "", "</details>", ""]  # fmt: skip
    return lines


def _quantiles(done: list[dict[str, Any]]) -> list[str]:
    lines = ["| measure | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|"]
    for key in _SUMMARY:
        values = np.array([float(r[key]) for r in done if r.get(key) is not None])
        values = values[np.isfinite(values)]
        if values.size:
            q = np.quantile(values, [0.0, 0.05, 0.5, 0.95, 1.0])
            lines.append(f"| `{key}` | " + " | ".join(f"{v:.4g}" for v in q) + " |")
    return [*lines, ""]


def _threshold(kind: str | None, done: list[dict[str, Any]]) -> tuple[float | None, str]:
    if kind == "contact":
        return 0.0, "contact (clearance 0)"
    if kind == "d_col":
        values = {r["_bounds"][0] for r in done}
        if len(values) == 1:
            value = values.pop()
            return value, f"d_col = {value:g} m"
    return None, ""


def _worst(
    done: list[dict[str, Any]], failed: list[dict[str, Any]], n: int, out: Path, option: str
) -> list[str]:
    lines = ["## Worst runs", "",
             "The runs that came closest to an obstacle and closest to another UAV. Each "
             "reruns as a single run folder, with figures, from this folder (the command is "
             "in the last column; the scenario files are in `scenarios/`).", ""]  # fmt: skip
    head = ("| run | grid point | sample | min clearance [m] | min separation [m] | "
            "contacts | all ok | rerun |")  # fmt: skip
    for title, key in (("Closest to an obstacle", "min_obstacle_clearance"),
                       ("Closest pair of UAVs", "min_separation")):  # fmt: skip
        ranked = sorted((r for r in done if r[key] is not None), key=lambda r: float(r[key]))
        if not ranked or n == 0:
            continue
        lines += [f"### {title} (`{key}`)", "", head, "|---|---|---|---|---|---|---|---|"]
        for r in ranked[:n]:
            lines.append(
                f"| `{r['run_id']}` | {r['grid_point']} | {r['sample']} | "
                f"{_fmt(r['min_obstacle_clearance'])} | {_fmt(r['min_separation'])} | "
                f"{r['obstacle_contacts']} | {'yes' if r['_ok']['all'] else 'no'} | "
                f"`{_write_scenario(r, out, option)}` |"
            )
        lines.append("")
    if failed:
        lines += ["## Failed runs", "", "| run | grid point | sample | error | rerun |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for r in failed:
            last = ((r["error"] or "").strip().splitlines()[-1:] or [""])[0]
            cut = last if len(last) <= _ERROR_CHARS else last[: _ERROR_CHARS - 1] + "…"
            lines.append(
                f"| `{r['run_id']}` | {r['grid_point']} | {r['sample']} | "
                f"{cut.replace('|', '/')} | `{_write_scenario(r, out, option)}` |"
            )
        lines.append("")
    return lines


#: The most characters of a failed run's error line the report shows (the database holds it
#: whole).
_ERROR_CHARS = 240


def _write_scenario(row: dict[str, Any], out: Path, option: str) -> str:
    path = out / "scenarios" / f"{row['run_id']}.toml"
    path.write_text(row["scenario"], encoding="utf-8")
    return f"uavform run scenarios/{path.name}{option} --out runs/{row['run_id']}"


def _controller_option(entrant: dict[str, Any] | None) -> str:
    """`` --controller FILE.py:NAME`` for the reruns of a user's controller's runs (the file
    as the sweep was given it), or nothing for the built-in controller."""
    if entrant is None or entrant.get("file") is None or entrant.get("unverified"):
        return ""
    return f" --controller {shlex.quote(str(entrant['file']) + ':' + str(entrant['controller']))}"


def _flown_by(entrant: dict[str, Any] | None) -> str:
    """The line of the header that names the controller of the runs."""
    if entrant is None:
        return "No controller recorded yet (no run done)."
    if entrant.get("unverified"):
        return (f"Flown by `{entrant['controller']}` (recorded before uavform kept a "
                "controller's source: add its `--controller FILE.py:NAME` to the reruns "
                "below).")  # fmt: skip
    if entrant.get("file") is None:
        return "Flown by the built-in controller (docs/model.md, with the scenario's options)."
    return (f"Flown by `{entrant['controller']}` of `{entrant['file']}` (source sha256 "
            f"`{entrant['source_sha256']}`); the reruns below fly it from that file, which "
            "must still hold that source.")  # fmt: skip


def _save(fig: Any, path: Path) -> Path:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=DPI)
    tmp.replace(path)
    return path
