"""The command line driven in-process: success paths and every kind of bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavform import dump_scenario, load_run, load_scenario
from uavform.cli.main import main
from uavform.results.run import TRAJECTORY_COLUMNS

SHORT = ["--set", "simulation.duration=2.0"]
FIGURES = (
    "trajectories_3d snapshots trajectories_xy mode position_error velocity_error "
    "min_separation speed clearance"
).split()


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def _no_traceback(err: str) -> None:
    assert "Traceback" not in err
    assert all(line.startswith(("error:", "Usage:", "Try ")) for line in err.splitlines() if line)


def test_run_default_folder_has_every_file(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "paper", *SHORT]) == 0
    out = Path("runs/paper")
    for name in ("scenario.toml", "trajectory.parquet", "metrics.json", "report.md"):
        assert (out / name).is_file(), name
    assert sorted(p.stem for p in (out / "figures").glob("*.png")) == sorted(FIGURES)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["steps"] == 200 and metrics["duration"] == 2.0
    run = load_run(out)
    assert run.to_table().column_names == list(TRAJECTORY_COLUMNS)
    assert "wrote runs/paper" in capsys.readouterr().out
    # no temporary siblings are left behind
    assert sorted(p.name for p in Path("runs").iterdir()) == ["paper"]


def test_resolved_scenario_reproduces_the_run(tmp_path: Path) -> None:
    assert main(["run", "narrow-passage", "--out", "a", "--no-figures", *SHORT]) == 0
    assert main(["run", "a/scenario.toml", "--out", "b", "--no-figures"]) == 0
    ra, rb = load_run("a"), load_run("b")
    assert (ra.position == rb.position).all() and (ra.command == rb.command).all()


def test_rerun_replaces_a_run_folder() -> None:
    assert main(["run", "open-field", "--out", "r", "--no-figures", *SHORT]) == 0
    assert (
        main(
            ["run", "open-field", "--out", "r", "--no-figures", "--set", "simulation.duration=1.0"]
        )
        == 0
    )
    assert json.loads(Path("r/metrics.json").read_text())["duration"] == 1.0


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--set", "control.kp=-1"], "control.kp"),
        (["--set", "control.kpp=1"], "control.kpp"),
        (["--set", "simulation.dt=0"], "simulation.dt"),
        (["--set", "simulation.dt=5", "--set", "simulation.duration=1"], "simulation.dt"),
        (["--set", "leader.heading=[0,0,1]"], "leader.heading"),
        (["--set", "formation.v_shape=[[0,0,0],[-5,5,0]]"], "formation.v_shape"),
        (["--set", "control.kp=abc"], "control.kp"),
        (["--set", "control.kp=inf"], "control.kp"),
        (["--set", "control.kp"], "control.kp"),
    ],
    ids=[
        "negative",
        "unknown-key",
        "zero-dt",
        "dt-over-duration",
        "vertical-heading",
        "count-mismatch",
        "wrong-type",
        "non-finite",
        "no-equals",
    ],
)
def test_bad_set_exits_2_naming_the_field(
    args: list[str], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "paper", "--out", "never", *args]) == 2
    err = capsys.readouterr().err
    assert field in err
    _no_traceback(err)
    assert not Path("never").exists()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("name = ", "not valid TOML"),
        ("[control]\nkp = -1.0\n", "control.kp: must be > 0"),
        ("[control]\nbogus = 1\n", "control.bogus: unknown key"),
        ("[leader]\nspeed_ref = 50.0\n", "leader.speed_ref"),
        ("[control]\nspeed_min = 30.0\n", "control.speed_min"),
        ("[[obstacles]]\ncenter = [0.0, 0.0, 20.0]\nradius = 5.0\n", "obstacles.0"),
        ("[[obstacles]]\ncenter = [90.0, 0.0, 20.0]\nradius = -5.0\n", "obstacles.0.radius"),
        (
            "[formation]\nv_shape = [[0,0,0],[0,0,0],[1,0,0],[2,0,0],[3,0,0]]\n",
            "formation.v_shape",
        ),
        ("[simulation]\nduration = nan\n", "simulation.duration"),
        ("[leader]\nheading = [0.0, 0.0, 0.0]\n", "leader.heading"),
    ],
    ids=[
        "not-toml",
        "negative-gain",
        "unknown-key",
        "speed-over-max",
        "speed-min-over-ref",
        "start-inside",
        "negative-radius",
        "identical-offsets",
        "nan",
        "zero-heading",
    ],
)
def test_bad_file_exits_2_with_file_and_field(
    text: str, field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    Path("bad.toml").write_text(text)
    assert main(["run", "bad.toml", "--out", "never"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bad.toml: ")
    assert field in err
    _no_traceback(err)
    assert not Path("never").exists()


def test_unknown_scenario_and_usage_errors(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "no-such-scenario"]) == 2
    assert "no such file or built-in scenario" in capsys.readouterr().err
    assert main(["run", "--bogus"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: No such option") and "--bogus" in err
    _no_traceback(err)
    assert main(["frobnicate"]) == 2
    assert not Path("runs").exists()


def test_existing_foreign_folder_is_never_replaced(capsys: pytest.CaptureFixture[str]) -> None:
    Path("mine").mkdir()
    Path("mine/thesis.tex").write_text("precious")
    assert main(["run", "open-field", "--out", "mine", *SHORT]) == 2
    err = capsys.readouterr().err
    assert "error: --out: " in err and "not a uavform run" in err
    assert Path("mine/thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in Path("mine").iterdir()) == ["thesis.tex"]
    Path("afile").write_text("x")
    assert main(["run", "open-field", "--out", "afile", *SHORT]) == 2


def test_scenarios_lists_every_builtin(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("paper", "narrow-passage", "separated-obstacles", "open-field"):
        assert name in out


def test_show_prints_resolved_toml_that_loads_back(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "paper", "--set", "control.kp=6.5"]) == 0
    text = capsys.readouterr().out
    Path("shown.toml").write_text(text)
    assert load_scenario("shown.toml") == load_scenario("paper", {"control.kp": 6.5})
    assert "[control]" in text and "kp = 6.5" in text
    assert dump_scenario(load_scenario("shown.toml")) == text


def test_report_redraws_from_saved_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "separated-obstacles", "--out", "r", "--no-figures", *SHORT]) == 0
    Path("r/report.md").unlink()
    assert main(["report", "r"]) == 0
    assert Path("r/report.md").is_file()
    assert sorted(p.stem for p in Path("r/figures").glob("*.png")) == sorted(FIGURES)
    Path("notarun").mkdir()
    assert main(["report", "notarun"]) == 2
    err = capsys.readouterr().err
    assert "not a uavform run" in err
    _no_traceback(err)


def test_help_explains_each_command(capsys: pytest.CaptureFixture[str]) -> None:
    for cmd in ("run", "scenarios", "show", "report"):
        assert main([cmd, "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--out", "--set", "--no-figures"):
        assert option in out


def test_thinned_and_metrics_only_runs() -> None:
    assert main(["run", "narrow-passage", "--out", "full", "--no-figures", *SHORT]) == 0
    assert main(["run", "narrow-passage", "--out", "thin", "--record-every", "7", *SHORT]) == 0
    assert main(["run", "narrow-passage", "--out", "none", "--metrics-only", *SHORT]) == 0
    full, thin, none = (json.loads(Path(f"{d}/metrics.json").read_text())
                        for d in ("full", "thin", "none"))  # fmt: skip
    assert full == thin == none
    assert load_run("thin").step.tolist() == [*range(0, 201, 7), 200]
    assert len(list(Path("thin/figures").glob("*.png"))) == len(FIGURES)
    assert load_run("none").position.shape[0] == 0
    assert not Path("none/figures").exists()
    assert "metrics only" in Path("none/report.md").read_text()
    assert main(["report", "none"]) == 0
    assert main(["run", "open-field", "--record-every", "0"]) == 2


@pytest.mark.parametrize(
    "args",
    [
        ["run", "open-field", "--out", "afile/sub", *SHORT],
        ["replay", "r", "--out", "afile/page.html"],
        ["animate", "r", "--out", "afile/a.gif"],
        ["compare", "open-field", "--variants", "paper", "--out", "afile/cmp"],
    ],
    ids=["run", "replay", "animate", "compare"],
)
def test_an_output_under_a_file_is_refused_before_any_work(
    args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "open-field", "--out", "r", "--no-figures", "--no-replay", *SHORT]) == 0
    capsys.readouterr()
    Path("afile").write_text("x")
    assert main(args) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "error: --out: " in err and "is not a folder" in err
    assert Path("afile").read_text() == "x"
