"""`uavform compare` driven in-process, and the variant table it runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavform import load_scenario
from uavform.cli.main import main
from uavform.compare.figures import COMPARE_FIGURES
from uavform.compare.variants import VARIANTS, parse_variants, variant_scenario
from uavform.config.scenario import ScenarioError
from uavform.sweep.store import read_runs

SHORT = ["--set", "simulation.duration=3.0"]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def test_every_variant_is_a_valid_scenario_that_differs_from_paper() -> None:
    base = load_scenario("paper")
    assert next(iter(VARIANTS)) == "paper" and not VARIANTS["paper"].overrides
    for name in VARIANTS:
        sc = variant_scenario(base, name)
        assert (sc == base) == (name == "paper"), name


def test_parse_variants() -> None:
    assert parse_variants(None) == list(VARIANTS)
    assert parse_variants(" cbf,paper ") == ["cbf", "paper"]
    with pytest.raises(ScenarioError, match="unknown variant 'bogus'"):
        parse_variants("paper,bogus")
    with pytest.raises(ScenarioError, match="given twice"):
        parse_variants("cbf,cbf")


def test_compare_writes_json_table_and_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "head-on", "--variants", "paper,escape,fixed-v", *SHORT]) == 0
    out = Path("runs/compare-head-on")
    data = json.loads((out / "comparison.json").read_text())
    assert data["scenario"] == "head-on"
    assert [v["name"] for v in data["variants"]] == ["paper", "escape", "fixed-v"]
    for v in data["variants"]:
        assert v["metrics"]["steps"] == 300 and v["overrides"] == dict(
            VARIANTS[v["name"]].overrides
        )
    table = (out / "comparison.md").read_text()
    assert "| measure | unit | paper | escape | fixed-v |" in table
    assert sorted(p.stem for p in (out / "figures").glob("*.png")) == sorted(COMPARE_FIGURES)
    assert "wrote runs/compare-head-on" in capsys.readouterr().out


def test_compare_metrics_are_those_of_a_run() -> None:
    assert main(["compare", "paper", "--variants", "accel-limit", "--no-figures", *SHORT]) == 0
    data = json.loads(Path("runs/compare-paper/comparison.json").read_text())
    bound = VARIANTS["accel-limit"].overrides["controller.accel_max"]
    assert (
        main(["run", "paper", "--no-figures", *SHORT, "--set", f"controller.accel_max={bound!r}"])
        == 0
    )
    run_metrics = json.loads(Path("runs/paper/metrics.json").read_text())
    assert run_metrics.pop("provenance")["controller"] == "limit(paper)"  # beside the measures
    assert data["variants"][0]["metrics"] == run_metrics
    assert not Path("runs/compare-paper/figures").exists()


def test_compare_over_a_sweep_reports_wilson_intervals(tmp_path: Path) -> None:
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(
        'name = "tiny"\nbase = "paper"\nsamples = 3\nseed = 1\n'
        '[set]\n"simulation.duration" = 2.0\n'
        '[obstacles]\ngenerator = "forest"\ncount = [2, 3]\nradius = [3.0, 5.0]\n'
        "region = [[40.0, -20.0], [60.0, 20.0]]\nmargin = 5.0\n"
    )
    args = ["compare", "open-field", "--variants", "paper,cbf", "--sweep", str(sweep),
            "--runs", "2", "--engine", "inline", "--out", "c"]  # fmt: skip
    assert main(args) == 0
    data = json.loads(Path("c/comparison.json").read_text())
    sw = data["sweep"]
    assert sw["runs"] == 2 and [v["name"] for v in sw["variants"]] == ["paper", "cbf"]
    for v in sw["variants"]:
        assert v["done"] == 2 and v["failed"] == 0
        s = v["success"]["all"]
        assert 0.0 <= s["wilson95"][0] <= s["rate"] <= s["wilson95"][1] <= 1.0
        assert Path("c", v["db"]).is_file()
    assert sw["variants"][0]["vs_paper"] == {"runs": 2, "better": 0, "worse": 0}
    assert (Path("c/figures/success_rates.png")).is_file()
    assert "Wilson 95 % interval" in Path("c/comparison.md").read_text()
    # the runs have open-field's parameters (SCENARIO is the base), not the file's paper
    (row, *_) = read_runs(Path("c", sw["variants"][1]["db"]))
    resolved = load_scenario(Path("r.toml")) if Path("r.toml").write_text(row["scenario"]) else None
    assert (
        resolved is not None and resolved.control.d_min == load_scenario("open-field").control.d_min
    )
    assert resolved.controller.safety_filter == "cbf" and len(resolved.obstacles) >= 2
    assert main(args) == 0  # rerun: resumes (nothing left to run) and rewrites the folder


def test_compare_refuses_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "paper", "--variants", "nope"]) == 2
    assert main(["compare", "paper", "--runs", "3"]) == 2
    Path("taken").mkdir()
    Path("taken/notes.txt").write_text("mine")
    assert main(["compare", "paper", "--out", "taken", *SHORT]) == 2
    assert Path("taken/notes.txt").read_text() == "mine"
    err = capsys.readouterr().err
    assert "unknown variant 'nope'" in err and "--runs: needs --sweep" in err
    assert "is not a uavform comparison" in err and "Traceback" not in err


def test_compare_refuses_a_folder_of_another_sweep(tmp_path: Path) -> None:
    sweep = tmp_path / "tiny.toml"
    sweep.write_text('base = "open-field"\nsamples = 3\n[set]\n"simulation.duration" = 1.0\n')
    base = ["compare", "open-field", "--variants", "paper", "--sweep", str(sweep),
            "--engine", "inline", "--no-figures", "--out", "c"]  # fmt: skip
    assert main([*base, "--runs", "2"]) == 0
    assert main([*base, "--runs", "3"]) == 2  # other runs: its database belongs to another plan


def test_a_variant_the_sweep_cannot_take_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = tmp_path / "esc.toml"
    sweep.write_text(
        'name = "esc"\nbase = "paper"\nsamples = 3\nseed = 1\n'
        '[set]\n"controller.escape_gain" = 1.0\n'
    )
    out = tmp_path / "cmp"
    args = ["compare", "paper", "--variants", "paper,cbf", "--sweep", str(sweep), "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"error: {sweep}: variant cbf: " in err and "escape_gain" in err
    assert not out.exists()


def test_variants_that_cannot_fly_a_world_are_left_out_or_refused(
    capsys: pytest.CaptureFixture[str],
) -> None:
    Path("walls.toml").write_text(
        '[simulation]\nduration = 2.0\n[[obstacles]]\nshape = "wall"\n'
        "points = [[100, 30], [300, 30]]\nthickness = 2\nbottom = 0\ntop = 50\n",
        encoding="utf-8",
    )
    assert main(["compare", "walls.toml", "--variants", "paper,cbf", "--no-figures"]) == 2
    refusal = (
        "--variants: cbf cannot run on walls: controller.safety_filter: needs every obstacle "
        "to be a sphere at rest (obstacles.0 is a wall)"
    )
    assert refusal in capsys.readouterr().err
    assert main(["compare", "walls.toml", "--no-figures"]) == 0
    assert "note: cbf left out" in capsys.readouterr().err
    data = json.loads(Path("runs/compare-walls/comparison.json").read_text())
    names = [v["name"] for v in data["variants"]]
    # cbf cannot fly walls, leader-velocity needs a route: both left out, the rest flown
    assert "cbf" not in names and names[0] == "paper" and len(names) == len(VARIANTS) - 2
    assert "leader-velocity" not in names
