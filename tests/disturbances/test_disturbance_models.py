"""Each disturbance against an analytic reference, the failed UAV, the run folder and the
scenario rules of ``[disturbances]``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import uavform
from uavform import Run, Scenario, ScenarioError
from uavform.config.batch import BatchParams
from uavform.controllers.builtin import builtin_controller
from uavform.disturbances.record import TRACE_COLUMNS
from uavform.engine.loop import simulate
from uavform.engine.model import ReferenceModel
from uavform.figures.disturbances import plot_disturbances
from uavform.model.geometry import min_pair_distance, offsets_to_world
from uavform.output.folder import write_run_folder
from uavform.results.load import load_run
from uavform.results.report import render_report
from uavform.results.run import TRAJECTORY_COLUMNS
from uavform.vehicles.point_mass import LaggedPointMass
from uavform.world.spheres import Spheres

ONE: dict[str, Any] = {
    "formation.count": 1,
    "formation.v_shape": [[0.0, 0.0, 0.0]],
    "formation.single_file": [[0.0, 0.0, 0.0]],
}


def _open(over: dict[str, Any]) -> Scenario:
    return uavform.load_scenario("open-field", over)


# -- wind ---------------------------------------------------------------------------------------
def test_constant_wind_gives_the_closed_form_steady_offset() -> None:
    # Steady flight at v = v_l: u + c_d (w − v_l) = 0 with u = −K_p e, so e = c_d (w − v_l) / K_p
    # — for the continuous model and, since the update is exact at a fixed point, the discrete.
    c_d, w = 0.1, np.array([3.0, 10.0, -1.0])
    sc = _open(
        {
            **ONE,
            "simulation.duration": 30.0,
            "disturbances.wind.velocity": list(w),
            "disturbances.wind.drag": c_d,
        }
    )
    run = simulate(sc)
    v_l = run.leader_velocity[-1]
    assert np.allclose(v_l, [sc.leader.speed_ref, 0.0, 0.0])  # |e| < E_th: no slow-down
    e = run.position[-1, 0] - run.desired_position[-1, 0]
    np.testing.assert_allclose(e, c_d * (w - v_l) / sc.control.kp, rtol=0, atol=1e-7)
    assert run.disturbance is not None
    np.testing.assert_allclose(run.disturbance.wind_accel[-1, 0], c_d * (w - run.velocity[-1, 0]))


def test_gusts_have_the_gauss_markov_variance_and_correlation() -> None:
    sigma, T, c_d = 2.0, 0.05, 0.2
    sc = _open(
        {
            **ONE,
            "simulation.duration": 60.0,
            "disturbances.wind.gust": sigma,
            "disturbances.wind.gust_time": T,
            "disturbances.wind.drag": c_d,
        }
    )
    run = simulate(sc)
    assert run.disturbance is not None
    g = (run.disturbance.wind_accel[:, 0] / c_d + run.velocity[:, 0]).ravel(order="F")
    g = g.reshape(3, -1)  # per axis, time in order
    assert np.all(np.abs(g.std(axis=1) / sigma - 1.0) < 0.08)
    phi = np.exp(-sc.simulation.dt / T)
    lag1 = [np.corrcoef(a[:-1], a[1:])[0, 1] for a in g]
    np.testing.assert_allclose(lag1, phi, atol=0.03)


def test_the_leader_feels_no_wind() -> None:
    calm = simulate(_open({**ONE, "simulation.duration": 3.0, "leader.lambda_s": 0.0}))
    windy = simulate(calm.scenario.with_overrides({"disturbances.wind.velocity": [0, 30, 0]}))
    assert np.array_equal(calm.leader_position, windy.leader_position)
    assert not np.array_equal(calm.position, windy.position)


# -- link ---------------------------------------------------------------------------------------
def test_a_delay_shows_the_leader_where_it_was_tau_ago() -> None:
    tau = 0.2
    sc = _open({"simulation.duration": 4.0, "leader.lambda_s": 0.0, "disturbances.link.delay": tau})
    m = simulate(sc).metrics()
    # constant leader speed v_ref: its delayed position is v_ref τ behind, exactly
    assert m["max_leader_perception_error"] == pytest.approx(sc.leader.speed_ref * tau, abs=1e-9)
    assert m["max_perception_error"] == 0.0  # a UAV's own state is not delayed


def test_the_delay_is_rounded_to_whole_samples() -> None:
    sc = _open({"simulation.duration": 1.0, "disturbances.link.delay": 0.026})
    P = BatchParams.from_scenarios([sc])
    assert P.disturbances is not None and int(P.disturbances.delay_steps[0]) == 3


def test_loss_holds_the_last_message_and_is_off_at_zero() -> None:
    base = {"simulation.duration": 3.0, "leader.lambda_s": 0.0}
    kept = simulate(_open({**base, "disturbances.link.loss": 0.0})).metrics()
    assert kept["max_leader_perception_error"] == 0.0
    lossy = simulate(_open({**base, "disturbances.link.loss": 0.5})).metrics()
    # a held message is at least one sample old: v_ref Δt behind, never more than a few
    step = 25.0 * 0.01
    assert lossy["max_leader_perception_error"] >= step - 1e-9
    assert lossy["max_leader_perception_error"] <= 30 * step


# -- actuator lag -------------------------------------------------------------------------------
def test_actuator_lag_tends_to_the_plain_run_as_tau_goes_to_zero() -> None:
    base = uavform.load_scenario("paper", {"simulation.duration": 8.0})
    ref = simulate(base)
    errors = []
    for tau in (0.05, 0.01, 0.002, 1e-4):
        lagged = simulate(base.with_overrides({"disturbances.actuator.lag": tau}))
        errors.append(float(np.abs(lagged.position - ref.position).max()))
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 1e-6


def test_actuator_lag_is_the_exact_first_order_response() -> None:
    tau = 0.3
    run = simulate(_open({**ONE, "simulation.duration": 2.0, "disturbances.actuator.lag": tau}))
    assert run.disturbance is not None
    a, u = run.disturbance.applied_accel[:, 0], run.command[:, 0]
    alpha = 1.0 - np.exp(-run.scenario.simulation.dt / tau)
    np.testing.assert_allclose(a[0], alpha * u[0], rtol=1e-12)  # a(−1) = 0
    np.testing.assert_allclose(a[1:], alpha * u[1:] + (1 - alpha) * a[:-1], rtol=1e-12, atol=1e-12)


# -- the failed UAV -----------------------------------------------------------------------------
def _failure(mode: str) -> Run:
    return simulate(
        uavform.load_scenario(
            "paper",
            {
                "simulation.duration": 9.0,
                "disturbances.failure.uav": 2,
                "disturbances.failure.time": 2.5,
                "disturbances.failure.mode": mode,
            },
        )
    )


def test_a_held_uav_flies_on_at_constant_velocity_and_still_counts_for_separation() -> None:
    run = _failure("hold")
    k_f = 250
    assert run.disturbance is not None
    assert not run.disturbance.failed[:k_f].any() and run.disturbance.failed[k_f:, 2].all()
    v = run.velocity[k_f:, 2]
    assert np.array_equal(v, np.broadcast_to(v[0], v.shape))
    drift = run.position[k_f:, 2] - run.position[k_f, 2]
    steps = np.arange(len(v))[:, None] * run.scenario.simulation.dt
    np.testing.assert_allclose(drift, steps * v[0], rtol=1e-12, atol=1e-9)
    assert np.all(run.command[k_f:, 2] == 0.0)
    m = run.metrics()
    assert m["min_separation"] == pytest.approx(float(np.nanmin(min_pair_distance(run.position))))
    assert m["failed_uav"] == 2 and m["failure_time"] == pytest.approx(2.5)


def test_a_removed_uav_stays_put_and_leaves_every_measure() -> None:
    run = _failure("remove")
    k_f = 250
    frozen = run.position[k_f:, 2]
    assert np.array_equal(frozen, np.broadcast_to(frozen[0], frozen.shape))
    others = np.ones(5, dtype=bool)
    others[2] = False
    sep = np.concatenate(
        (min_pair_distance(run.position[:k_f]), min_pair_distance(run.position[k_f:, others]))
    )
    assert run.metrics()["min_separation"] == pytest.approx(float(sep.min()))


def test_the_others_are_pushed_away_from_a_held_uav_but_not_from_a_removed_one() -> None:
    # Two UAVs 5 m apart (inside d_col = 8 m); UAV 1 has failed from the first sample.
    over = {
        "formation.count": 2,
        "formation.v_shape": [[0.0, 0.0, 0.0], [0.0, -5.0, 0.0]],
        "formation.single_file": [[0.0, 0.0, 0.0], [-15.0, 0.0, 0.0]],
        "disturbances.failure.uav": 1,
        "disturbances.failure.time": 0.0,
    }
    pushes = {}
    for mode in ("hold", "remove"):
        sc = _open({**over, "disturbances.failure.mode": mode})
        P = BatchParams.from_scenarios([sc])
        p = P.start[:, None, :] + offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u)
        v = np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], p.shape).copy()
        model = ReferenceModel(
            P, Spheres.from_params(P), builtin_controller(P), LaggedPointMass(), 0
        )
        model.reset([sc])
        s = model.sample(0, p, v, P.start.copy()).sample
        assert np.all(s.command[0, 1] == 0.0)  # the failed UAV gets no command
        pushes[mode] = s.command[0, 0, 1]  # lateral (+y = away from UAV 1)
    k_col, d = 350.0, 5.0
    assert pushes["hold"] - pushes["remove"] == pytest.approx(k_col * (1 / d - 1 / 8.0) / d**2)


# -- recording, run folder, figure --------------------------------------------------------------
def test_the_trace_is_saved_as_extra_columns_and_read_back_exactly(tmp_path: Path) -> None:
    sc = uavform.load_scenario(
        "paper",
        {
            "simulation.duration": 2.0,
            "disturbances.noise.position": 0.4,
            "disturbances.wind.gust": 1.0,
        },
    )
    run = simulate(sc)
    folder = write_run_folder(run, Path(tmp_path / "run"), figures=False)
    names = pq.read_schema(folder / "trajectory.parquet").names
    assert names == list(TRAJECTORY_COLUMNS) + list(TRACE_COLUMNS)
    back = load_run(folder)
    assert back.scenario == sc and back.disturbance is not None and run.disturbance is not None
    for name in (
        "perceived_position",
        "perceived_velocity",
        "wind_accel",
        "applied_accel",
        "failed",
        "perceived_separation",
    ):
        x, y = getattr(run.disturbance, name), getattr(back.disturbance, name)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), name
    assert back.metrics()["perceived_min_separation"] == run.metrics()["perceived_min_separation"]
    plain = simulate(uavform.load_scenario("paper", {"simulation.duration": 1.0}))
    folder = write_run_folder(plain, Path(tmp_path / "plain"), figures=False)
    assert pq.read_schema(folder / "trajectory.parquet").names == list(TRAJECTORY_COLUMNS)
    assert load_run(folder).disturbance is None


def test_the_disturbance_figure_draws_true_and_perceived_separation() -> None:
    run = simulate(
        uavform.load_scenario(
            "paper", {"simulation.duration": 2.0, "disturbances.noise.position": 0.5}
        )
    )
    axes = plot_disturbances(run)
    assert len(axes) == 4
    lines = {ln.get_label(): ln for ln in axes[0].get_lines()}
    assert run.disturbance is not None
    np.testing.assert_array_equal(
        lines["as the controllers saw it"].get_ydata(), run.disturbance.perceived_separation
    )
    report = render_report(run, run.metrics())
    assert "figures/disturbances.png" in report and "perceived_min_separation" in report
    with pytest.raises(ValueError, match="no disturbance"):
        plot_disturbances(simulate(uavform.load_scenario("paper", {"simulation.duration": 0.5})))


# -- scenario rules -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("key", "value", "rule"),
    [
        ("disturbances.noise.position", -0.1, "must be >= 0"),
        ("disturbances.link.loss", 1.0, "must be < 1"),
        ("disturbances.wind.gust_time", 0.0, "must be > 0"),
        ("disturbances.failure.mode", "explode", "hold"),
        ("disturbances.wind.speed", 3.0, "unknown key"),
        ("disturbances.failure.uav", 5, "must be < formation.count (5)"),
        ("disturbances.link.delay", 40.0, "must be <= simulation.duration (32)"),
    ],
)
def test_bad_disturbance_values_are_refused_naming_the_field(key: str, value: Any, rule: str):
    with pytest.raises(ScenarioError) as err:
        uavform.load_scenario("paper", {key: value})
    line = str(err.value)
    assert key in line and rule in line


def test_disturbances_round_trip_through_toml(tmp_path: Path) -> None:
    sc = uavform.load_scenario(
        "paper",
        {"disturbances.wind.velocity": [1.0, 2.0, 0.0], "disturbances.failure.mode": "remove"},
    )
    path = tmp_path / "s.toml"
    path.write_text(uavform.dump_scenario(sc), encoding="utf-8")
    assert uavform.load_scenario(path) == sc
