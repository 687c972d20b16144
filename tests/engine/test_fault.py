"""The finiteness guard: the first non-finite number of a member stops it where it arose, on
every backend, and the run keeps exactly what flew before it."""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import uavform
from uavform.cli.main import main
from uavform.controllers import PaperController
from uavform.controllers.contract import Command, CommandError, Observation, Reference
from uavform.controllers.loader import ControllerSpec
from uavform.results.fault import Fault, first_faults
from uavform.sweep.engines import simulate_members
from uavform.sweep.store import read_runs


class NanAt(PaperController):
    """The paper's controller, whose command turns ``value`` at sample ``k`` and after, for
    UAV ``uav`` of member ``member``."""

    name = "nan-at"

    def __init__(self, k: int, uav: int = 2, member: int = 0, value: float = math.nan) -> None:
        super().__init__()
        self.k, self.uav, self.member, self.value = k, uav, member, value

    def command(self, obs: Observation, ref: Reference) -> Command:
        cmd = super().command(obs, ref)
        if obs.k < self.k:
            return cmd
        u = np.array(cmd.accel, copy=True)
        u[self.member, self.uav, 1] = self.value
        return Command(u, cmd.diagnostics)


def _paper(duration: float = 2.0) -> uavform.Scenario:
    return uavform.load_scenario("paper", {"simulation.duration": duration})


def _unstable(sc: uavform.Scenario) -> uavform.Scenario:
    """``sc`` on the thrust-limited vehicle with an explicit drag far past its stable range
    (built past validation, which refuses it: what the guard must still catch)."""
    thrust = uavform.load_scenario("paper", {"vehicle.model": "thrust-limited"}).vehicle
    return sc.model_copy(update={"vehicle": thrust.model_copy(update={"drag_linear": 400.0})})


def _same_measures(a: dict[str, object], b: dict[str, object]) -> None:
    for key in b:
        if key not in ("duration", "fault", "provenance"):
            assert a[key] == b[key], key


def test_a_nan_command_stops_its_member_and_keeps_what_flew_bit_for_bit() -> None:
    sc = _paper()
    k = 57
    runs = uavform.simulate_batch([sc, sc], controller=NanAt(k, uav=3, member=1))
    clean = uavform.simulate(sc, backend="numpy")
    short = uavform.simulate(
        uavform.load_scenario("paper", {"simulation.duration": (k - 1) * 0.01}), backend="numpy"
    )
    assert runs[0].fault is None
    np.testing.assert_array_equal(runs[0].position, clean.position)  # the other member flies on
    _same_measures(runs[0].metrics(), clean.metrics())
    fault = runs[1].fault
    assert fault is not None and math.isnan(fault.value)
    assert (fault.source, fault.quantity, fault.sample, fault.uav) == (
        "controller",
        "command",
        k,
        3,
    )
    assert fault.time == pytest.approx(k * 0.01)
    assert runs[1].position.shape == (k, 5, 3)
    np.testing.assert_array_equal(runs[1].position, clean.position[:k])
    m = runs[1].metrics()
    assert m["steps"] == k - 1 and m["duration"] == pytest.approx((k - 1) * 0.01)
    _same_measures(m, short.metrics())  # the measures of the samples flown, exactly
    assert m["fault"]["message"].startswith("non-finite command from the controller at sample 57")
    json.dumps(m, allow_nan=False)  # metrics.json can be written


@pytest.mark.parametrize("value", [math.inf, -math.inf, 1e200])
def test_infinite_and_overflowing_commands_are_caught(value: float) -> None:
    run = uavform.simulate(_paper(0.5), controller=NanAt(10, uav=0, value=value))
    fault = run.fault
    assert fault is not None and (fault.sample, fault.uav) == (10, 0)
    assert fault.value == value  # 1e200: finite, but its square (every norm) overflows
    assert ("magnitude past the float range" in fault.text()) == math.isfinite(value)


def test_a_fault_at_the_first_sample_leaves_no_samples_and_no_measures() -> None:
    run = uavform.simulate(_paper(0.5), controller=NanAt(0))
    assert run.position.shape == (0, 5, 3)
    m = run.metrics()
    assert set(m) == {"steps", "dt", "duration", "fault"} and m["fault"]["sample"] == 0
    assert "before its first sample" in m["fault"]["message"]


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_an_unstable_vehicle_is_stopped_where_it_blows_up_alike_on_both_backends(
    backend: str,
) -> None:
    if backend == "numba":
        pytest.importorskip("numba")
    sc, bad = _paper(), _unstable(_paper())
    runs = uavform.simulate_batch([sc, bad, sc], backend=backend)  # type: ignore[arg-type]
    assert runs[0].fault is None and runs[2].fault is None
    assert runs[0].metrics()["min_separation"] == runs[2].metrics()["min_separation"]
    fault = runs[1].fault
    reference = uavform.simulate(bad, backend="numpy").fault
    assert fault is not None and fault == reference
    assert (fault.source, fault.quantity) == ("vehicle", "velocity")
    assert runs[1].position.shape[0] == fault.sample
    assert np.isfinite(runs[1].velocity).all()
    json.dumps(runs[1].metrics(), allow_nan=False)


def test_first_faults_checks_real_uavs_in_slot_order_and_allows_an_infinite_clearance() -> None:
    B, N = 2, 4
    p, v, u = np.zeros((B, N, 3)), np.zeros((B, N, 3)), np.zeros((B, N, 3))
    p_l, v_l, o = np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, N, 3))
    clear = np.full((B, N), np.inf)  # no obstacle in reach: fine
    uavs = np.array([[True, True, True, False], [True, True, True, True]])
    p[0, 3] = np.nan  # a padding slot: ignored
    u[1, 2, 0] = -np.inf
    v[1, 3, 2] = np.nan  # a later UAV: the first UAV with a bad number is reported
    dt = np.array([0.01, 0.02])

    def faults(members: np.ndarray) -> dict[int, Fault]:
        checks = ((0, p), (1, v), (2, p_l), (3, v_l), (4, o), (5, u), (6, clear))
        return first_faults(7, dt, checks, uavs, members)

    found = faults(np.array([True, True]))
    assert list(found) == [1]
    assert found[1] == Fault("controller", "command", 7, 7 * 0.02, 2, -math.inf)
    assert faults(np.array([True, False])) == {}  # a member already stopped is not checked
    clear[0, 1] = np.nan
    p_l[1, 0] = np.inf  # the leader's number counts at every UAV, and comes before the command
    found = faults(np.array([True, True]))
    assert (found[0].source, found[0].quantity, found[0].uav) == ("world", "clearance", 1)
    assert math.isnan(found[0].value)
    assert (found[1].source, found[1].quantity, found[1].uav) == ("leader", "position", None)


def test_a_sweep_records_a_stopped_run_as_failed_with_its_cause() -> None:
    spec = ControllerSpec.parse(f"{NAN_LATER}:NanLater")
    # the plug-in's command turns NaN at sample 20: the 0.1 s run ends before it
    tomls = [uavform.dump_scenario(_paper(d)) for d in (0.1, 0.3)]
    ok, failed = simulate_members(
        ["a", "b"], tomls, backend="numpy", single_thread=False, controller=spec
    )
    assert ok.status == "done" and ok.metrics is not None
    assert failed.status == "failed" and failed.metrics is None
    assert failed.error is not None
    assert "non-finite command from the controller at sample 20" in failed.error


#: A plug-in file whose controller's command turns NaN at sample 20 (UAV 1).
NAN_LATER = Path(__file__).parent.parent / "data" / "nan_later.py"


def test_run_exits_2_with_the_cause_and_writes_what_flew(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    args = ["run", "paper", "--set", "simulation.duration=1", "--out", str(out), "--no-figures",
            "--controller", f"{NAN_LATER}:NanLater"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error: paper: non-finite command from the controller at sample 20" in err
    assert "UAV 1: nan" in err and f"wrote what flew to {out}" in err
    assert f"keeps samples 0-19 (NanLater of {NAN_LATER})" in err  # whose command it was
    metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert metrics["fault"]["sample"] == 20 and metrics["steps"] == 19
    assert "**Stopped early.** Non-finite command" in (out / "report.md").read_text("utf-8")
    assert tomllib.loads((out / "scenario.toml").read_text(encoding="utf-8"))["name"] == "paper"
    assert (out / "trajectory.parquet").is_file() and (out / "replay.html").is_file()


class OneRow(PaperController):
    """The paper's controller answering one row ``(B, 1, 3)``: broadcastable, but not a
    command per UAV."""

    name = "one-row"

    def command(self, obs: Observation, ref: Reference) -> Command:
        cmd = super().command(obs, ref)
        return Command(np.asarray(cmd.accel)[:, :1, :], cmd.diagnostics)


def test_a_command_of_the_wrong_shape_is_refused_not_broadcast() -> None:
    with pytest.raises(CommandError, match=re.escape("command of shape (1, 1, 3)")):
        uavform.simulate(_paper(0.1), controller=OneRow())


_ONE_ROW = """
import numpy as np
from uavform.controllers import PaperController
from uavform.controllers.contract import Command


class OneRow(PaperController):
    name = "one-row"

    def command(self, obs, ref):
        cmd = super().command(obs, ref)
        return Command(np.asarray(cmd.accel)[:, :1, :], cmd.diagnostics)
"""


def test_run_exits_2_on_a_command_of_the_wrong_shape(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plugin = tmp_path / "one_row.py"
    plugin.write_text(_ONE_ROW, encoding="utf-8")
    args = ["run", "paper", "--set", "simulation.duration=0.1", "--out", str(tmp_path / "r"),
            "--no-figures", "--controller", f"{plugin}:OneRow"]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error: --controller: the controller 'one-row' returned a command of shape" in err
    assert "Traceback" not in err


def test_a_sweep_of_a_nan_controller_keeps_failed_rows_and_reports_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    study = tmp_path / "study.toml"
    study.write_text('base = "paper"\nsamples = 2\nseed = 1\n[set]\n'
                     '"simulation.duration" = 0.5\n', encoding="utf-8")  # fmt: skip
    db = tmp_path / "study.sqlite"
    args = ["sweep", str(study), "--db", str(db), "--engine", "inline", "--backend", "numpy",
            "--controller", f"{NAN_LATER}:NanLater"]  # fmt: skip
    assert main(args) == 0
    rows = read_runs(db)
    assert [r["status"] for r in rows] == ["failed", "failed"]
    assert all("non-finite command from the controller at sample 20" in r["error"] for r in rows)
    assert all(r["mean_control_accel"] is None for r in rows)
    report = tmp_path / "report"
    assert main(["sweep-report", str(db), "--out", str(report)]) == 0
    text = (report / "report.md").read_text(encoding="utf-8")
    assert "## Failed runs" in text and "Traceback" not in capsys.readouterr().err
    assert text.count("UAV 1: nan; the run stopped there and keeps samples 0-19 |") == 2
