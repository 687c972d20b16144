"""The vehicles: the paper's point mass and its first-order actuator, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

import uavform
from uavform.config.batch import BatchParams
from uavform.vehicles import LaggedPointMass, PointMass, Vehicle, VehicleStep


def _params(**over: object) -> BatchParams:
    sc = uavform.load_scenario("open-field", {"formation.count": 2, **over})
    return BatchParams.from_scenarios([sc])


def test_point_mass_under_a_constant_command_is_a_double_integrator() -> None:
    """Inside the speed bounds: v(k) = v0 + k a Δt, p(k) = p0 + Δt Σ v(j) (eq. 14, exact)."""
    P = _params(**{"control.speed_min": 0.0, "control.speed_max": 1e9})
    car = PointMass()
    car.reset(P)
    dt = P.dt
    p = np.zeros((1, 2, 3))
    v = np.full((1, 2, 3), 1.0)
    a = np.array([0.5, -0.25, 2.0])
    u = np.broadcast_to(a, (1, 2, 3)).copy()
    k = 200
    for _ in range(k):
        step = car.step(p, v, u, None, dt)
        car.commit(step)
        p, v = step.position, step.velocity
    np.testing.assert_allclose(v[0, 0], 1.0 + k * a * dt[0], rtol=1e-12)
    # Σ_{j=1..k} (v0 + j a Δt) Δt
    want = k * dt[0] * 1.0 + a * dt[0] ** 2 * k * (k + 1) / 2
    np.testing.assert_allclose(p[0, 0], want, rtol=1e-10)


def test_point_mass_clips_the_speed_and_adds_the_external_acceleration() -> None:
    P = _params()
    car = PointMass()
    car.reset(P)
    v = np.zeros((1, 2, 3))
    v[0, :, 0] = 20.0
    u = np.zeros((1, 2, 3))
    u[0, 0, 0] = 1e6  # far beyond v_max in one step
    ext = np.zeros((1, 2, 3))
    ext[0, 1, 1] = 100.0
    step = car.step(np.zeros((1, 2, 3)), v, u, ext, P.dt)
    assert np.linalg.norm(step.velocity[0, 0]) == pytest.approx(P.v_max[0], rel=1e-14)
    assert step.velocity[0, 1, 1] == pytest.approx(100.0 * P.dt[0], rel=1e-14)
    np.testing.assert_array_equal(step.applied, u)  # the command, not the external part


def test_lag_follows_the_first_order_step_response() -> None:
    """a(k) = (1 − (1 − α)^(k+1)) u for a unit step, α = 1 − exp(−Δt/τ); step leaves the
    state alone, commit moves it on."""
    tau = 0.1
    P = _params()
    lag = LaggedPointMass(np.array([tau]))
    lag.reset(P)
    alpha = 1.0 - np.exp(-P.dt[0] / tau)
    p = np.zeros((1, 2, 3))
    v = np.zeros((1, 2, 3))
    v[0, :, 0] = 20.0
    u = np.zeros((1, 2, 3))
    u[0, :, 1] = 1.0
    first = lag.step(p, v, u, None, P.dt)
    again = lag.step(p, v, u, None, P.dt)
    np.testing.assert_array_equal(first.applied, again.applied)  # no state moved yet
    for k in range(30):
        step = lag.step(p, v, u, None, P.dt)
        lag.commit(step)
        assert step.applied[0, 0, 1] == pytest.approx(1.0 - (1.0 - alpha) ** (k + 1), rel=1e-12)


def test_zero_lag_is_the_point_mass() -> None:
    P = _params()
    rng = np.random.default_rng(1)
    p, v, u = rng.normal(size=(3, 1, 2, 3)) * 10.0
    v += 20.0
    plain, lagged = PointMass(), LaggedPointMass(np.zeros(1))
    plain.reset(P)
    lagged.reset(P)
    a, b = plain.step(p, v, u, None, P.dt), lagged.step(p, v, u, None, P.dt)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.velocity, b.velocity)


class _Saturated(Vehicle):
    """A user's vehicle: a point mass whose commanded acceleration is capped at 5 m/s²."""

    name = "saturated"

    def step(self, p, v, u, a_ext, dt):  # type: ignore[no-untyped-def]
        norm = np.linalg.norm(u, axis=-1, keepdims=True)
        capped = u * np.minimum(1.0, 5.0 / np.maximum(norm, 1e-300))
        v_next = v + capped * dt[:, None, None]
        return VehicleStep(p + v_next * dt[:, None, None], v_next, capped)


def test_a_users_vehicle_flies_the_paper_controller() -> None:
    sc = uavform.load_scenario("paper", {"simulation.duration": 3.0})
    run = uavform.simulate(sc, vehicle=_Saturated())
    accel = np.diff(run.velocity, axis=0) / sc.simulation.dt
    assert np.linalg.norm(accel, axis=-1).max() <= 5.0 * (1 + 1e-9)
    assert np.isfinite(run.position).all()
    # the recorded command is the controller's, uncapped
    assert np.linalg.norm(run.command, axis=-1).max() > 5.0


def test_a_users_vehicle_with_actuator_lag_is_refused() -> None:
    sc = uavform.load_scenario("examples/disturbed.toml", {"simulation.duration": 1.0})
    with pytest.raises(ValueError, match="actuator"):
        uavform.simulate(sc, vehicle=_Saturated())


def test_a_users_vehicle_flies_under_wind_noise_and_a_failure() -> None:
    """Disturbances sit around any vehicle: the wind reaches it as ``a_ext`` and a failed
    UAV holds its velocity whatever the vehicle would have done."""
    sc = uavform.load_scenario(
        "examples/disturbed.toml",
        {"simulation.duration": 3.0, "disturbances.actuator.lag": 0.0,
         "disturbances.failure.time": 1.0},
    )  # fmt: skip
    seen: list[bool] = []

    class Recording(_Saturated):
        def step(self, p, v, u, a_ext, dt):  # type: ignore[no-untyped-def]
            seen.append(a_ext is not None and bool(np.abs(a_ext).max() > 0.0))
            return super().step(p, v, u, a_ext, dt)

    run = uavform.simulate(sc, vehicle=Recording())
    assert all(seen) and len(seen) >= sc.steps
    failed = sc.disturbances.failure.uav  # type: ignore[union-attr]
    k = round(1.0 / sc.simulation.dt)
    np.testing.assert_array_equal(run.velocity[k + 1 :, failed], run.velocity[k:-1, failed])
