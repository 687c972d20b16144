"""The formation on a route, against closed forms: the leader on its path with the arc length
of eq. 3's speed per sample, the frame turning with the tangent, the steady turn's tracking
error, the route measures, and straight scenarios unchanged."""

from __future__ import annotations

import cmath
import math
from pathlib import Path

import numpy as np
import pytest

import uavform
from uavform.config.scenario import Scenario, dump_scenario, load_scenario
from uavform.output.folder import write_run_folder
from uavform.results.load import load_run
from uavform.results.metrics import compute_metrics
from uavform.results.route_measures import ROUTE_METRICS
from uavform.results.run import Run

R = 150.0  # the circle's radius, m


def _circle(r: float, laps: int = 2) -> list[list[float]]:
    """A circle of radius ``r`` about the origin at z = 20, flown counter-clockwise from
    (0, −r): the corners of a square of side 2r, rounded by ``r``."""
    corners = [[r, -r], [r, r], [-r, r], [-r, -r]]
    pts = [[0.0, -r]] + corners * laps + [[0.0, -r]]
    return [[x, y, 20.0] for x, y in pts]


def _orbit(duration: float = 50.0, **extra: object) -> Scenario:
    return load_scenario("paper", {
        "leader.route": _circle(R), "leader.turn_radius": R, "obstacles": [],
        "simulation.duration": duration, **extra,
    })  # fmt: skip


@pytest.fixture(scope="module")
def orbit_run() -> Run:
    return uavform.simulate(_orbit(), backend="numpy")


def test_the_leader_flies_the_circle_at_the_speed_of_eq3(orbit_run: Run) -> None:
    p_l, sigma = orbit_run.leader_position, orbit_run.progress
    assert sigma is not None
    # on the circle, at the arc length flown: the angle turned from (0, −r) is σ / r
    np.testing.assert_allclose(np.hypot(p_l[:, 0], p_l[:, 1]), R, rtol=1e-12)
    phi = sigma / R - math.pi / 2
    np.testing.assert_allclose(p_l[:, :2], R * np.stack([np.cos(phi), np.sin(phi)], -1),
                               atol=1e-9)  # fmt: skip
    # the arc length flown per sample is the speed of eq. 3 times Δt
    sc = orbit_run.scenario
    lead, e_c = sc.leader, orbit_run.centre_error
    speed = lead.speed_ref * np.exp(
        -lead.lambda_s * np.maximum(0.0, e_c - lead.error_threshold) / lead.error_scale
    )
    np.testing.assert_allclose(np.diff(sigma), speed[:-1] * sc.simulation.dt, rtol=1e-12)
    # and the leader's velocity is that speed along the tangent
    tangent = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], -1)
    np.testing.assert_allclose(orbit_run.leader_velocity, speed[:, None] * tangent, atol=1e-9)


def test_the_offsets_turn_with_the_frame(orbit_run: Run) -> None:
    """O_V stays in the leader frame: each world offset is the leader-frame offset rotated by
    the heading ψ = φ + π/2."""
    sigma = orbit_run.progress
    assert sigma is not None
    psi = sigma / R
    o_v = np.array(orbit_run.scenario.formation.v_shape)
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    world_x = o_v[None, :, 0] * c - o_v[None, :, 1] * s
    world_y = o_v[None, :, 0] * s + o_v[None, :, 1] * c
    np.testing.assert_allclose(orbit_run.offset[..., 0], world_x, atol=1e-9)
    np.testing.assert_allclose(orbit_run.offset[..., 1], world_y, atol=1e-9)


def _steady_error(kp: float, kv: float, omega: float, radius: float, dt: float) -> float:
    """The steady tracking error of a slot ``radius`` m from the centre of a turn at ``omega``
    rad/s, flown by the sampled PD law of eq. 8 with the slot's own velocity and the
    semi-implicit Euler step of eq. 14: with ``s_k = ρ z^k``, ``z = e^{iωΔt}``, the phasors
    of ``v_{k+1} = v_k + Δt(K_p(s_k − p_k) + K_v(ṡ_k − v_k))``, ``p_{k+1} = p_k + Δt v_{k+1}``.
    (Continuous time: ``ω² ρ / |K_p − ω² + i K_v ω|``, 3 % more at Δt = 0.01 s.)"""
    return radius * abs(1 - _response(kp, kv, omega, dt))


def _response(kp: float, kv: float, omega: float, dt: float) -> complex:
    """The UAV's steady position phasor per unit of its slot's (see :func:`_steady_error`)."""
    z = cmath.exp(1j * omega * dt)
    a = (z - 1) / (dt * z)  # v = a p
    return complex(dt * (kp + 1j * kv * omega) / (a * (z - 1 + dt * kv) + dt * kp))


def test_a_steady_turn_settles_to_the_stated_tracking_error(orbit_run: Run) -> None:
    """With the slot's rigid-body velocity, what remains is the centripetal acceleration the
    PD law does not feed forward (docs/model.md, "Routes")."""
    sc = orbit_run.scenario
    omega = sc.leader.speed_ref / R
    half = len(orbit_run.t) // 2  # well after the start's transient (1/K_v ≈ 0.2 s)
    assert orbit_run.centre_error[half:].max() < sc.leader.error_threshold  # speed = v_ref
    err = np.linalg.norm(orbit_run.position - orbit_run.desired_position, axis=-1)[half:]
    slot = orbit_run.desired_position[half:]
    rho = np.hypot(slot[..., 0], slot[..., 1])
    np.testing.assert_allclose(rho, np.broadcast_to(rho[0], rho.shape), rtol=1e-9)  # circles
    ctl, dt = sc.control, sc.simulation.dt
    expected = [_steady_error(ctl.kp, ctl.kv, omega, r, dt) for r in rho[0]]
    np.testing.assert_allclose(err, np.broadcast_to(expected, err.shape), rtol=1e-6)


def test_the_leader_velocity_alone_lags_the_outer_slots() -> None:
    """With v_l as the desired velocity (eq. 8) a slot at o_i also misses ω × o_i, a further
    steady error of K_v ω |o_i| / |K_p − ω² + i K_v ω| (horizontal offsets), far larger."""
    run = uavform.simulate(_orbit(**{"control.follower_velocity": "leader"}), backend="numpy")
    sc = run.scenario
    omega = sc.leader.speed_ref / R
    half = len(run.t) // 2
    err = np.linalg.norm(run.position - run.desired_position, axis=-1)[half:].mean(axis=0)
    o_v = np.array(sc.formation.v_shape)
    lag = sc.control.kv * omega * np.hypot(o_v[:, 0], o_v[:, 1])
    bound = lag / abs(complex(sc.control.kp - omega**2, sc.control.kv * omega))
    outer = int(np.argmax(bound))
    assert err[outer] > 0.5 * bound[outer] > 3.0  # the velocity lag dominates
    assert err[0] < 1.0  # the apex sits on the leader: no ω × o there


def test_route_measures_of_the_orbit(orbit_run: Run) -> None:
    m = orbit_run.metrics()
    sc = orbit_run.scenario
    length = 2 * 2 * math.pi * R  # two laps
    assert m["route_length"] == pytest.approx(length, rel=1e-12)
    # the V's desired centre: 18 m behind the leader on the tangent, √(R² + 18²) from the
    # circle's centre; every UAV responds to its slot by the same phasor, so the centre does
    back = -np.mean(np.array(sc.formation.v_shape)[:, 0])
    chord = math.hypot(R, back)
    ctl = sc.control
    steady = abs(_response(ctl.kp, ctl.kv, sc.leader.speed_ref / R, sc.simulation.dt)) * chord
    assert m["cross_track_max"] == pytest.approx(steady - R, abs=1e-4)  # the start: 1e-5 m
    assert chord - R < m["cross_track_mean"] < m["cross_track_max"]
    centre_sigma = m["route_progress"] * length
    assert centre_sigma == pytest.approx(orbit_run.progress[-1] - back, abs=2.0)
    assert m["route_time"] is None  # 50 s of 75 s
    # recomputed from the recorded run: the same measures
    again = compute_metrics(orbit_run)
    for key in ("route_length", "route_progress", "cross_track_max", "cross_track_mean",
                "max_velocity_error", "max_position_error"):  # fmt: skip
        assert again[key] == pytest.approx(m[key], rel=1e-9), key


def test_time_to_the_last_waypoint() -> None:
    """A straight route of 300 m at 25 m/s: the centre, 18 m behind, passes the end at
    (300 + 18) / 25 s."""
    sc = load_scenario("paper", {
        "leader.route": [[0.0, 0.0, 20.0], [300.0, 0.0, 20.0]], "obstacles": [],
        "simulation.duration": 20.0,
    })  # fmt: skip
    m = uavform.simulate(sc, backend="numpy").metrics()
    assert m["route_time"] == pytest.approx(318.0 / 25.0, abs=0.02)
    assert m["cross_track_max"] < 1e-9


def test_a_straight_route_flies_as_the_heading_does() -> None:
    """A route along the heading is the straight scenario: the same numbers to rounding."""
    base = load_scenario("paper")
    x0, y0, z0 = base.leader.start
    routed = base.with_overrides({"leader.route": [[x0, y0, z0], [x0 + 2000.0, y0, z0]]})
    a, b = uavform.simulate(base, backend="numpy"), uavform.simulate(routed, backend="numpy")
    np.testing.assert_allclose(b.position, a.position, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(b.mode, a.mode)
    windows = [b.metrics()["single_file_windows"], a.metrics()["single_file_windows"]]
    np.testing.assert_allclose(*windows, atol=1e-9)


def test_route_runs_save_and_load(orbit_run: Run, tmp_path: Path) -> None:
    folder = tmp_path / "orbit"
    write_run_folder(orbit_run, folder, figures=False)
    back = load_run(folder)
    assert back.progress is not None
    np.testing.assert_array_equal(back.progress, orbit_run.progress)
    assert dump_scenario(back.scenario) == dump_scenario(orbit_run.scenario)


def test_a_straight_scenario_has_no_route_measures() -> None:
    run = uavform.simulate(load_scenario("paper", {"simulation.duration": 2.0}), backend="numpy")
    assert run.progress is None
    assert not set(ROUTE_METRICS) & set(run.metrics())
    assert "sigma" not in run.to_table().column_names


def test_a_climb_keeps_the_formation_level_and_lifts_it_with_the_leader() -> None:
    """A leg climbing 60 m over 800 m: the leader's velocity climbs at the leg's slope, the
    offsets stay level (no vertical part), and every UAV climbs with its slot."""
    sc = load_scenario("paper", {
        "leader.route": [[0.0, 0.0, 20.0], [800.0, 0.0, 80.0]], "obstacles": [],
        "simulation.duration": 20.0,
    })  # fmt: skip
    run = uavform.simulate(sc, backend="numpy")
    slope = 60.0 / math.hypot(800.0, 60.0)
    speed = np.linalg.norm(run.leader_velocity, axis=-1)
    np.testing.assert_allclose(run.leader_velocity[:, 2], speed * slope, rtol=1e-12)
    np.testing.assert_allclose(run.offset[..., 2], 0.0, atol=0.0)
    np.testing.assert_allclose(run.leader_position[:, 2], 20.0 + run.progress * slope,
                               rtol=1e-12)  # fmt: skip
    err = np.abs(run.position[..., 2] - run.desired_position[..., 2])
    assert err.max() < 0.05
