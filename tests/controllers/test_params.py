"""A controller of one's own with parameters: ``[controller.params]`` (and ``--set``, and a
sweep's grid) reach its constructor, checked against its signature at the boundary; the
built-in controller takes none."""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import pytest

from uavform.cli.main import main
from uavform.controllers.loader import ControllerLoadError, ControllerSpec, by_params
from uavform.sweep.store import read_runs

PLUGIN = '''
import numpy as np
import uavform
from uavform.controllers import Command


class Push(uavform.Controller):
    """Every UAV commanded the same acceleration (accel, 0, 0), m/s²."""

    name = "push"

    def __init__(self, accel: float = 1.0, label: str = "x", steps: int = 0, loud: bool = False):
        self.accel = accel

    def command(self, obs, ref):
        u = np.zeros_like(obs.position)
        u[..., 0] = self.accel
        return Command(accel=u)


class NeedsGain(Push):
    def __init__(self, gain: float):
        super().__init__(gain)


class Open(Push):
    def __init__(self, **kwargs):
        super().__init__(kwargs.get("accel", 1.0))
'''

STUDY = """
    base = "paper"
    samples = 2
    seed = 3
    [set]
    "simulation.duration" = 0.5
    [grid]
    "controller.params.accel" = [1.5, 4.0]
"""

SHORT = ["--set", "simulation.duration=0.5", "--no-figures", "--no-replay"]


@pytest.fixture()
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    Path("push.py").write_text(PLUGIN, encoding="utf-8")
    Path("study.toml").write_text(textwrap.dedent(STUDY), encoding="utf-8")
    return tmp_path


def test_the_signature_decides_what_is_taken(here: Path) -> None:
    push = ControllerSpec.parse("push.py:Push")
    push.check_params({"accel": 2, "label": "y", "steps": 3, "loud": True})  # an int for a float
    cases = {
        "acel": "takes no parameter 'acel' (it takes: accel, label, steps, loud)",
        "accel": "takes accel: float (got str '2')",
        "steps": "takes steps: int (got float 1.5)",
        "loud": "takes loud: bool (got int 1)",
    }
    values = {"acel": 2.0, "accel": "2", "steps": 1.5, "loud": 1}
    for key, message in cases.items():
        with pytest.raises(ControllerLoadError, match=re.escape(message)):
            push.check_params({key: values[key]})
    needs = ControllerSpec.parse("push.py:NeedsGain")  # parsed: made once its value is known
    with pytest.raises(ControllerLoadError, match="needs gain"):
        needs.make()
    assert needs.make({"gain": 3.0}).accel == 3.0  # type: ignore[attr-defined]
    ControllerSpec.parse("push.py:Open").check_params({"anything": 1})  # **kwargs takes all
    assert by_params([{"a": 1}, {}, {"a": 1}]) == [({"a": 1}, [0, 2]), ({}, [1])]


def test_run_passes_the_parameters_and_refuses_bad_ones(
    here: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["run", "paper", "--controller", "push.py:Push", *SHORT]
    assert main([*args, "--set", "controller.params.accel=2.5", "--out", "a"]) == 0
    metrics = json.loads(Path("a/metrics.json").read_text(encoding="utf-8"))
    assert metrics["mean_control_accel"] == pytest.approx(2.5, rel=1e-12)
    assert "[controller.params]" in Path("a/scenario.toml").read_text(encoding="utf-8")
    # the resolved scenario flies again with the same parameter
    assert main(["run", "a/scenario.toml", "--controller", "push.py:Push", *SHORT[2:],
                 "--out", "b"]) == 0  # fmt: skip
    again = json.loads(Path("b/metrics.json").read_text(encoding="utf-8"))
    assert again["mean_control_accel"] == metrics["mean_control_accel"]
    capsys.readouterr()
    assert main([*args, "--set", "controller.params.acel=2", "--out", "c"]) == 2
    assert "takes no parameter 'acel'" in capsys.readouterr().err
    assert main(["run", "paper", *SHORT, "--set", "controller.params.accel=2", "--out", "d"]) == 2
    assert "the built-in controller takes no parameters" in capsys.readouterr().err
    assert not Path("c").exists() and not Path("d").exists()  # refused before anything flew


def test_a_sweep_grids_a_parameter_in_one_batch(
    here: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["sweep", "study.toml", "--engine", "inline", "--backend", "numpy"]
    assert main([*args, "--controller", "push.py:Push"]) == 0  # one batch, two parameter groups
    rows = read_runs("study.Push.sqlite")
    got = [(r["params"]["controller.params.accel"], r["mean_control_accel"]) for r in rows]
    assert [a for a, _ in got] == [1.5, 1.5, 4.0, 4.0]
    assert all(m == pytest.approx(a, rel=1e-12) for a, m in got)
    capsys.readouterr()
    assert main(args) == 2  # the built-in controller: refused, and no database made
    assert "study.toml: controller.params: accel: set, but the built-in" in capsys.readouterr().err
    assert not Path("study.sqlite").exists()
    Path("typo.toml").write_text(
        textwrap.dedent(STUDY).replace("params.accel", "params.acel"), encoding="utf-8"
    )
    assert main(["sweep", "typo.toml", "--engine", "inline", "--controller", "push.py:Push"]) == 2
    assert "typo.toml: controller.params.acel: Push of push.py takes no" in capsys.readouterr().err


def test_compare_gives_the_parameters_to_the_users_controller_only(here: Path) -> None:
    args = ["compare", "paper", "--variants", "paper", "--controller", "push.py:Push",
            "--set", "controller.params.accel=3", "--set", "simulation.duration=0.5",
            "--no-figures", "--out", "cmp"]  # fmt: skip
    assert main(args) == 0
    table = json.loads(Path("cmp/comparison.json").read_text(encoding="utf-8"))
    by_name = {v["name"]: v["metrics"] for v in table["variants"]}
    assert by_name["push"]["mean_control_accel"] == pytest.approx(3.0, rel=1e-12)
    assert by_name["paper"]["mean_control_accel"] != pytest.approx(3.0, rel=1e-3)
