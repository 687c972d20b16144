"""The Controller contract: the paper's controller through the public interface, wrappers
around any controller, the default reference, diagnostics, and what a controller observes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import uavform
from uavform.controllers import (
    CbfFilter,
    Command,
    CommandLimit,
    Controller,
    Observation,
    PaperController,
    Reference,
)
from uavform.output.folder import write_run_folder

ARRAYS = ("position", "velocity", "command", "offset", "leader_position", "mode", "centre_error")


def _same(a: uavform.Run, b: uavform.Run) -> None:
    for key in ARRAYS:
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    ma, mb = a.metrics(), b.metrics()
    ma.pop("provenance", None)
    mb.pop("provenance", None)
    assert ma == mb


@pytest.mark.parametrize("name", ["paper", "head-on", "narrow-passage"])
def test_paper_controller_passed_in_is_the_built_in_model(name: str) -> None:
    sc = uavform.load_scenario(name, {"simulation.duration": 6.0})
    _same(uavform.simulate(sc, controller=PaperController()), uavform.simulate(sc, backend="numpy"))


def test_cbf_filter_wraps_a_controller_as_the_cbf_variant_does() -> None:
    pytest.importorskip("osqp")
    sc = uavform.load_scenario(
        "head-on", {"simulation.duration": 4.0, "controller.safety_filter": "cbf"}
    )
    _same(uavform.simulate(sc, controller=CbfFilter(PaperController())), uavform.simulate(sc))


class _Straight(Controller):
    """Tracking only, with the default reference; reports a per-UAV and a per-member value."""

    name = "straight"

    def command(self, obs: Observation, ref: Reference) -> Command:
        P = self.setup.params
        desired = obs.leader_position + ref.offset
        u = P.kp[:, None, None] * (desired - obs.position) + P.kv[:, None, None] * (
            obs.leader_velocity - obs.velocity
        )
        return Command(
            accel=u,
            diagnostics={
                "speed": np.linalg.norm(obs.velocity, axis=-1),
                "exact": np.full(P.batch, float(obs.exact)),
                "along": u,
            },
        )


def test_the_default_reference_keeps_the_v_and_the_reference_speed() -> None:
    sc = uavform.load_scenario("narrow-passage", {"simulation.duration": 8.0})
    run = uavform.simulate(sc, controller=_Straight())
    assert not run.mode.any()  # no switching
    np.testing.assert_allclose(run.leader_velocity, [[sc.leader.speed_ref, 0.0, 0.0]] * len(run.t))
    assert run.position.shape == (len(run.t), 5, 3)


def test_a_command_limit_bounds_any_controller() -> None:
    sc = uavform.load_scenario("paper", {"simulation.duration": 6.0})
    run = uavform.simulate(sc, controller=CommandLimit(PaperController(), accel_max=19.6))
    assert np.linalg.norm(run.command, axis=-1).max() <= 19.6 * (1 + 1e-12)
    with pytest.raises(ValueError, match="accel_max"):
        CommandLimit(PaperController(), accel_max=0.0)


def test_diagnostics_are_recorded_and_survive_the_run_folder(tmp_path: Path) -> None:
    sc = uavform.load_scenario("paper", {"simulation.duration": 1.0})
    run = uavform.simulate(sc, controller=_Straight(), record_every=10)
    assert run.diagnostics["speed"].shape == (len(run.t), 5)
    np.testing.assert_allclose(
        run.diagnostics["speed"], np.linalg.norm(run.velocity, axis=-1), rtol=1e-15
    )
    assert run.diagnostics["exact"].shape == (len(run.t),)
    np.testing.assert_array_equal(run.diagnostics["along"], run.command)
    back = uavform.load_run(write_run_folder(run, tmp_path / "r", figures=False, replay=False))
    np.testing.assert_array_equal(back.diagnostics["speed"], run.diagnostics["speed"])
    np.testing.assert_array_equal(back.diagnostics["along"], run.diagnostics["along"])
    assert back.diagnostics["exact"].shape == (len(run.t), 5)  # read back per UAV
    assert (back.diagnostics["exact"] == 1.0).all()


def test_a_controller_sees_the_disturbed_views() -> None:
    sc = uavform.load_scenario("examples/disturbed.toml", {"simulation.duration": 2.0})
    run = uavform.simulate(sc, controller=_Straight())
    assert (run.diagnostics["exact"] == 0.0).all()
    assert run.disturbance is not None
    seen = run.disturbance.perceived_position
    assert not np.array_equal(seen, run.position)  # it flew on its noisy measures


def test_a_controller_that_is_no_controller_is_refused() -> None:
    with pytest.raises(TypeError):
        Controller()  # type: ignore[abstract]


def test_the_report_names_the_controller_that_flew() -> None:
    from uavform.results.report import render_report

    sc = uavform.load_scenario("paper", {"simulation.duration": 1.0})
    run = uavform.simulate(sc, controller=_Straight())
    assert "Controller `straight` on the numpy backend" in render_report(run, run.metrics())
