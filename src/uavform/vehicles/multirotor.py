"""RotorPy quadrotors under RotorPy's SE(3) controller, flying the formation's command.

Contract (docs/vehicles.md, "Multirotor"): each real UAV of a member whose ``[vehicle] model``
is ``multirotor`` is a :class:`rotorpy.vehicles.multirotor.Multirotor` (rigid body, rotor
speeds with their motor lag, rotor and parasitic drag) flown by a
:class:`rotorpy.controllers.quadrotor_control.SE3Control`. Each sample's command ``u`` becomes
the acceleration reference ``a_ref`` (speed-governed, saturated at ``accel_limit``;
:func:`~uavform.model.thrust.acceleration_reference`), limited as the thrust-limited model's
thrust command is (altitude first, within ``thrust_max`` and ``tilt_max``, so that the
controller is never asked to flip; :func:`~uavform.model.thrust.thrust_command`), with at least
:data:`MIN_LIFT` of vertical thrust (the controller's attitude is undefined for a zero force),
and held over
the sample; the SE(3) controller tracks it at ``rate`` Hz (``rate · Δt`` inner steps; the flat
output's position and
velocity are the vehicle's own, so its command is ``m (a_ref + g e_z)``, gravity added, with
the heading's yaw). We drive RotorPy's ``step`` ourselves (its ``simulate`` stops any run
above 20 m/s per axis). RotorPy's ``step`` draws from numpy's global random generator: each
member draws from its own stream, seeded from its ``simulation.seed``, and the caller's global
state is restored after every step. An external acceleration (wind) is added
over the sample after RotorPy's step: ``v += a_ext Δt``, ``p += a_ext Δt²``. A UAV starts
trimmed for sample 0's velocity (attitude and rotor speeds of the thrust that holds it against
the airframe's drag, :mod:`uavform.vehicles.thrust_limited`). Members flying another model
keep their state here and are ignored by the caller.
"""

from __future__ import annotations

import copy
import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.airframe import GRAVITY, Airframe
from uavform.model.thrust import acceleration_reference, drag_accel, thrust_command
from uavform.vehicles.contract import Attitude, VehicleStep
from uavform.vehicles.thrust_limited import AirframeVehicle, heading_yaw

__all__ = ["MIN_LIFT", "Multirotor", "MultirotorStep", "rotorpy_params"]

_UP = np.array([0.0, 0.0, GRAVITY])

#: The least vertical specific thrust the SE(3) controller is asked for, m/s² (a tenth of g):
#: its attitude is undefined for a zero force.
MIN_LIFT = 0.1 * GRAVITY

Array = NDArray[np.float64]
#: One RotorPy state: x, v m and m/s, q quaternion [i, j, k, w], w rad/s, wind m/s,
#: rotor_speeds rad/s.
State = dict[str, Array]

_INSTALL = "the multirotor needs the optional package rotorpy (pip install 'uavform[multirotor]')"


def _rotorpy() -> tuple[Any, Any, Any]:
    """RotorPy's ``Multirotor``, ``SE3Control`` and scipy's ``Rotation``."""
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.multirotor import Multirotor as Body
    except ImportError:
        raise ImportError(_INSTALL) from None
    from scipy.spatial.transform import Rotation

    return Body, SE3Control, Rotation


def rotorpy_params(frame: Airframe) -> dict[str, Any]:
    """RotorPy's parameter dictionary of ``frame``: a built-in's own RotorPy module, or a
    file's keys with the vectors as arrays (``rotor_pos`` a table ``r1 = [x, y, z]`` … m)."""
    if frame.module is not None:
        try:
            module = importlib.import_module(frame.module)
        except ImportError:
            raise ImportError(_INSTALL) from None
        params: dict[str, Any] = copy.deepcopy(module.quad_params)
        return params
    params = copy.deepcopy(dict(frame.source))
    for key in ("rotor_directions", "rI"):
        if key in params:
            params[key] = np.asarray(params[key], dtype=np.float64)
    if "rotor_pos" in params:
        params["rotor_pos"] = {k: np.asarray(r, dtype=np.float64)
                               for k, r in params["rotor_pos"].items()}  # fmt: skip
    return params


@dataclass(frozen=True)
class MultirotorStep(VehicleStep):
    """A :class:`VehicleStep` with every UAV's RotorPy state after it (``states[b][i]``,
    ``None`` where there is no multirotor) and the random stream's state."""

    states: tuple[tuple[State | None, ...], ...] = ()
    rng: tuple[Any, ...] = ()


class Multirotor(AirframeVehicle):
    """RotorPy quadrotors for the multirotor members of a batch (see the module docstring)."""

    name = "multirotor"

    def __init__(self) -> None:
        self.states: tuple[tuple[State | None, ...], ...] = ()

    def reset(self, params: BatchParams) -> None:
        """A RotorPy body and SE(3) controller per multirotor UAV; the random stream."""
        super().reset(params)
        Body, SE3Control, self._rotation = _rotorpy()
        V = self.numbers
        self.yaw = heading_yaw(params)
        self.bodies: dict[tuple[int, int], Any] = {}
        self.controls: dict[tuple[int, int], Any] = {}
        self.mass = np.ones(params.batch)
        self.k_eta = np.zeros(params.batch)
        for b in map(int, np.flatnonzero(V.multirotor)):
            frame = V.airframes[b]
            assert frame is not None  # a multirotor member has its airframe
            quad = rotorpy_params(frame)
            self.mass[b], self.k_eta[b] = frame.mass, frame.k_eta
            for i in map(int, np.flatnonzero(params.uav_mask[b])):
                self.bodies[b, i] = Body(quad, control_abstraction="cmd_motor_speeds", aero=True)
                self.controls[b, i] = SE3Control(quad)
        self.rng = tuple(np.random.RandomState(int(seed)).get_state() for seed in V.seed)

    def begin(self, p: Array, v: Array) -> None:
        """Every UAV trimmed for its velocity at sample 0 (see the module docstring)."""
        V = self.numbers
        force = thrust_command(-drag_accel(v, V.drag_linear, V.drag_quadratic),
                               V.thrust_max, V.tilt_max)  # fmt: skip
        states: list[list[State | None]] = [[None] * self.params.count
                                            for _ in range(self.params.batch)]  # fmt: skip
        for (b, i), body in self.bodies.items():
            states[b][i] = self._trim(p[b, i], v[b, i], force[b, i], self.yaw[b], body)
        self.states = tuple(tuple(row) for row in states)

    def _trim(self, p: Array, v: Array, force: Array, yaw: float, body: Any) -> State:
        """The RotorPy state at ``p`` m, ``v`` m/s whose thrust is ``force`` m/s² per mass."""
        thrust = float(np.linalg.norm(force))
        b3 = force / thrust
        c1 = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        b2 = np.cross(b3, c1)
        b2 /= np.linalg.norm(b2)
        R = np.stack([np.cross(b2, b3), b2, b3], axis=1)
        omega = np.sqrt(thrust * body.mass / (body.num_rotors * body.k_eta))
        return {
            "x": np.array(p, dtype=np.float64), "v": np.array(v, dtype=np.float64),
            "q": self._rotation.from_matrix(R).as_quat(), "w": np.zeros(3),
            "wind": np.zeros(3), "rotor_speeds": np.full(body.num_rotors, omega),
        }  # fmt: skip

    def step(self, p: Array, v: Array, u: Array, a_ext: Array | None, dt: Array) -> VehicleStep:
        """Every multirotor UAV flown over one sample from ``(p, v)`` (RotorPy's own state for
        the rest); the others keep ``(p, v)``. ``applied``: the mean acceleration over the
        sample without ``a_ext``."""
        P, V = self.params, self.numbers
        a_ref = acceleration_reference(v, u, dt, (P.v_min, P.v_max), P.d_f, V.accel_limit)
        # within the thrust and tilt of the airframe, altitude first: never a flip; and never
        # less lift than MIN_LIFT, where the SE(3) controller's attitude would be undefined
        force = thrust_command(a_ref, V.thrust_max, V.tilt_max)
        force[..., 2] = np.maximum(force[..., 2], MIN_LIFT)
        a_ref = force - _UP
        p_next, v_next = p.copy(), v.copy()
        states = [list(row) for row in self.states]
        rng = list(self.rng)
        # RotorPy draws from the legacy global generator: ours is swapped in around it
        saved = np.random.get_state()  # noqa: NPY002
        try:
            for (b, i), body in self.bodies.items():
                old = self.states[b][i]
                assert old is not None  # begin() made it
                np.random.set_state(rng[b])  # noqa: NPY002
                state = self._fly(b, i, body, dict(old, x=p[b, i].copy(), v=v[b, i].copy()),
                                  a_ref[b, i], float(dt[b]))  # fmt: skip
                rng[b] = np.random.get_state()  # noqa: NPY002
                if a_ext is not None:
                    state["v"] = state["v"] + a_ext[b, i] * dt[b]
                    state["x"] = state["x"] + a_ext[b, i] * dt[b] ** 2
                p_next[b, i], v_next[b, i] = state["x"], state["v"]
                states[b][i] = state
        finally:
            np.random.set_state(saved)  # noqa: NPY002
        applied = (v_next - v) / dt[:, None, None]
        if a_ext is not None:
            applied = applied - a_ext
        return MultirotorStep(position=p_next, velocity=v_next, applied=applied,
                              states=tuple(tuple(r) for r in states), rng=tuple(rng))  # fmt: skip

    def _fly(self, b: int, i: int, body: Any, state: State, a_ref: Array, dt: float) -> State:
        """``state`` one sample on: ``substeps`` SE(3) updates and RotorPy steps."""
        n = int(self.numbers.substeps[b])
        h = dt / n
        control = self.controls[b, i]
        zero = np.zeros(3)
        for _ in range(n):
            flat = {"x": state["x"], "x_dot": state["v"], "x_ddot": a_ref, "x_dddot": zero,
                    "x_ddddot": zero, "yaw": self.yaw[b], "yaw_dot": 0.0,
                    "yaw_ddot": 0.0}  # fmt: skip
            state = body.step(state, control.update(0.0, state, flat), h)
        return state

    def commit(self, step: VehicleStep) -> None:
        """The RotorPy states and the random stream of ``step`` become the vehicle's."""
        if not isinstance(step, MultirotorStep):
            raise TypeError("commit takes the step this vehicle made")
        self.states, self.rng = step.states, step.rng

    def attitude(self) -> Attitude:
        """Roll, pitch, yaw of every multirotor UAV's body and its thrust per unit mass
        ``k_eta Σ ω²/m`` (``NaN`` elsewhere)."""
        B, N = self.params.batch, self.params.count
        angles, thrust = np.full((B, N, 3), np.nan), np.full((B, N), np.nan)
        for (b, i), _ in self.bodies.items():
            state = self.states[b][i]
            assert state is not None  # begin() made it
            zyx = self._rotation.from_quat(state["q"]).as_euler("ZYX")
            angles[b, i] = zyx[::-1]
            thrust[b, i] = self.k_eta[b] * float(np.sum(state["rotor_speeds"] ** 2)) / self.mass[b]
        return Attitude(angles=angles, thrust=thrust)
