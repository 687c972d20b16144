"""The results database of a sweep: SQLite in WAL mode, written by the submitting process only.

Contract: one file holds one sweep. Table ``sweep`` (one row) describes it — the sweep file's
text, seed, run count, fingerprint of its run ids, creation time, uavform version, and the
``entrant`` whose runs it holds (the controller's identity,
:func:`~uavform.controllers.loader.identity_of`: a database of another one is refused); table
``runs`` holds one row per run — ``run_id`` (primary key), ``status`` (``done`` / ``failed``),
the grid point, sample and drawn parameters, every metric of
:data:`~uavform.results.metrics.METRIC_DESCRIPTIONS` in its own column (list-valued ones as JSON
text), ``error``, ``wall_time_s``, the resolved scenario TOML and the run's provenance
(:data:`~uavform.results.provenance.PROVENANCE_KEYS`: the uavform version and source revision that
computed it, the backend that ran and the controller); table ``sessions`` logs each
invocation (engine, workers, runs, rate). Each finished batch is committed in one transaction
with ``synchronous = FULL``, so a kill at any moment loses only runs not yet committed and
never leaves a half-written row.
"""

from __future__ import annotations

import json
import math
import re
import sqlite3
import sys
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from contextlib import closing, contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Self

from uavform.controllers.loader import BUILT_IN, identity_label
from uavform.disturbances.record import DISTURBANCE_METRICS
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.provenance import PROVENANCE_KEYS
from uavform.results.route_measures import ROUTE_METRICS

__all__ = [
    "LIST_METRICS",
    "METRIC_COLUMNS",
    "Outcome",
    "StoreError",
    "SweepStore",
    "WalDatabase",
    "connect_wal",
    "decoded",
    "read_only",
    "read_runs",
    "read_sweep",
    "recognise",
    "recorded_entrant",
    "utc_now",
]

#: Metric columns of ``runs``, in the order of :data:`METRIC_DESCRIPTIONS`, then those a
#: disturbed run adds (``NULL`` for a run without ``[disturbances]``) and those a run on a
#: route adds (``NULL`` without a route).
_DESCRIPTIONS = {**METRIC_DESCRIPTIONS, **DISTURBANCE_METRICS, **ROUTE_METRICS}
METRIC_COLUMNS: tuple[str, ...] = tuple(_DESCRIPTIONS)

#: Metrics whose values are lists; stored as JSON text.
LIST_METRICS = frozenset({"single_file_windows", "recovery_times"})

#: 2: the comparison metrics (stalls, recoveries, violations, chattering); 3: provenance
_SCHEMA_VERSION = 3


class StoreError(ValueError):
    """A database that is not a uavform sweep, or holds another sweep."""


@dataclass(frozen=True)
class Outcome:
    """What one run gave: ``status`` ``done`` (with ``metrics``) or ``failed`` (with
    ``error``); ``wall_time_s`` s of simulation (a batch's time shared by its members);
    ``provenance`` keyed by :data:`~uavform.results.provenance.PROVENANCE_KEYS`
    (``None``: unknown). A study of its own (the suite) also fills ``assessment`` (what it
    judged of the run, JSON-able), ``scenario`` (the resolved TOML its worker drew) and
    ``params`` (the drawn parameters); a sweep leaves them ``None``."""

    run_id: str
    status: str
    metrics: dict[str, Any] | None
    error: str | None
    wall_time_s: float
    provenance: dict[str, Any] | None = None
    assessment: dict[str, Any] | None = None
    scenario: str | None = None
    params: dict[str, Any] | None = None


def _metric_type(key: str) -> str:
    if key in LIST_METRICS:
        return "TEXT"
    return "INTEGER" if _DESCRIPTIONS[key][1] in ("count", "index") else "REAL"


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def utc_now() -> str:
    """The time now, UTC, ISO 8601 to the second (the databases' timestamps)."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def connect_wal(path: Path) -> sqlite3.Connection:
    """A connection to the SQLite file at ``path`` in WAL mode with ``synchronous = FULL``
    (a committed transaction survives a kill)."""
    conn = sqlite3.connect(path, timeout=30.0)
    conn.execute("PRAGMA journal_mode = WAL")
    conn.execute("PRAGMA synchronous = FULL")
    return conn


def read_only(path: Path) -> sqlite3.Connection:
    """A read-only connection to the SQLite file at ``path``: it writes nothing to the file
    (it neither rolls back a journal nor checkpoints a WAL into it)."""
    return sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30.0)


def decoded(path: Path, row: dict[str, Any], keys: Iterable[str]) -> dict[str, Any]:
    """``row`` with its JSON text columns ``keys`` decoded, in place; a column that is not
    JSON raises :class:`StoreError` naming the file, the row and the column."""
    for key in keys:
        text = row.get(key)
        if isinstance(text, str):
            try:
                row[key] = json.loads(text)
            except json.JSONDecodeError as exc:
                which = row.get("run_id") or row.get("task") or row.get("rowid") or "?"
                raise StoreError(
                    f"{path}: row {which}: column {key} is not valid JSON ({exc.msg} at "
                    f"character {exc.pos}); the database is damaged"
                ) from None
    return row


def recognise(
    path: Path,
    tables: Collection[str],
    what: str,
    check: Callable[[sqlite3.Connection], None] | None = None,
) -> bool:
    """Whether the file at ``path`` is new (absent, empty, or an SQLite database without a
    table): ``True``; ``False`` when it is a uavform ``what`` database (it holds every one of
    ``tables``), intact (SQLite's ``quick_check``) and accepted by ``check`` (given a
    read-only connection, it raises :class:`StoreError` to refuse). Read through a read-only
    connection, so that nothing is written to the file — its journal mode included — before
    it is recognised; anything else raises :class:`StoreError` and leaves it as it was."""
    if not path.exists():
        return True
    if not path.is_file():
        raise StoreError(f"{path}: is not a file")
    if path.stat().st_size == 0:
        return True
    try:
        with closing(read_only(path)) as conn:
            names = {r[0] for r in conn.execute("SELECT name, type FROM sqlite_master")}
            if not names:
                return True
            if not set(tables) <= names:
                raise StoreError(
                    f"{path}: is an SQLite database but not a uavform {what}'s (left as it was)"
                )
            problems = [str(r[0]) for r in conn.execute("PRAGMA quick_check")]
            if problems != ["ok"]:
                raise StoreError(
                    f"{path}: is a damaged uavform {what} database ({problems[0]}); left as it "
                    "was (restore a copy, or choose another file)"
                )
            if check is not None:
                check(conn)
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{path}: is not a uavform {what} database ({exc})") from None
    return False


def _is_sweep_db(conn: sqlite3.Connection) -> bool:
    names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    return {"sweep", "runs"} <= names


class WalDatabase:
    """An open database file written in WAL mode (use as a context manager): ``path`` and
    ``conn``; closing folds the WAL back into the main file, so it can be copied alone."""

    def __init__(self, path: str | Path, conn: sqlite3.Connection) -> None:
        self.path = Path(path)
        self.conn = conn

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Fold the WAL back into the main file and close."""
        try:
            self.conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        finally:
            self.conn.close()


class SweepStore(WalDatabase):
    """The open results database of one sweep (use as a context manager)."""

    # -- opening --------------------------------------------------------------------------------
    @classmethod
    def open(
        cls, path: str | Path, sweep: Mapping[str, Any], *, must_exist: bool = False
    ) -> SweepStore:
        """Open (or create) the database at ``path`` for the sweep described by ``sweep``
        (keys ``name``, ``file``, ``file_text``, ``seed``, ``runs``, ``fingerprint``,
        ``version`` and ``entrant``, the controller's identity; without it, the built-in
        controller). Raises :class:`StoreError` when the file holds something else: another
        sweep, or the runs of another controller (or of another version of its file)."""
        path = Path(path)
        if must_exist and not path.is_file():
            raise StoreError(f"{path}: no such database to resume")
        if path.exists() and not path.is_file():
            raise StoreError(f"{path}: is not a file")
        fresh = recognise(path, ("sweep", "runs"), "sweep", lambda c: _same_sweep(path, c, sweep))
        try:
            conn = connect_wal(path)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{path}: is not a uavform sweep database ({exc})") from None
        store = cls(path, conn)
        if fresh:
            store._create(sweep)
        else:
            store._add_columns(sweep.get("entrant", BUILT_IN))
        return store

    def _create(self, sweep: Mapping[str, Any]) -> None:
        metric_cols = ", ".join(f"{_q(k)} {_metric_type(k)}" for k in METRIC_COLUMNS)
        provenance_cols = ", ".join(f"{_q(k)} TEXT" for k in PROVENANCE_KEYS)
        statements = [
            """CREATE TABLE sweep (
                 id INTEGER PRIMARY KEY CHECK (id = 1),
                 schema INTEGER NOT NULL, name TEXT NOT NULL, file TEXT NOT NULL,
                 file_text TEXT NOT NULL, seed INTEGER NOT NULL, runs INTEGER NOT NULL,
                 fingerprint TEXT NOT NULL, created TEXT NOT NULL, version TEXT NOT NULL,
                 python TEXT NOT NULL, grid TEXT NOT NULL, entrant TEXT)""",
            f"""CREATE TABLE runs (
                 run_id TEXT PRIMARY KEY,
                 run_index INTEGER NOT NULL, grid_point INTEGER NOT NULL,
                 sample INTEGER NOT NULL, params TEXT NOT NULL,
                 status TEXT NOT NULL CHECK (status IN ('done', 'failed')),
                 {metric_cols},
                 error TEXT, wall_time_s REAL, finished TEXT NOT NULL, scenario TEXT NOT NULL,
                 {provenance_cols})""",
            "CREATE INDEX runs_by_point ON runs (grid_point, status)",
            """CREATE TABLE sessions (
                 id INTEGER PRIMARY KEY, started TEXT NOT NULL, finished TEXT,
                 engine TEXT NOT NULL, workers INTEGER, batch_size INTEGER NOT NULL,
                 backend TEXT NOT NULL, done INTEGER NOT NULL DEFAULT 0,
                 failed INTEGER NOT NULL DEFAULT 0, wall_time_s REAL, runs_per_s REAL)""",
        ]
        conn = self.conn
        conn.execute("BEGIN IMMEDIATE")  # the schema and the sweep row appear together or not
        try:
            for statement in statements:
                conn.execute(statement)
            conn.execute(
                "INSERT INTO sweep VALUES (1, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    _SCHEMA_VERSION, sweep["name"], sweep["file"], sweep["file_text"],
                    sweep["seed"], sweep["runs"], sweep["fingerprint"], utc_now(),
                    sweep["version"], sys.version.split()[0], json.dumps(sweep["grid"]),
                    json.dumps(sweep.get("entrant", BUILT_IN)),
                ),
            )  # fmt: skip
        except BaseException:
            conn.rollback()
            raise
        conn.commit()

    def _add_columns(self, entrant: Mapping[str, Any]) -> None:
        """The columns added to uavform since the database was made; the sweep's ``entrant``
        written where it was not recorded (checked to match its runs before)."""
        sweep_cols = {r[1] for r in self.conn.execute("PRAGMA table_info(sweep)")}
        with self.conn:
            if "entrant" not in sweep_cols:
                self.conn.execute("ALTER TABLE sweep ADD COLUMN entrant TEXT")
            self.conn.execute(
                "UPDATE sweep SET entrant = ? WHERE entrant IS NULL", (json.dumps(entrant),)
            )
        have = {r[1] for r in self.conn.execute("PRAGMA table_info(runs)")}
        with self.conn:  # metrics and provenance added to uavform since the database was made
            for key in METRIC_COLUMNS:
                if key not in have:
                    self.conn.execute(f"ALTER TABLE runs ADD COLUMN {_q(key)} {_metric_type(key)}")
            for key in PROVENANCE_KEYS:
                if key not in have:
                    self.conn.execute(f"ALTER TABLE runs ADD COLUMN {_q(key)} TEXT")

    # -- use ------------------------------------------------------------------------------------
    def check_entrant(self, identity: Mapping[str, Any]) -> None:
        """Raise :class:`StoreError` unless the runs here are those of ``identity``."""
        recorded = recorded_entrant(self.conn)
        if recorded is not None and not _same_code(recorded, identity):
            raise StoreError(
                f"{self.path}: holds the runs of {identity_label(recorded)}, not of "
                f"{identity_label(identity)} (open it with the controller that made it)"
            )

    def done_ids(self) -> set[str]:
        """Run ids already ``done`` (skipped on resume)."""
        return {r[0] for r in self.conn.execute("SELECT run_id FROM runs WHERE status = 'done'")}

    def counts(self) -> dict[str, int]:
        """Rows by status."""
        rows = self.conn.execute("SELECT status, count(*) FROM runs GROUP BY status")
        return {str(s): int(n) for s, n in rows}

    def record(self, outcomes: Iterable[tuple[Outcome, Mapping[str, Any]]]) -> None:
        """Write ``(outcome, run)`` pairs in one transaction; ``run`` has the keys
        ``run_index``, ``grid_point``, ``sample``, ``params``, ``scenario`` (TOML)."""
        cols = ["run_id", "run_index", "grid_point", "sample", "params", "status",
                *METRIC_COLUMNS, "error", "wall_time_s", "finished", "scenario",
                *PROVENANCE_KEYS]  # fmt: skip
        sql = (
            f"INSERT INTO runs ({', '.join(map(_q, cols))}) VALUES ({', '.join('?' * len(cols))})"
            " ON CONFLICT (run_id) DO UPDATE SET "
            + ", ".join(f"{_q(c)} = excluded.{_q(c)}" for c in cols[1:])
        )
        now = utc_now()
        rows = []
        for out, run in outcomes:
            metrics = out.metrics or {}
            provenance = out.provenance or {}
            rows.append(
                (
                    out.run_id, run["run_index"], run["grid_point"], run["sample"],
                    json.dumps(run["params"]), out.status,
                    *(_cell(k, metrics.get(k)) for k in METRIC_COLUMNS),
                    out.error, out.wall_time_s, now, run["scenario"],
                    *(provenance.get(k) for k in PROVENANCE_KEYS),
                )
            )  # fmt: skip
        with self.conn:
            self.conn.executemany(sql, rows)

    def start_session(self, engine: str, workers: int | None, batch_size: int, backend: str) -> int:
        """Log the start of an invocation; returns its id."""
        with self.conn:
            cur = self.conn.execute(
                "INSERT INTO sessions (started, engine, workers, batch_size, backend) "
                "VALUES (?, ?, ?, ?, ?)",
                (utc_now(), engine, workers, batch_size, backend),
            )
        return int(cur.lastrowid or 0)

    def finish_session(self, session: int, done: int, failed: int, wall_time_s: float) -> None:
        """Log the end of an invocation and its rate (runs per second of wall time)."""
        rate = (done + failed) / wall_time_s if wall_time_s > 0 else None
        with self.conn:
            self.conn.execute(
                "UPDATE sessions SET finished = ?, done = ?, failed = ?, wall_time_s = ?, "
                "runs_per_s = ? WHERE id = ?",
                (utc_now(), done, failed, wall_time_s, rate, session),
            )


def _same_sweep(path: Path, conn: sqlite3.Connection, sweep: Mapping[str, Any]) -> None:
    """Refuse a sweep database (open on ``conn``) that holds another sweep than ``sweep``, or
    the runs of another entrant than ``sweep["entrant"]``."""
    row = conn.execute("SELECT fingerprint, name, created FROM sweep").fetchone()
    if row is None or row[0] != sweep["fingerprint"]:
        what = f"sweep {row[1]!r} created {row[2]}" if row else "no sweep"
        raise StoreError(
            f"{path}: holds another sweep ({what}); its runs differ from this file's "
            "(choose another --db, or delete the file to start over)"
        )
    asked = sweep.get("entrant", BUILT_IN)
    recorded = recorded_entrant(conn)
    if recorded is None or _same_code(recorded, asked):
        return
    raise StoreError(
        f"{path}: holds the runs of {identity_label(recorded)}, and this command flies "
        f"{identity_label(asked)} (choose another --db, or delete the file to start over)"
    )


def _same_code(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Two identities of the same code: the same controller name and the same source (the
    file may have moved)."""
    return bool(
        a.get("controller") == b.get("controller")
        and a.get("source_sha256") == b.get("source_sha256")
        and not a.get("unverified")
    )


#: A controller name in the provenance of a run of the built-in controller (``paper``, or
#: wrapped by its options: ``limit(cbf(paper))``).
_BUILT_IN_NAME = re.compile(r"(\w+\()*paper\)*")


def recorded_entrant(conn: sqlite3.Connection) -> dict[str, Any] | None:
    """The entrant whose runs the sweep database on ``conn`` holds: its recorded identity; in
    a database made before identities were recorded, the built-in controller when every run's
    provenance names it, an ``unverified`` identity when a run names another (its source was
    never recorded), and ``None`` when no run names any."""
    cols = {r[1] for r in conn.execute("PRAGMA table_info(sweep)")}
    if "entrant" in cols:
        text = conn.execute("SELECT entrant FROM sweep").fetchone()[0]
        if text is not None:
            try:
                return dict(json.loads(text))
            except (json.JSONDecodeError, TypeError, ValueError):
                return {"controller": "?", "file": "?", "source_sha256": None, "unverified": True}
    run_cols = {r[1] for r in conn.execute("PRAGMA table_info(runs)")}
    if "controller" not in run_cols:
        return None
    names = {r[0] for r in conn.execute("SELECT DISTINCT controller FROM runs")} - {None}
    if not names:
        return None
    if all(_BUILT_IN_NAME.fullmatch(str(n)) for n in names):
        return dict(BUILT_IN)
    return {
        "controller": ", ".join(sorted(map(str, names))),
        "file": "a file not recorded",
        "source_sha256": "not recorded",
        "unverified": True,
    }


def _cell(key: str, value: Any) -> Any:
    if key in LIST_METRICS or isinstance(value, list | dict):
        return None if value is None else json.dumps(value)
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


@contextmanager
def _reader(path: str | Path) -> Iterator[sqlite3.Connection]:
    path = Path(path)
    if not path.is_file():
        raise StoreError(f"{path}: no such database")
    try:
        with closing(read_only(path)) as conn:
            if not _is_sweep_db(conn):
                raise StoreError(f"{path}: is not a uavform sweep database")
            yield conn
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{path}: is not a uavform sweep database ({exc})") from None


def read_sweep(path: str | Path) -> dict[str, Any]:
    """The ``sweep`` row of the database at ``path``, and its ``sessions`` as a list."""
    with _reader(path) as conn:
        conn.row_factory = sqlite3.Row
        row = conn.execute("SELECT * FROM sweep").fetchone()
        if row is None:
            raise StoreError(f"{path}: has no sweep row")
        out = decoded(Path(path), dict(row), ("grid",))
        out["entrant"] = recorded_entrant(conn)
        out["sessions"] = [dict(r) for r in conn.execute("SELECT * FROM sessions ORDER BY id")]
        return out


def read_runs(path: str | Path, columns: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Every row of ``runs`` in run order, JSON columns decoded (``params``, list metrics)."""
    with _reader(path) as conn:
        conn.row_factory = sqlite3.Row
        what = "*" if columns is None else ", ".join(map(_q, columns))
        rows = [dict(r) for r in conn.execute(f"SELECT {what} FROM runs ORDER BY run_index")]
    return [decoded(Path(path), row, ("params", *LIST_METRICS)) for row in rows]
