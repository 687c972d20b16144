"""The suite (uavform.suite) in-process: its definition and version, the board's numbers
recomputed by hand from the stored runs, a resume that loses and repeats nothing, every
engine giving the same results, and the entrants the database accepts or refuses.

A tiny definition (tests/suite/conftest.py: traffic and clutter, two levels each, two or
three draws per level) keeps the runs to a few seconds; its runs take the compiled path as
the built-in families do.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from uavform.config.scenario import ScenarioError, dump_scenario
from uavform.suite.board import board_data, board_markdown
from uavform.suite.definition import Definition, definition_folder, load_definition
from uavform.suite.forensics import CAUSES
from uavform.suite.plan import Entrant, entrants_from, level_scenarios, plan_tasks
from uavform.suite.report import merge_results, write_board
from uavform.suite.runner import SuiteTally, run_suite
from uavform.suite.store import DB_NAME, SuiteStore, read_results, read_suite
from uavform.sweep.engines import DaskEngine, Engine, InlineEngine, LocalEngine
from uavform.sweep.store import StoreError

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile


def _wilson(k: int, n: int) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials, 95 % (written out here)."""
    p = k / n
    centre = (k + Z95**2 / 2) / (n + Z95**2)
    half = Z95 * math.sqrt(n) / (n + Z95**2) * math.sqrt(p * (1 - p) + Z95**2 / (4 * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _key(row: Mapping[str, Any]) -> str:
    return f"{row['family']}/{row['level']}/{row['sample']}"


def _json(rows: Sequence[Mapping[str, Any]]) -> dict[str, tuple[str, str]]:
    """task key → (metrics, assessment) as canonical JSON."""
    return {
        _key(r): (
            json.dumps(r["metrics"], sort_keys=True),
            json.dumps(r["assessment"], sort_keys=True),
        )
        for r in rows
    }


def _fly(
    definition: Definition,
    tier: str,
    folder: Path,
    entrants: Sequence[Entrant],
    engine: Engine,
    families: Sequence[str] | None = None,
    **kw: Any,
) -> list[SuiteTally]:
    folder.mkdir(parents=True, exist_ok=True)
    with SuiteStore.open(folder / DB_NAME, definition) as store:
        return run_suite(definition, tier, entrants, store, engine, families=families, **kw)


@pytest.fixture(scope="module")
def tiny(tiny_folder: Path) -> Definition:
    return load_definition(tiny_folder)


# -- the definition ------------------------------------------------------------------------------
def test_builtin_definition_loads() -> None:
    d = load_definition()
    assert list(d.families) == ["passage", "clutter", "urban", "traffic", "robustness", "vehicles"]
    assert re.fullmatch(r"1\+[0-9a-f]{10}", d.version)
    assert d.tiers == {"smoke": 4, "standard": 200, "full": 2000}
    assert set(d.texts) == {"suite.toml", *(f"families/{n}.toml" for n in d.families)}
    assert all(f.search is not None for f in d.families.values())
    levels = sum(len(f.levels) for f in d.families.values())
    assert d.runs("smoke") == 4 * levels
    with pytest.raises(ValueError, match="unknown tier"):
        d.samples("huge")


def test_version_follows_every_file(copy_builtin: Callable[[], Path]) -> None:
    builtin = load_definition().version
    folder = copy_builtin()
    assert load_definition(folder).version == builtin  # the text counts, not where it lies
    traffic = folder / "families" / "traffic.toml"
    text = traffic.read_text(encoding="utf-8")
    assert "\nseed = 1004\n" in text
    traffic.write_text(text.replace("\nseed = 1004\n", "\nseed = 1005\n"), encoding="utf-8")
    edited = load_definition(folder)
    assert edited.version != builtin and edited.version.startswith("1+")
    assert edited.families["traffic"].seed == 1005
    traffic.write_text(text, encoding="utf-8")
    assert load_definition(folder).version == builtin
    suite = folder / "suite.toml"
    suite.write_text(suite.read_text(encoding="utf-8") + "# a comment\n", encoding="utf-8")
    assert load_definition(folder).version not in (builtin, edited.version)


def test_tiers_are_nested() -> None:
    """The first smoke draws of a level are the first standard draws (level 0 of every family,
    and the last level of traffic)."""
    d = load_definition()
    small, large = d.samples("smoke"), d.samples("standard")
    pairs = [(f, 0) for f in d.families.values()]
    pairs.append((d.families["traffic"], len(d.families["traffic"].levels) - 1))
    for family, level in pairs:
        a = level_scenarios(family, level, small)
        b = level_scenarios(family, level, large)
        assert len(a) == small and len(b) == large
        assert [(p, dump_scenario(s)) for p, s in a] == [
            (p, dump_scenario(s)) for p, s in b[:small]
        ]
        # and the draws do differ from one another (a bank, not one run repeated)
        assert len({dump_scenario(s) for _, s in b[:small]}) == small
    # the planned tasks of the smoke tier are those of the standard tier with sample < 4
    smoke = plan_tasks(d, "smoke", ["traffic"])
    tail = level_scenarios(d.families["traffic"], 0, large, start=small)
    assert [t.key for t in smoke][:small] == [f"traffic/0/{s}" for s in range(small)]
    assert dump_scenario(tail[0][1]) not in {dump_scenario(t.scenario) for t in smoke}


def test_bad_family_files_name_the_file(copy_builtin: Callable[[], Path]) -> None:
    folder = copy_builtin()
    traffic, clutter = folder / "families" / "traffic.toml", folder / "families" / "clutter.toml"
    traffic.write_text(
        traffic.read_text(encoding="utf-8").replace(
            "\nseed = 1004\n", '\nseed = 1004\ncolour = "red"\n'
        ),
        encoding="utf-8",
    )
    text = clutter.read_text(encoding="utf-8")
    first = 'difficulty = { density = 1.11, shape = "sphere" }'
    assert first in text
    clutter.write_text(
        text.replace(first, 'difficulty = { shape = "sphere" }', 1), encoding="utf-8"
    )
    with pytest.raises(ScenarioError) as caught:
        load_definition(folder)
    lines = caught.value.lines
    assert all(line.startswith("error: ") for line in lines)
    assert any(str(traffic) in line and "colour" in line for line in lines), lines
    assert any(str(clutter) in line and "density" in line for line in lines), lines
    assert not any("passage.toml" in line for line in lines)
    # a family listed in suite.toml without its file
    traffic.unlink()
    with pytest.raises(ScenarioError, match=r"traffic\.toml: no such suite file"):
        load_definition(folder)


def test_tier_sizes_must_grow(tmp_path: Path) -> None:
    folder = Path(tmp_path / "d")
    folder.mkdir()
    src = definition_folder()
    (folder / "families").mkdir()
    text = (src / "suite.toml").read_text(encoding="utf-8").replace("smoke = 4", "smoke = 400")
    (folder / "suite.toml").write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as caught:
        load_definition(folder)
    assert any("suite.toml" in line and "tiers" in line for line in caught.value.lines)


# -- the board's numbers -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flown(tiny: Definition, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results folder of the tiny suite: ``paper`` on the standard tier (3 per level),
    ``cbf`` on the smoke tier (2 per level: it flies only the sphere level)."""
    out = tmp_path_factory.mktemp("flown")
    paper, cbf = entrants_from("paper,cbf", [])
    with InlineEngine() as engine:
        (t,) = _fly(tiny, "standard", out, [paper], engine, batch_size=2)
        assert (t.total, t.done, t.failed, t.na) == (12, 12, 0, 0)
        (t,) = _fly(tiny, "smoke", out, [cbf], engine, batch_size=2)
        assert (t.total, t.done, t.failed, t.na) == (8, 2, 0, 6)
    return out


def _by_hand(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """n, successes, rate, interval, failed, n/a and primary causes of ``rows``: a run that
    raised is flown and failed (cause ``error``); an n/a task is not flown."""
    done = [r for r in rows if r["status"] == "done"]
    raised = sum(r["status"] == "failed" for r in rows)
    k = sum(r["assessment"]["success"] is True for r in done)
    n = len(done) + raised
    low, high = _wilson(k, n) if n else (0.0, 1.0)
    primaries = Counter(r["assessment"]["primary"] for r in done if not r["assessment"]["success"])
    return {
        "n": n,
        "success": k,
        "rate": k / n if n else None,
        "low": low,
        "high": high,
        "failed": raised,
        "na": sum(r["status"] == "n/a" for r in rows),
        "causes": {**{c: primaries.get(c, 0) for c in CAUSES}, "error": raised},
        "effort": sum(r["metrics"]["mean_control_accel"] for r in done) / len(done)
        if done
        else None,
    }


def _same(cell: Mapping[str, Any], want: Mapping[str, Any]) -> None:
    for key, value in want.items():
        if isinstance(value, float):
            assert cell[key] == pytest.approx(value, rel=1e-12, abs=1e-12), key
        else:
            assert cell[key] == value, key


@pytest.mark.parametrize("tier", ["smoke", "standard"])
def test_board_numbers_are_the_runs(tiny: Definition, flown: Path, tier: str) -> None:
    rows = read_results(flown / DB_NAME)
    meta = read_suite(flown / DB_NAME)
    board = board_data(tiny, tier, rows, meta["entrants"])
    samples = tiny.samples(tier)
    mine = [r for r in rows if r["sample"] < samples]
    names = ["paper", "cbf"]
    assert [e["name"] for e in board["entrants"]] == names
    assert board["version"] == tiny.version and board["samples_per_level"] == samples

    cells = {(c["entrant"], c["family"], c["level"]): c for c in board["cells"]}
    assert len(cells) == len(board["cells"]) == 2 * 4
    for (name, family, level), cell in cells.items():
        these = [
            r for r in mine if (r["entrant"], r["family"], r["level"]) == (name, family, level)
        ]
        _same(cell, _by_hand(these))
    totals = {(t["entrant"], t["family"]): t for t in board["totals"]}
    assert set(totals) == {(e, f) for e in names for f in ("traffic", "clutter")}
    for (name, family), total in totals.items():
        _same(total, _by_hand([r for r in mine if (r["entrant"], r["family"]) == (name, family)]))
    overall = {o["entrant"]: o for o in board["overall"]}
    for name in names:
        _same(overall[name], _by_hand([r for r in mine if r["entrant"] == name]))

    # what the tiny suite gives: paper flies every task; cbf flies the spheres only
    assert overall["paper"]["n"] == 4 * samples and overall["paper"]["na"] == 0
    assert overall["cbf"]["n"] == 2 and overall["cbf"]["na"] == 6  # its smoke tier only
    if tier == "standard":  # its third draws fail (the first two of each level succeed)
        assert 0 < overall["paper"]["success"] < overall["paper"]["n"]
    assert (
        sum(overall["paper"]["causes"].values())
        == overall["paper"]["n"] - overall["paper"]["success"]
    )


def test_every_failed_run_has_its_causes(flown: Path) -> None:
    rows = read_results(flown / DB_NAME)
    failed = [r for r in rows if r["status"] == "done" and not r["success"]]
    assert failed
    for r in rows:
        if r["status"] != "done":
            continue
        a = r["assessment"]
        assert bool(r["success"]) is a["success"]
        assert r["primary"] == a["primary"]
        if a["success"]:
            assert a["causes"] == [] and a["primary"] is None
        else:
            assert a["causes"] and a["primary"] == a["causes"][0]
            assert set(a["causes"]) <= set(CAUSES) and set(a["details"]) == set(a["causes"])
            # the causes come in CAUSES's order of precedence
            assert a["causes"] == sorted(a["causes"], key=list(CAUSES).index)


# -- entrants ------------------------------------------------------------------------------------
def test_cbf_cannot_fly_walls_and_moving_obstacles(tiny: Definition, flown: Path) -> None:
    rows = read_results(flown / DB_NAME, "cbf")
    assert len(rows) == 8  # every smoke task has a row
    na = [r for r in rows if r["status"] == "n/a"]
    assert {(r["family"], r["level"]) for r in na} == {
        ("traffic", 0),
        ("traffic", 1),
        ("clutter", 1),
    }
    for r in na:
        assert "sphere at rest" in r["error"], r["error"]
        kind = "moving sphere" if r["family"] == "traffic" else "cylinder"
        assert kind in r["error"]
        assert r["success"] is None and r["assessment"] is None and r["metrics"] is None
        assert r["primary"] is None and r["scenario"] is None
    board = board_data(
        tiny, "smoke", read_results(flown / DB_NAME), read_suite(flown / DB_NAME)["entrants"]
    )
    for c in board["cells"]:
        if c["entrant"] == "cbf" and (c["family"], c["level"]) != ("clutter", 0):
            assert (c["n"], c["na"], c["rate"], c["effort"]) == (0, 2, None, None)
    text = board_markdown(board)
    table = text[text.index("## Traffic") :].split("\n\n")[2].splitlines()
    assert table[0] == "| level | paper | cbf |"
    assert all(line.endswith("| n/a |") for line in table[2:]) and len(table) == 4
    overall_line = next(line for line in text.splitlines() if line.startswith("| cbf |"))
    assert overall_line.split(" | ")[2] == "n/a"  # the traffic column


def test_an_entrant_name_keeps_its_fingerprint(
    tiny: Definition, flown: Path, tmp_path: Path
) -> None:
    other = Entrant("paper", "not the paper's", {"formation.smoothing": 1.0})
    assert other.fingerprint != entrants_from("paper", [])[0].fingerprint
    before = read_results(flown / DB_NAME)
    with SuiteStore.open(flown / DB_NAME, tiny) as store:
        with pytest.raises(StoreError, match="'paper' was flown by other code"):
            store.register(other)
        with InlineEngine() as engine, pytest.raises(StoreError):
            run_suite(tiny, "smoke", [other], store, engine)
    assert read_results(flown / DB_NAME) == before
    # nor can a folder where it was flown be merged in
    out = tmp_path / "other"
    with InlineEngine() as engine:
        _fly(tiny, "smoke", out, [other], engine, ["clutter"])
    with pytest.raises(StoreError, match="'paper' was flown by other code"):
        merge_results(flown, out)
    assert read_results(flown / DB_NAME) == before


def test_another_suite_version_is_refused(
    tiny: Definition, tiny_folder: Path, flown: Path, tmp_path: Path
) -> None:
    import shutil

    folder = Path(shutil.copytree(tiny_folder, tmp_path / "definition"))
    path = folder / "families" / "clutter.toml"
    path.write_text(
        path.read_text(encoding="utf-8").replace("seed = 1002", "seed = 7"), encoding="utf-8"
    )
    edited = load_definition(folder)
    assert edited.version != tiny.version
    with pytest.raises(
        StoreError, match=f"holds results of suite version {re.escape(tiny.version)}"
    ):
        SuiteStore.open(flown / DB_NAME, edited)
    with pytest.raises(StoreError, match="suite version"):
        write_board(flown, edited, "smoke")
    out = tmp_path / "edited"
    with InlineEngine() as engine:
        _fly(edited, "smoke", out, entrants_from("paper", []), engine, ["traffic"])
    with pytest.raises(StoreError, match="not comparable"):
        merge_results(flown, out)
    # not a suite database at all
    (tmp_path / "junk.sqlite").write_bytes(b"not sqlite at all, not even close" * 10)
    with pytest.raises(StoreError, match="not a uavform suite database"):
        SuiteStore.open(tmp_path / "junk.sqlite", tiny)


# -- resume --------------------------------------------------------------------------------------
class _Stop:
    """A progress callback that interrupts once ``after`` runs are written."""

    def __init__(self, after: int) -> None:
        self.after, self.seen = after, []

    def __call__(self, tally: SuiteTally) -> None:
        self.seen.append(tally.done)
        if tally.done >= self.after:
            raise KeyboardInterrupt


def test_interrupt_then_resume_loses_and_repeats_nothing(
    tiny: Definition, flown: Path, tmp_path: Path
) -> None:
    out = tmp_path / "resumed"
    out.mkdir()
    paper = entrants_from("paper", [])
    tasks = plan_tasks(tiny, "standard")
    stop = _Stop(after=1)
    with (
        SuiteStore.open(out / DB_NAME, tiny) as store,
        InlineEngine() as engine,
        pytest.raises(KeyboardInterrupt),
    ):
        run_suite(tiny, "standard", paper, store, engine, batch_size=2, progress=stop)
    assert stop.seen == [0, 2]  # at the start, then after the first batch
    first = {_key(r): r for r in read_results(out / DB_NAME)}
    assert len(first) == 2 and {r["status"] for r in first.values()} == {"done"}
    (s1,) = read_suite(out / DB_NAME)["sessions"]
    assert s1["done"] == 2 and s1["finished"] is not None

    time.sleep(1.1)  # a row written again would carry a later `finished` stamp
    with SuiteStore.open(out / DB_NAME, tiny) as store, InlineEngine() as engine:
        (t,) = run_suite(tiny, "standard", paper, store, engine, batch_size=2)
    assert (t.skipped, t.done, t.failed, t.finished) == (2, len(tasks) - 2, 0, len(tasks))
    rows = read_results(out / DB_NAME)
    assert sorted(_key(r) for r in rows) == sorted(t.key for t in tasks)
    after = {_key(r): r for r in rows}
    for key, row in first.items():
        assert after[key] == row, key  # finished, wall_time_s, assessment, metrics: untouched
    sessions = read_suite(out / DB_NAME)["sessions"]
    assert [s["done"] for s in sessions] == [2, len(tasks) - 2]

    # once more: nothing to do
    with SuiteStore.open(out / DB_NAME, tiny) as store, InlineEngine() as engine:
        (t,) = run_suite(tiny, "standard", paper, store, engine, batch_size=2)
    assert (t.skipped, t.done) == (len(tasks), 0)
    assert read_results(out / DB_NAME) == rows
    # and the pieces make the uninterrupted run (the `flown` folder flew these tasks whole)
    whole = read_results(flown / DB_NAME, "paper")
    assert _json(rows) == _json(whole)


# -- engines -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def inline_traffic(
    tiny: Definition, tmp_path_factory: pytest.TempPathFactory
) -> list[dict[str, Any]]:
    out = tmp_path_factory.mktemp("engine-inline")
    with InlineEngine() as engine:
        _fly(tiny, "standard", out, entrants_from("paper", []), engine, ["traffic"], batch_size=2)
    return read_results(out / DB_NAME)


def _engine_rows(tiny: Definition, out: Path, engine: Engine) -> list[dict[str, Any]]:
    with engine:
        (t,) = _fly(
            tiny, "standard", out, entrants_from("paper", []), engine, ["traffic"], batch_size=2
        )
    assert (t.done, t.failed) == (6, 0)
    return read_results(out / DB_NAME)


def _agree(rows: list[dict[str, Any]], inline: list[dict[str, Any]]) -> None:
    assert _json(rows) == _json(inline)
    for a, b in zip(rows, inline, strict=True):
        assert (a["run_id"], a["scenario"], a["params"]) == (
            b["run_id"],
            b["scenario"],
            b["params"],
        )


def test_local_processes_give_the_inline_results(
    tiny: Definition, inline_traffic: list[dict[str, Any]], tmp_path: Path
) -> None:
    _agree(_engine_rows(tiny, tmp_path, LocalEngine(2)), inline_traffic)


def test_dask_gives_the_inline_results(
    tiny: Definition, inline_traffic: list[dict[str, Any]], tmp_path: Path
) -> None:
    pytest.importorskip("distributed")
    _agree(_engine_rows(tiny, tmp_path, DaskEngine(None, 2)), inline_traffic)


def test_leader_velocity_flies_routes_only() -> None:
    """On a straight line leader-velocity is the paper's controller: `uavform compare` calls
    it not applicable there, and so does the suite (else its rows would be paper's runs)."""
    d = load_definition()
    (entrant,) = entrants_from("leader-velocity", [])
    urban = d.families["urban"]
    straight = next(i for i, lv in enumerate(urban.levels) if lv.difficulty["corners"] == 0)
    corner = next(i for i, lv in enumerate(urban.levels) if lv.difficulty["corners"] == 1)
    tasks = plan_tasks(d, "smoke", ["urban", "traffic"])
    for task in tasks:
        scenario, why = entrant.fly(task.scenario)
        if task.family == "urban" and task.level == corner:
            assert why is None and scenario is not None
            assert scenario.control.follower_velocity == "leader"
        elif task.family == "traffic" or task.level == straight:
            assert scenario is None and why is not None and "route" in why


def test_search_keeps_the_distance_flown_not_the_time() -> None:
    """A search point that slows the leader lengthens the run: duration × v_ref stays the
    level's (18 s at 25 m/s on passage), so the goal stays within reach."""
    from uavform.suite.search import candidate

    family = load_definition().families["passage"]
    for v in (12.5, 25.0, 35.0):
        sc = candidate(family, {"obstacles.width": 30.0, "leader.speed_ref": v}, 0).scenario
        assert sc.leader.speed_ref == v
        assert sc.simulation.duration * v == pytest.approx(18.0 * 25.0, rel=1e-12)


_RAISES = """
import uavform

class Broken(uavform.controllers.PaperController):
    name = "broken"

    def command(self, obs, ref):
        raise RuntimeError("this controller gives up")
"""


def test_a_controller_that_raises_fails_every_task(tiny: Definition, tmp_path: Path) -> None:
    """Runs that raise are flown and failed (cause ``error``), never left out of a rate: a
    controller raising in every run scores 0 % over every task, not "not flown"."""
    from uavform.controllers.loader import ControllerSpec

    spec = ControllerSpec("broken.py", "Broken", _RAISES)
    entrant = Entrant("broken", "raises", controller=spec)
    with InlineEngine() as engine:
        (t,) = _fly(tiny, "smoke", tmp_path, [entrant], engine)
    runs = len(tiny.families) * 2 * tiny.samples("smoke")
    assert (t.done, t.failed) == (0, runs)
    rows = read_results(tmp_path / DB_NAME)
    assert all("this controller gives up" in r["error"] for r in rows)
    meta = read_suite(tmp_path / DB_NAME)
    board = board_data(tiny, "smoke", rows, meta["entrants"])
    (overall,) = board["overall"]
    assert (overall["n"], overall["success"], overall["rate"]) == (runs, 0, 0.0)
    assert overall["causes"]["error"] == runs
    assert "0 % [0, " in board_markdown(board)
