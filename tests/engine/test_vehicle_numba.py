"""The compiled backend flying the thrust-limited vehicle against the numpy reference: one
step of the compiled vehicle against :class:`~uavform.vehicles.thrust_limited.ThrustLimited`
at random states (saturated, zero and lagged thrust), whole runs and the stepper on random
batches that mix point-mass and thrust-limited members (airframes, explicit limits and lags, a
route, obstacles of other shapes; every recorded array, attitude and thrust included, and every
measure), the limits held on the compiled run, repeatability, and the gate that keeps the
multirotor on numpy."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

pytest.importorskip("numba")

from compiled_checks import (
    RUN_ARRAYS,
    assert_batch_matches_numpy,
    assert_run_close,
    assert_summary_close,
)

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario, load_scenario
from uavform.engine import loop as engine
from uavform.engine.loop import make_stepper, simulate_batch
from uavform.engine.numba import step as step_numba
from uavform.model.airframe import GRAVITY
from uavform.vehicles.point_mass import PointMass
from uavform.vehicles.thrust_limited import ThrustLimited, ThrustStep

AIRFRAMES = ("crazyflie", "px4-quadx", "hummingbird")


def _vehicle(rng: np.random.Generator, explicit: bool) -> dict[str, Any]:
    """The ``[vehicle]`` overrides of a thrust-limited member on a random airframe; with
    ``explicit``, a random half of its numbers given (tight limits, no lag or a long one)."""
    over: dict[str, Any] = {"vehicle.model": "thrust-limited",
                            "vehicle.params": str(rng.choice(AIRFRAMES))}  # fmt: skip
    if not explicit:
        return over
    choices = {
        "vehicle.thrust_max": float(rng.uniform(10.5, 25.0)),
        "vehicle.tilt_max": float(rng.uniform(8.0, 45.0)),
        "vehicle.tau_thrust": float(rng.choice([0.0, rng.uniform(0.01, 0.3)])),
        "vehicle.tau_attitude": float(rng.choice([0.0, rng.uniform(0.01, 0.3)])),
        "vehicle.drag_linear": float(rng.uniform(0.0, 0.5)),
        "vehicle.drag_quadratic": float(rng.uniform(0.0, 0.02)),
        "vehicle.accel_limit": float(rng.uniform(2.0, 15.0)),
    }
    keys = [k for k in choices if rng.random() < 0.5] or ["vehicle.tilt_max"]
    return over | {k: choices[k] for k in keys}


def _mixed_batch(seed: int) -> list[Scenario]:
    """Six members, 4–6 s each: the paper's point mass; the paper on a thrust-limited
    airframe with its own numbers and one with some given, at another heading; a route among
    box buildings (``urban-corner``) and the pole forest (cylinders), thrust-limited; and a
    point mass among walls."""
    rng = np.random.default_rng(seed)

    def duration() -> dict[str, Any]:
        return {"simulation.duration": float(rng.choice([4.0, 5.0, 6.0]))}

    heading = rng.normal(0.0, 1.0, 2)
    heading = [*(heading / np.linalg.norm(heading)).tolist(), 0.0]
    return [
        load_scenario("paper").with_overrides(duration()),
        load_scenario("paper").with_overrides(duration() | _vehicle(rng, False)),
        load_scenario("paper").with_overrides(
            duration() | _vehicle(rng, True) | {"leader.heading": heading, "obstacles": []}
        ),
        load_scenario("urban-corner").with_overrides(duration() | _vehicle(rng, True)),
        load_scenario("pole-forest").with_overrides(duration() | _vehicle(rng, True)),
        load_scenario("walled-corridor").with_overrides(duration()),
    ]


# -- one step of the vehicle -------------------------------------------------------------------
def _random_state(rng: np.random.Generator, P: BatchParams) -> tuple[np.ndarray, ...]:
    """``p``, ``v``, ``u`` and ``f(k−1)`` ``(B, N, 3)``: speeds inside and outside the
    bounds, commands from gentle to far past every limit (falling too), thrust states near
    hover, sideways and zero; UAV 0 of member 0 at rest under no command (``w = 0``)."""
    B, N = P.batch, P.count
    p = rng.normal(0.0, 50.0, (B, N, 3))
    v = rng.normal(0.0, 1.0, (B, N, 3)) * rng.choice([1.0, 10.0, 40.0], (B, N, 1))
    u = rng.normal(0.0, 1.0, (B, N, 3)) * rng.choice([0.5, 5.0, 200.0], (B, N, 1))
    u[..., 2] -= rng.choice([0.0, 30.0], (B, N))
    force = np.array([0.0, 0.0, GRAVITY]) + rng.normal(0.0, 4.0, (B, N, 3))
    force[rng.random((B, N)) < 0.1] = 0.0
    v[0, 0], u[0, 0] = 0.0, 0.0
    return p, v, u, force


@pytest.mark.parametrize("seed", range(3))
def test_one_compiled_step_is_the_numpy_vehicles(seed: int) -> None:
    """:func:`~uavform.engine.numba.step.advance_state` from random states: each
    thrust-limited member's position, velocity and thrust state are
    :class:`ThrustLimited`'s, each point mass's :class:`PointMass`'s; the trim and the
    attitude are :meth:`ThrustLimited.begin`'s and :meth:`ThrustLimited.attitude`'s."""
    rng = np.random.default_rng(seed)
    P = BatchParams.from_scenarios(_mixed_batch(seed))
    assert P.vehicles is not None
    tl, pm = P.vehicles.thrust_limited, ~P.vehicles.thrust_limited
    numpy_tl, numpy_pm = ThrustLimited(), PointMass()
    numpy_tl.reset(P)
    numpy_pm.reset(P)
    for _ in range(5):
        p, v, u, force = _random_state(rng, P)
        numpy_tl.begin(p, v)
        assert_run_close(step_numba.trim(P, v)[tl], numpy_tl.force[tl], "trim")
        numpy_tl.force = force
        want, point = numpy_tl.step(p, v, u, None, P.dt), numpy_pm.step(p, v, u, None, P.dt)
        out = step_numba.advance_state(P, p, v, P.start, u, np.zeros((P.batch, 3)), None, force)
        for name, got, a, b in (("position", out.p, want.position, point.position),
                                ("velocity", out.v, want.velocity, point.velocity)):  # fmt: skip
            assert_run_close(got[tl], a[tl], name)
            np.testing.assert_array_equal(got[pm], b[pm], err_msg=name)
        assert isinstance(want, ThrustStep)
        assert_run_close(out.force[tl], want.force[tl], "force")
        numpy_tl.commit(want)
        att, ref = step_numba.attitude(P, out.force), numpy_tl.attitude()
        assert att is not None
        assert_run_close(att[0][tl], ref.angles[tl], "angles")
        assert_run_close(att[1][tl], ref.thrust[tl], "thrust")
        assert np.isnan(att[0][pm]).all() and np.isnan(att[1][pm]).all()


# -- whole runs and the stepper ----------------------------------------------------------------
@pytest.mark.parametrize("seed", range(2))
def test_mixed_vehicle_batches_run_compiled_and_match_numpy(seed: int) -> None:
    """The whole compiled run of a batch mixing point masses and thrust-limited airframes
    equals the reference's: every recorded array (attitude and thrust too, ``NaN`` for the
    point masses) within 1e-12 of its scale, and every measure."""
    scenarios = _mixed_batch(seed)
    assert engine.compiled_batch("numba", BatchParams.from_scenarios(scenarios), False)
    a, b = assert_batch_matches_numpy(scenarios)
    assert a[0].provenance["backend"] == "numba" and b[0].provenance["backend"] == "numpy"
    assert a[0].attitude is None and a[1].attitude is not None and a[1].thrust is not None
    assert np.isfinite(a[1].attitude).all() and np.isfinite(a[3].thrust).all()


def test_the_stepper_flies_the_thrust_limited_model_compiled() -> None:
    """``make_stepper(..., backend="numba")`` steps a mixed batch on the compiled model,
    part of the way under commands of its own (clipped, so that a step differs from the
    controller's): the runs equal the numpy stepper's, arrays and measures."""
    scenarios = _mixed_batch(5)
    runs = {}
    for backend in ("numba", "numpy"):
        stepper = make_stepper(scenarios, backend=backend, record=True)  # type: ignore[arg-type]
        assert stepper.model.backend == backend
        while not stepper.done:
            m = stepper.peek()
            own = stepper.k % 3 == 0
            stepper.step(np.clip(m.sample.command, -4.0, 4.0) if own else None)
        runs[backend] = stepper.runs()
    for ra, rb in zip(runs["numba"], runs["numpy"], strict=True):
        for name in RUN_ARRAYS:
            assert_run_close(getattr(ra, name), getattr(rb, name), name)
        assert_summary_close(ra.summary, rb.summary)


def test_compiled_runs_hold_the_limits_and_repeat_exactly() -> None:
    """The compiled run never exceeds a member's ``thrust_max`` nor its ``tilt_max`` (to
    rounding; some members reach them), and a second run gives every array bit for bit."""
    scenarios = _mixed_batch(11)
    first = simulate_batch(scenarios, backend="numba")
    again = simulate_batch(scenarios, backend="numba")
    reached = 0
    for sc, run, rerun in zip(scenarios, first, again, strict=True):
        for name in RUN_ARRAYS:
            x, y = getattr(run, name), getattr(rerun, name)
            assert (x is None) == (y is None), name
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=name)
        if sc.vehicle.point_mass:
            continue
        assert run.attitude is not None and run.thrust is not None
        limits = sc.vehicle.resolved(sc.simulation.dt)
        roll, pitch = run.attitude[..., 0], run.attitude[..., 1]
        tilt = np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0))
        assert run.thrust.max() <= limits.thrust_max * (1.0 + 1e-12)
        assert tilt.max() <= limits.tilt_max + 1e-12
        near = (run.thrust.max() > 0.99 * limits.thrust_max) or (
            tilt.max() > 0.99 * limits.tilt_max
        )
        reached += int(near)
    assert reached >= 1


def test_only_the_multirotor_stays_on_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """A batch of point masses and thrust-limited airframes runs compiled, and
    ``check_memory`` sizes it as the compiled loop; one multirotor member sends the whole
    batch to numpy, in both."""
    scenarios = _mixed_batch(0)[:3]
    shapes: list[Any] = []
    monkeypatch.setattr(engine, "check_batch", lambda shape, *_: shapes.append(shape))
    multi = [*scenarios, load_scenario("paper", {"vehicle.model": "multirotor"})]
    for batch, compiled in ((scenarios, True), (multi, False)):
        assert engine.compiled_batch("auto", BatchParams.from_scenarios(batch), False) is compiled
        engine.check_memory(batch)
        assert shapes[-1].fused is compiled
