"""The thrust-limited vehicle: closed forms, its bounds, its reduction to the point mass."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import uavform
from uavform.config.batch import BatchParams
from uavform.model.airframe import AIRFRAMES, GRAVITY
from uavform.model.thrust import acceleration_reference, lag_factor, thrust_command
from uavform.vehicles.contract import Attitude
from uavform.vehicles.point_mass import PointMass
from uavform.vehicles.thrust_limited import ThrustLimited

FREE = {"control.speed_min": 0.0, "control.speed_max": 1e6}


def _params(count: int = 1, **over: object) -> BatchParams:
    sc = uavform.load_scenario(
        "open-field", {"formation.count": count, "vehicle.model": "thrust-limited", **over}
    )
    return BatchParams.from_scenarios([sc])


def _fly(P: BatchParams, u: np.ndarray, steps: int, v0: np.ndarray | None = None):
    """``steps`` samples of the thrust-limited model under the fixed command ``u``."""
    car = ThrustLimited()
    car.reset(P)
    shape = (P.batch, P.count, 3)
    p, v = np.zeros(shape), np.zeros(shape) if v0 is None else v0.copy()
    car.begin(p, v)
    vs, atts = [], [car.attitude()]
    for _ in range(steps):
        step = car.step(p, v, u, None, P.dt)
        car.commit(step)
        p, v = step.position, step.velocity
        vs.append(v.copy())
        atts.append(car.attitude())
    return p, np.array(vs), atts


def test_hover_holds_still_exactly() -> None:
    """At rest with no command the thrust is g, level: nothing moves."""
    P = _params(**FREE)
    p, vs, atts = _fly(P, np.zeros((1, 1, 3)), 300)
    assert np.all(p == 0.0) and np.all(vs == 0.0)
    assert atts[-1].thrust[0, 0] == GRAVITY
    np.testing.assert_array_equal(atts[-1].angles[0, 0, :2], 0.0)


def test_vertical_step_follows_the_thrust_lag_in_closed_form() -> None:
    """A vertical command a from hover: the thrust stays vertical and its magnitude is
    T(k) = g + a (1 − (1 − α_T)^(k+1)), so v_z(k) = Δt Σ_{j<k} (T(j) − g) (drag off)."""
    tau, a = 0.07, 2.5
    P = _params(**FREE, **{"vehicle.tau_thrust": tau, "vehicle.drag_quadratic": 0.0,
                           "vehicle.drag_linear": 0.0})  # fmt: skip
    u = np.array([[[0.0, 0.0, a]]])
    k = 120
    _, vs, atts = _fly(P, u, k)
    dt = P.dt[0]
    alpha = 1.0 - math.exp(-dt / tau)
    thrust = GRAVITY + a * (1.0 - (1.0 - alpha) ** np.arange(1, k + 1))
    np.testing.assert_allclose(vs[:, 0, 0, 2], dt * np.cumsum(thrust - GRAVITY), rtol=1e-12)
    np.testing.assert_allclose([t.thrust[0, 0] for t in atts[1:]], thrust, rtol=1e-14)
    np.testing.assert_allclose(vs[:, 0, 0, :2], 0.0, atol=1e-15)


def test_reduces_to_the_point_mass_without_limits_lags_or_drag() -> None:
    """Unbounded thrust, zero lags, no drag: the point mass of eq. 14 (to rounding), speed
    bounds included, on a whole paper run."""
    over = {"vehicle.model": "thrust-limited", "vehicle.thrust_max": 1e9,
            "vehicle.tilt_max": 89.9999999, "vehicle.tau_thrust": 0.0,
            "vehicle.tau_attitude": 0.0, "vehicle.drag_linear": 0.0,
            "vehicle.drag_quadratic": 0.0, "vehicle.accel_limit": 1e9,
            "simulation.duration": 6.0}  # fmt: skip
    sc = uavform.load_scenario("paper", over)
    flat = uavform.simulate(sc, backend="numpy")
    point = uavform.simulate(sc.model_copy(update={"vehicle": uavform.load_scenario(
        "paper").vehicle}), backend="numpy")  # fmt: skip
    scale = np.abs(point.position).max()
    np.testing.assert_allclose(flat.position, point.position, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(flat.velocity, point.velocity, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(flat.mode, point.mode)


def test_one_step_without_limits_is_the_point_mass_step() -> None:
    """The same state and command: positions and velocities within rounding of eq. 14's
    (rotors push only: the reduction holds where the reference's vertical part is ≥ −g)."""
    P = _params(count=3, **{"vehicle.thrust_max": 1e9, "vehicle.tilt_max": 89.9999999,
                            "vehicle.tau_thrust": 0.0, "vehicle.tau_attitude": 0.0,
                            "vehicle.drag_linear": 0.0, "vehicle.drag_quadratic": 0.0,
                            "vehicle.accel_limit": 1e9})  # fmt: skip
    rng = np.random.default_rng(3)
    p, v = rng.normal(size=(1, 3, 3)) * 50, rng.normal(size=(1, 3, 3)) * 20
    u = rng.normal(size=(1, 3, 3)) * 100
    u[..., 2] = np.abs(u[..., 2])
    car, point = ThrustLimited(), PointMass()
    car.reset(P)
    point.reset(P)
    car.begin(p, v)
    a, b = car.step(p, v, u, None, P.dt), point.step(p, v, u, None, P.dt)
    np.testing.assert_allclose(a.velocity, b.velocity, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a.position, b.position, rtol=1e-12, atol=1e-12)


def test_step_leaves_the_state_and_commit_moves_it() -> None:
    P = _params(**FREE)
    car = ThrustLimited()
    car.reset(P)
    z = np.zeros((1, 1, 3))
    car.begin(z, z)
    u = np.array([[[5.0, 0.0, 0.0]]])
    first = car.step(z, z, u, None, P.dt)
    again = car.step(z, z, u, None, P.dt)
    np.testing.assert_array_equal(first.velocity, again.velocity)
    car.commit(first)
    moved = car.step(z, z, u, None, P.dt)
    assert not np.array_equal(moved.applied, first.applied)


def test_starts_trimmed_against_drag() -> None:
    """f(−1) holds sample 0's velocity against drag: the first step's acceleration is the
    lagged command's change only (zero command, zero lag: exactly the drag's balance lost)."""
    P = _params(**{"vehicle.params": "px4-quadx"})
    car = ThrustLimited()
    car.reset(P)
    v = np.array([[[25.0, 0.0, 0.0]]])
    car.begin(np.zeros_like(v), v)
    drag = AIRFRAMES["px4-quadx"].drag_quadratic * 25.0**2
    f = car.force[0, 0]
    np.testing.assert_allclose(f, [drag, 0.0, GRAVITY], rtol=1e-14)
    assert car.attitude().angles[0, 0, 1] == pytest.approx(math.atan2(drag, GRAVITY), rel=1e-14)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-400, 400), min_size=3, max_size=3),
    st.sampled_from(sorted(AIRFRAMES)),
    st.floats(0.0, 0.3),
    st.floats(0.0, 0.3),
)
def test_thrust_and_tilt_stay_within_their_limits(cmd, frame, tau_t, tau_r) -> None:
    """Whatever the command, every sample's thrust ≤ T_max and tilt ≤ θ_max."""
    P = _params(**{"vehicle.params": frame, "vehicle.tau_thrust": tau_t,
                   "vehicle.tau_attitude": tau_r})  # fmt: skip
    V = P.vehicles
    assert V is not None
    v0 = np.array([[[25.0, 0.0, 0.0]]])
    u = np.array([[cmd]], dtype=float)
    _, _, atts = _fly(P, u, 60, v0)
    for att in atts:
        assert isinstance(att, Attitude)
        assert att.thrust.max() <= V.thrust_max[0] * (1 + 1e-12)
        assert att.tilt.max() <= V.tilt_max[0] + 1e-12


@given(st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3), st.floats(0.5, 60.0))
def test_reference_is_saturated_and_command_bounded(a, limit) -> None:
    """‖a_ref‖ ≤ a_lim; the thrust command keeps 0 ≤ f_z ≤ T_max, ‖f‖ ≤ T_max and its tilt."""
    v = np.array([[[20.0, 0.0, 0.0]]])
    u = np.array([[a]], dtype=float)
    ref = acceleration_reference(v, u, np.array([0.01]), (np.array([10.0]), np.array([40.0])),
                                 np.array([[1.0, 0.0, 0.0]]), np.array([limit]))  # fmt: skip
    assert np.linalg.norm(ref) <= limit * (1 + 1e-12)
    t_max, tilt = np.array([20.0]), np.array([0.9])
    f = thrust_command(ref, t_max, tilt)[0, 0]
    assert 0.0 <= f[2] <= 20.0 and np.linalg.norm(f) <= 20.0 * (1 + 1e-12)
    assert np.hypot(f[0], f[1]) <= f[2] * math.tan(0.9) * (1 + 1e-12) + 1e-300


def test_lag_factor_is_exact_and_zero_means_none() -> None:
    alpha = lag_factor(np.array([0.0, 0.1, 1e-300]), np.array([0.01, 0.01, 0.01]))
    np.testing.assert_allclose(alpha, [1.0, 1.0 - math.exp(-0.1), 1.0], rtol=1e-15)


def test_airframe_defaults_are_derived_as_documented() -> None:
    """thrust_max = n k_η ω_max²/m, tilt_max = acos(g/T_max), τ_R = kd/kp, accel_limit =
    0.8 √(T_max² − g²), d_1 = n k_d ω_hover/m, d_2 = c_D/m (docs/vehicles.md)."""
    P = _params(**{"vehicle.params": "crazyflie"})
    V = P.vehicles
    assert V is not None
    t_max = 4 * 2.3e-8 * 2500.0**2 / 0.03
    assert V.thrust_max[0] == pytest.approx(t_max, rel=1e-14)
    assert V.tilt_max[0] == pytest.approx(math.acos(GRAVITY / t_max), rel=1e-14)
    assert V.tau_attitude[0] == pytest.approx(57.0 / 310.0, rel=1e-14)
    assert V.tau_thrust[0] == 0.072
    assert V.accel_limit[0] == pytest.approx(0.8 * math.sqrt(t_max**2 - GRAVITY**2), rel=1e-14)
    hover = math.sqrt(0.03 * GRAVITY / (4 * 2.3e-8))
    assert V.drag_linear[0] == pytest.approx(4 * 10.2506e-07 * hover / 0.03, rel=1e-14)
    assert V.drag_quadratic[0] == 0.0


def test_overrides_replace_the_derived_numbers() -> None:
    P = _params(**{"vehicle.thrust_max": 15.0, "vehicle.tilt_max": 30.0,
                   "vehicle.accel_limit": 4.0})  # fmt: skip
    V = P.vehicles
    assert V is not None
    assert (V.thrust_max[0], V.accel_limit[0]) == (15.0, 4.0)
    assert V.tilt_max[0] == pytest.approx(math.radians(30.0), rel=1e-15)
