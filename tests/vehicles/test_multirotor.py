"""The RotorPy multirotor: against RotorPy driven directly, hover, seeds, and the thrust-limited
model against it within the error docs/vehicles.md states."""

from __future__ import annotations

import importlib
import importlib.util
import math

import numpy as np
import pytest

import uavform
from uavform.config.batch import BatchParams
from uavform.config.errors import ScenarioError
from uavform.model.airframe import AIRFRAMES, GRAVITY
from uavform.vehicles.contract import Vehicle
from uavform.vehicles.thrust_limited import ThrustLimited

pytest.importorskip("rotorpy")

from rotorpy.controllers.quadrotor_control import SE3Control
from rotorpy.vehicles.multirotor import Multirotor as Body

from uavform.vehicles.multirotor import Multirotor

ONE = {"formation.count": 1, "formation.v_shape": [[0.0, 0.0, 0.0]],
       "formation.single_file": [[0.0, 0.0, 0.0]], "control.speed_min": 0.0,
       "control.speed_max": 100.0}  # fmt: skip


def _params(model: str = "multirotor", **over: object) -> BatchParams:
    sc = uavform.load_scenario("open-field", {**ONE, "vehicle.model": model, **over})
    return BatchParams.from_scenarios([sc])


def _fly(vehicle: Vehicle, P: BatchParams, accel, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities ``(steps, 3)`` of one UAV from rest under a fixed command."""
    vehicle.reset(P)
    p, v = np.zeros((1, 1, 3)), np.zeros((1, 1, 3))
    vehicle.begin(p, v)
    u = np.array(accel, dtype=float)[None, None, :]
    ps, vs = [], []
    for _ in range(steps):
        step = vehicle.step(p, v, u, None, P.dt)
        vehicle.commit(step)
        p, v = step.position, step.velocity
        ps.append(p[0, 0].copy())
        vs.append(v[0, 0].copy())
    return np.array(ps), np.array(vs)


def _rotorpy_directly(frame: str, accel, steps: int, h: float, inner: int) -> np.ndarray:
    """RotorPy's own loop: SE(3) control toward ``x_ddot = accel`` from hover, ``inner``
    steps of ``h`` s per sample; positions ``(steps, 3)``."""
    quad = importlib.import_module(AIRFRAMES[frame].module).quad_params  # type: ignore[arg-type]
    body, ctl = Body(quad, control_abstraction="cmd_motor_speeds", aero=True), SE3Control(quad)
    omega = math.sqrt(quad["mass"] * GRAVITY / (4 * quad["k_eta"]))
    state = {"x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, omega)}  # fmt: skip
    out, zero = [], np.zeros(3)
    for _ in range(steps):
        for _ in range(inner):
            flat = {"x": state["x"], "x_dot": state["v"], "x_ddot": np.array(accel, float),
                    "x_dddot": zero, "x_ddddot": zero, "yaw": 0.0, "yaw_dot": 0.0,
                    "yaw_ddot": 0.0}  # fmt: skip
            state = body.step(state, ctl.update(0.0, state, flat), h)
        out.append(state["x"].copy())
    return np.array(out)


@pytest.mark.parametrize(("frame", "rate"), [("px4-quadx", 100.0), ("crazyflie", 200.0)])
def test_a_step_in_commanded_acceleration_is_rotorpys_own_response(frame, rate) -> None:
    """From hover, a step of 3 m/s² forward and 1 m/s² up: our vehicle flies RotorPy's own
    SE(3)-controlled quadrotor, sample for sample (``rate · Δt`` inner steps)."""
    P = _params(**{"vehicle.params": frame, "vehicle.rate": rate})
    accel = (3.0, 0.0, 1.0)
    ours, _ = _fly(Multirotor(), P, accel, 150)
    inner = round(rate * 0.01)
    theirs = _rotorpy_directly(frame, accel, 150, 0.01 / inner, inner)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    assert ours[-1, 0] > 2.0  # it did fly forward


def test_hover_holds_still() -> None:
    """No command at rest: the trimmed quadrotor stays put (RotorPy's integrator's rounding)."""
    P = _params(**{"vehicle.params": "crazyflie"})
    ps, vs = _fly(Multirotor(), P, (0.0, 0.0, 0.0), 200)
    assert np.abs(ps).max() < 1e-9 and np.abs(vs).max() < 1e-9


#: Steps of commanded acceleration, m/s², of the comparison below.
STEPS = [(3.0, 0.0, 0.0), (8.0, 0.0, 0.0), (0.0, 0.0, 3.0)]


@pytest.mark.parametrize("frame", ["px4-quadx", "crazyflie"])
@pytest.mark.parametrize("accel", STEPS)
def test_thrust_limited_model_matches_the_multirotor_within_five_percent(frame, accel) -> None:
    """The same step from hover for 3 s: the RMS difference of the velocities is below 5 % of
    the speed the multirotor reaches (docs/vehicles.md states the measured errors)."""
    _, ours = _fly(ThrustLimited(), _params("thrust-limited", **{"vehicle.params": frame}),
                   accel, 300)  # fmt: skip
    _, theirs = _fly(Multirotor(), _params(**{"vehicle.params": frame}), accel, 300)
    rms = math.sqrt(np.mean(np.sum((ours - theirs) ** 2, axis=1)))
    assert rms < 0.05 * np.linalg.norm(theirs[-1])


def test_builtin_airframe_numbers_are_rotorpys() -> None:
    """The numbers the thrust-limited defaults derive from equal RotorPy's parameter files."""
    for name, frame in AIRFRAMES.items():
        quad = importlib.import_module(frame.module).quad_params  # type: ignore[arg-type]
        got = (frame.mass, frame.k_eta, frame.rotor_speed_max, frame.tau_m, frame.k_d,
               frame.c_d, frame.kp_att, frame.kd_att, frame.rotors)  # fmt: skip
        want = (quad["mass"], quad["k_eta"], quad["rotor_speed_max"], quad["tau_m"],
                quad["k_d"], quad["c_Dx"], quad.get("kp_att", 310.0), quad.get("kd_att", 57.0),
                quad["num_rotors"])  # fmt: skip
        assert got == pytest.approx(want, rel=1e-15), name


def _params_file(tmp_path, noise: float):
    quad = importlib.import_module(AIRFRAMES["px4-quadx"].module).quad_params
    lines = []
    for key, value in quad.items():
        if key == "rotor_pos":
            continue
        if key == "motor_noise_std":
            value = noise
        if isinstance(value, np.ndarray):
            value = value.tolist()
        lines.append(f"{key} = {value!r}")
    lines.append("[rotor_pos]")
    lines += [f"{k} = {np.asarray(r).tolist()!r}" for k, r in quad["rotor_pos"].items()]
    path = tmp_path / "quad.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_parameter_file_flies_as_the_builtin(tmp_path) -> None:
    path = _params_file(tmp_path, 0.0)
    a, _ = _fly(Multirotor(), _params(**{"vehicle.params": str(path)}), (2.0, 1.0, 0.0), 60)
    b, _ = _fly(Multirotor(), _params(**{"vehicle.params": "px4-quadx"}), (2.0, 1.0, 0.0), 60)
    np.testing.assert_array_equal(a, b)


def test_seeded_runs_repeat_and_leave_the_global_generator_alone(tmp_path) -> None:
    """With motor noise: the same seed repeats exactly, another seed differs, and numpy's
    global random state is what it was."""
    path = str(_params_file(tmp_path, 20.0))
    np.random.seed(1234)  # noqa: NPY002 - the global state RotorPy would draw from
    before = np.random.get_state()[1].copy()  # noqa: NPY002

    def run(seed: int) -> np.ndarray:
        P = _params(**{"vehicle.params": path, "simulation.seed": seed})
        return _fly(Multirotor(), P, (3.0, 0.0, 0.0), 40)[0]

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002


def test_a_run_records_attitude_and_thrust_within_the_airframe() -> None:
    sc = uavform.load_scenario("paper", {"vehicle.model": "multirotor",
                                         "simulation.duration": 0.5})  # fmt: skip
    run = uavform.simulate(sc)
    assert run.attitude is not None and run.thrust is not None and run.tilt is not None
    assert np.isfinite(run.attitude).all() and np.isfinite(run.thrust).all()
    assert run.thrust.max() <= AIRFRAMES["px4-quadx"].thrust_max * (1 + 1e-12)
    assert run.provenance is not None and run.provenance["backend"] == "numpy"


def test_without_rotorpy_the_error_names_the_install(monkeypatch) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "rotorpy" else real(name, *a))  # fmt: skip
    with pytest.raises(ScenarioError, match=r"pip install 'uavform\[multirotor\]'"):
        uavform.load_scenario("paper", {"vehicle.model": "multirotor"})


def test_a_reference_below_free_fall_keeps_the_quadrotor_upright() -> None:
    """A command pulling down harder than gravity: the reference keeps MIN_LIFT of thrust, so
    the SE(3) controller stays defined and the quadrotor upright (no NaN, no flip)."""
    P = _params(**{"vehicle.params": "px4-quadx"})
    car = Multirotor()
    ps, vs = _fly(car, P, (0.0, 0.0, -50.0), 40)
    assert np.isfinite(ps).all() and np.isfinite(vs).all()
    assert vs[-1, 2] < -3.0  # it falls
    assert car.attitude().tilt.max() < math.radians(5.0)
