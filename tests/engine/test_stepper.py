"""Stepping a batch from outside: the Stepper gives the whole-run numbers, takes a command in
place of the controller's, and stops at the end."""

from __future__ import annotations

import numpy as np
import pytest

import uavform
from uavform.engine.recording import runs_from_recording


def _scenarios() -> list[uavform.Scenario]:
    return [
        uavform.load_scenario("paper", {"simulation.duration": 3.0}),
        uavform.load_scenario("open-field", {"simulation.duration": 2.0, "formation.count": 3}),
    ]


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_stepping_to_the_end_is_the_whole_run(backend: str) -> None:
    if backend == "numba":
        pytest.importorskip("numba")
    scs = _scenarios()
    stepper = uavform.make_stepper(scs, backend=backend, record=True)  # type: ignore[arg-type]
    while not stepper.done:
        stepper.step()
    stepped = runs_from_recording(stepper.recording, scs)
    whole = uavform.simulate_batch(scs, backend="numpy")
    for a, b in zip(stepped, whole, strict=True):
        np.testing.assert_allclose(a.position, b.position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.command, b.command, rtol=1e-12, atol=1e-9)
        assert a.metrics()["min_separation"] == pytest.approx(b.metrics()["min_separation"])


def test_passing_the_controllers_own_command_changes_nothing() -> None:
    scs = _scenarios()
    a = uavform.make_stepper(scs, backend="numpy")
    b = uavform.make_stepper(scs, backend="numpy")
    for _ in range(50):
        own = a.peek().sample.command
        a.step(own.copy())
        b.step()
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.v, b.v)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_a_zero_command_lets_the_uavs_coast(backend: str) -> None:
    if backend == "numba":
        pytest.importorskip("numba")
    scs = _scenarios()
    stepper = uavform.make_stepper(scs, backend=backend)  # type: ignore[arg-type]
    v0, p0 = stepper.v.copy(), stepper.p.copy()
    k = 20
    for _ in range(k):
        stepper.step(np.zeros_like(stepper.p))
    dt = stepper.params.dt[:, None, None]
    np.testing.assert_allclose(stepper.v, v0, rtol=1e-14)
    np.testing.assert_allclose(stepper.p, p0 + k * v0 * dt, rtol=1e-12)


def test_peek_is_computed_once_and_the_end_is_the_end() -> None:
    sc = uavform.load_scenario("open-field", {"simulation.duration": 0.05})
    stepper = uavform.make_stepper([sc], backend="numpy")
    assert stepper.peek() is stepper.peek()
    while not stepper.done:
        stepper.step()
    assert stepper.k == sc.steps + 1
    with pytest.raises(RuntimeError, match="ended"):
        stepper.step()


def test_no_scenarios_and_a_bad_stride_are_refused() -> None:
    with pytest.raises(ValueError, match="scenarios"):
        uavform.make_stepper([])
    with pytest.raises(ValueError, match="every"):
        uavform.make_stepper(_scenarios(), every=0, record=True)


def test_the_command_given_is_the_one_recorded_and_measured() -> None:
    sc = uavform.load_scenario("head-on", {"simulation.duration": 1.0})
    stepper = uavform.make_stepper([sc], backend="numpy", record=True)
    while not stepper.done:
        stepper.step(np.zeros_like(stepper.p))
    (run,) = stepper.runs()
    assert not run.command.any()
    assert run.metrics()["mean_control_accel"] == 0.0
    with pytest.raises(ValueError, match="shape"):
        uavform.make_stepper([sc], backend="numpy").step(np.zeros((1, 2, 3)))


def test_a_disturbed_failed_uav_gets_no_command_even_when_one_is_given() -> None:
    sc = uavform.load_scenario(
        "examples/disturbed.toml",
        {"simulation.duration": 1.0, "disturbances.failure.time": 0.0},
    )
    stepper = uavform.make_stepper([sc], record=True)
    while not stepper.done:
        stepper.step(np.ones_like(stepper.p))
    (run,) = stepper.runs()
    failed = sc.disturbances.failure.uav  # type: ignore[union-attr]
    assert not run.command[:, failed].any()
    assert (run.command[:, [i for i in range(5) if i != failed]] == 1.0).all()


@pytest.mark.parametrize("name", ["paper", "examples/disturbed.toml"])
def test_reset_starts_the_batch_again_exactly(name: str) -> None:
    sc = uavform.load_scenario(name, {"simulation.duration": 0.5})
    stepper = uavform.make_stepper([sc], record=True)
    while not stepper.done:
        stepper.step()
    (first,) = stepper.runs()
    stepper.reset()
    assert stepper.k == 0 and not stepper.done
    while not stepper.done:
        stepper.step()
    (again,) = stepper.runs()
    np.testing.assert_array_equal(first.position, again.position)
    np.testing.assert_array_equal(first.command, again.command)
    assert first.metrics() == again.metrics()


def test_without_measures_the_state_is_the_same() -> None:
    scs = _scenarios()
    a = uavform.make_stepper(scs, backend="numpy")
    b = uavform.make_stepper(scs, backend="numpy", measure=False)
    for _ in range(40):
        a.step()
        b.step()
    np.testing.assert_array_equal(a.p, b.p)
