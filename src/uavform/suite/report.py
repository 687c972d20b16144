"""Write a suite folder's board: ``leaderboard.json``, ``leaderboard.md``, ``figures/`` and
``failures/``, from its results database; and merge another folder's results into it.

Contract: :func:`write_board` reads ``DIR/results.sqlite`` only, so ``uavform suite-report
DIR`` redraws exactly what ``uavform suite`` drew; the two board files are written to a
temporary sibling and renamed, ``failures/`` is built beside and swapped in whole, the figures
are saved in place. :func:`merge_results` copies every row of another folder's database of the same
suite version into this one (an entrant of the same name must have the same fingerprint), so
that entrants flown at different times, on different machines, share one board.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Callable, Mapping
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

from uavform.controllers.loader import ControllerSpec
from uavform.suite.board import board_data, board_markdown
from uavform.suite.definition import Definition
from uavform.suite.failures import write_failures
from uavform.suite.figures import causes_figure, curve_figure
from uavform.suite.store import DB_NAME, read_results, read_suite
from uavform.sweep.store import StoreError

__all__ = ["Board", "merge_results", "write_board"]


@dataclass(frozen=True)
class Board:
    """What :func:`write_board` wrote: the two board files, the figures and the failure
    cases (``entrant/cause``)."""

    markdown: Path
    json: Path
    figures: tuple[Path, ...]
    failures: tuple[str, ...]


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_board(
    out: Path,
    definition: Definition,
    tier: str,
    controllers: Mapping[str, ControllerSpec] | None = None,
    *,
    failures: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Board:
    """Write the board of ``tier`` for the folder ``out`` (see the module docstring);
    ``controllers``: user controllers at hand by entrant name (their worst runs get a
    replay). Raises :class:`~uavform.sweep.store.StoreError` for a folder without results
    of ``definition``'s version."""
    db = out / DB_NAME
    meta = read_suite(db)
    if meta.get("version") != definition.version:
        raise StoreError(
            f"{db}: holds suite version {meta.get('version')}, not {definition.version}"
        )
    rows = read_results(db)
    board = board_data(definition, tier, rows, meta["entrants"])
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    written = []
    flown = {t["family"] for t in board["totals"] if t["n"]}
    for fam in (f for f in board["families"] if f["name"] in flown):
        path = figs / f"curve-{fam['name']}.png"
        curve_figure(board, fam["name"]).savefig(path, dpi=110)
        written.append(path)
    path = figs / "causes.png"
    causes_figure(board).savefig(path, dpi=110)
    written.append(path)
    cases = []
    if failures:
        cases = write_failures(out, rows, definition.samples(tier), meta["entrants"],
                               controllers or {}, progress)  # fmt: skip
    board["failures"] = [{k: c[k] for k in ("entrant", "cause", "task", "severity", "command")}
                         for c in cases]  # fmt: skip
    md, js = out / "leaderboard.md", out / "leaderboard.json"
    _write(js, json.dumps(board, indent=1) + "\n")
    text = board_markdown(board, [p.name for p in written])
    if cases:
        text += "\n## Worst runs\n\n" + "\n".join(
            f"- {c['entrant']}, {c['cause']}: task {c['task']}, `{c['command']}`" for c in cases
        ) + "\n"  # fmt: skip
    _write(md, text)
    return Board(md, js, tuple(written), tuple(f"{c['entrant']}/{c['cause']}" for c in cases))


def merge_results(out: Path, other: Path) -> int:
    """Copy every results row of the folder (or database) ``other`` into ``out``'s database,
    with its entrants: tasks new here, and tasks done there that raised here (a row done here
    is kept); returns the rows copied. Raises
    :class:`~uavform.sweep.store.StoreError` when the versions differ or an entrant of one
    name has two fingerprints."""
    source = other / DB_NAME if other.is_dir() else other
    mine, theirs = read_suite(out / DB_NAME), read_suite(source)
    if mine.get("version") != theirs.get("version"):
        raise StoreError(
            f"{source}: holds suite version {theirs.get('version')}, {out / DB_NAME} "
            f"{mine.get('version')}: results of two versions are not comparable"
        )
    known = {e["name"]: e["fingerprint"] for e in mine["entrants"]}
    for e in theirs["entrants"]:
        if e["name"] in known and known[e["name"]] != e["fingerprint"]:
            raise StoreError(f"{source}: entrant {e['name']!r} was flown by other code here")
    with closing(sqlite3.connect(out / DB_NAME, timeout=30.0)) as conn, conn:
        conn.execute("ATTACH DATABASE ? AS other", (str(source),))
        conn.execute("INSERT OR IGNORE INTO entrants SELECT * FROM other.entrants")
        before = conn.total_changes
        conn.execute("INSERT OR IGNORE INTO runs SELECT * FROM other.runs")
        # a task done there and not here (it raised here) takes the done row; a done row
        # here is never replaced
        conn.execute(
            "INSERT OR REPLACE INTO runs SELECT o.* FROM other.runs AS o JOIN runs AS r "
            "USING (entrant, family, level, sample) WHERE r.status != 'done' AND o.status = 'done'"
        )
        copied = conn.total_changes - before
    return copied
