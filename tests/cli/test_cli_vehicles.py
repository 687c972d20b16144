"""`uavform run` with the airframe vehicles: a run folder with the attitude, and clear refusals."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from uavform import load_run
from uavform.cli.main import main
from uavform.results.vehicle_measures import VEHICLE_METRICS


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize("model", ["thrust-limited", "multirotor"])
def test_run_writes_the_attitude_and_its_measures(model: str, capsys) -> None:
    if model == "multirotor":
        pytest.importorskip("rotorpy")
    args = ["run", "paper", "--out", "r", "--no-figures", "--set", f"vehicle.model={model}",
            "--set", "simulation.duration=0.6"]  # fmt: skip
    assert main(args) == 0
    metrics = json.loads(Path("r/metrics.json").read_text())
    assert set(VEHICLE_METRICS) <= set(metrics)
    run = load_run("r")
    assert run.attitude is not None and run.thrust is not None
    assert run.attitude.shape == (61, 5, 3)
    assert "Largest tilt" in capsys.readouterr().out
    assert 'model = "' + model + '"' in Path("r/scenario.toml").read_text()


def test_point_mass_runs_keep_their_columns_and_measures() -> None:
    assert main(["run", "paper", "--out", "r", "--no-figures", "--set",
                 "simulation.duration=0.5"]) == 0  # fmt: skip
    assert not set(VEHICLE_METRICS) & set(json.loads(Path("r/metrics.json").read_text()))
    assert load_run("r").attitude is None
    assert "[vehicle]" not in Path("r/scenario.toml").read_text()


def test_multirotor_without_rotorpy_says_what_to_install(monkeypatch, capsys) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rotorpy" else real(name, *a))  # fmt: skip
    assert main(["run", "paper", "--set", "vehicle.model=multirotor"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'uavform[multirotor]'" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("setting", "words"),
    [("vehicle.rate=150", "whole multiple"), ("vehicle.params=nowhere.toml", "cannot read"),
     ("vehicle.model=jet", "vehicle.model"), ("vehicle.tilt_max=95", "vehicle.tilt_max")],
)  # fmt: skip
def test_bad_vehicle_settings_are_refused(setting: str, words: str, capsys) -> None:
    extra = ["--set", "vehicle.model=multirotor"] if "rate" in setting else []
    if extra:
        pytest.importorskip("rotorpy")
    assert main(["run", "paper", *extra, "--set", setting]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
