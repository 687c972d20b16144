"""Measures of a run (SPEC §3) on small hand-made arrays whose answers are worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavform import Run, Scenario
from uavform.metrics import (
    clearance_series,
    compute_metrics,
    mode_windows,
    position_errors,
    separation_series,
    settle_time,
    velocity_errors,
)

T = np.arange(6) * 0.5  # 0, 0.5, …, 2.5 s


# -- mode windows ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mode", "windows"),
    [
        ([0, 0, 0, 0, 0, 0], []),
        ([0, 1, 1, 0, 0, 0], [[0.5, 1.5]]),
        ([0, 1, 0, 1, 1, 0], [[0.5, 1.0], [1.5, 2.5]]),
        ([1, 1, 0, 0, 0, 0], [[0.0, 1.0]]),
        ([0, 0, 0, 0, 1, 1], [[2.0, 2.5]]),
        ([1, 1, 1, 1, 1, 1], [[0.0, 2.5]]),
        ([0, 0, 0, 0, 0, 1], [[2.5, 2.5]]),
    ],
    ids=["never", "one", "two", "from-start", "to-end", "always", "last-sample-only"],
)
def test_mode_windows(mode: list[int], windows: list[list[float]]) -> None:
    assert mode_windows(T, np.array(mode, dtype=bool)) == windows


# -- settle time -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("errors", "expected"),
    [
        ([[0.1, 0.2]] * 6, 0.0),
        ([[3.0, 0.1], [2.0, 0.1], [0.5, 1.5], [0.5, 0.5], [0.2, 0.2], [0.1, 0.1]], 1.5),
        ([[3.0, 0.1], [0.5, 0.1], [0.5, 0.1], [1.0, 0.1], [0.2, 0.2], [0.1, 0.1]], 2.0),
        ([[0.1, 0.1]] * 5 + [[0.1, 2.0]], math.inf),
    ],
    ids=["always-settled", "settles", "re-excursion-at-tol", "never"],
)
def test_settle_time(errors: list, expected: float) -> None:
    assert settle_time(T, np.array(errors), 1.0) == expected


# -- a hand-made run ---------------------------------------------------------------------------
def _scenario(count: int, obstacles: list | None = None) -> Scenario:
    v_shape = [[0.0, 0.0, 0.0], [-15.0, 15.0, 0.0], [-15.0, -15.0, 0.0]][:count]
    single = [[0.0, 0.0, 0.0], [-15.0, 0.0, 0.0], [-30.0, 0.0, 0.0]][:count]
    return Scenario.model_validate(
        {
            "simulation": {"duration": 1.0, "dt": 0.5},
            "formation": {"count": count, "v_shape": v_shape, "single_file": single},
            "obstacles": obstacles or [],
        }
    )


def _run(sc: Scenario, position: np.ndarray, **arrays: np.ndarray) -> Run:
    n_t, n = position.shape[:2]
    zeros = np.zeros((n_t, n, 3))
    return Run(
        scenario=sc,
        t=np.arange(n_t) * sc.simulation.dt,
        position=position,
        velocity=arrays.get("velocity", zeros + np.array([20.0, 0.0, 0.0])),
        command=arrays.get("command", zeros),
        offset=arrays.get("offset", zeros),
        leader_position=arrays.get("leader_position", np.zeros((n_t, 3))),
        leader_velocity=arrays.get("leader_velocity", np.tile([20.0, 0.0, 0.0], (n_t, 1))),
        mode=arrays.get("mode", np.zeros(n_t, dtype=bool)),
        centre_error=np.zeros(n_t),
    )


# positions of 3 UAVs over 3 samples; pairwise distances worked out by hand
P = np.array(
    [
        [[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 10.0, 0.0]],  # 5, 10, √(9+36)=6.708
        [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 7.0]],  # 2, 7, √53
        [[1.0, 1.0, 1.0], [1.0, 1.0, 9.0], [1.0, 13.0, 1.0]],  # 8, 12, √208
    ]
)


def test_separation_series_by_hand() -> None:
    np.testing.assert_allclose(separation_series(_run(_scenario(3), P)), [5.0, 2.0, 8.0])


def test_separation_of_a_single_uav_is_nan() -> None:
    sep = separation_series(_run(_scenario(1), P[:, :1]))
    assert sep.shape == (3,) and np.all(np.isnan(sep))


def test_clearance_series_by_hand() -> None:
    sc = _scenario(3, [{"center": [100.0, 0.0, 0.0], "radius": 5.0},
                       {"center": [0.0, 20.0, 0.0], "radius": 2.0}])  # fmt: skip
    clear = clearance_series(_run(sc, P))
    assert clear.shape == (3, 3)
    # UAV 2 at sample 0: (0, 10, 0) is 10 m from (0, 20, 0), 8 m from its surface
    assert clear[0, 2] == pytest.approx(8.0)
    # UAV 0 at sample 0: 20 − 2 = 18 (nearer than 100 − 5 = 95)
    assert clear[0, 0] == pytest.approx(18.0)
    assert np.all(np.isinf(clearance_series(_run(_scenario(3), P))))


def test_tracking_errors_by_hand() -> None:
    sc = _scenario(3)
    offset = np.zeros_like(P)
    offset[:, 1] = [3.0, 0.0, 0.0]
    leader = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    vel = np.zeros_like(P) + np.array([20.0, 0.0, 0.0])
    vel[1, 2] = [23.0, 4.0, 0.0]
    run = _run(sc, P, offset=offset, leader_position=leader, velocity=vel)
    pos_err = position_errors(run)
    assert pos_err.shape == (3, 3)
    # UAV 1, sample 0: desired (3, 0, 0), actual (3, 4, 0) → 4
    assert pos_err[0, 1] == pytest.approx(4.0)
    # UAV 2, sample 1: desired (0, 0, 1), actual (0, 0, 7) → 6
    assert pos_err[1, 2] == pytest.approx(6.0)
    vel_err = velocity_errors(run)
    assert vel_err[1, 2] == pytest.approx(5.0)
    assert np.count_nonzero(vel_err) == 1


def test_compute_metrics_by_hand() -> None:
    sc = _scenario(3, [{"center": [0.0, 0.0, -5.0], "radius": 4.0}])
    command = np.zeros_like(P)
    command[0, 0] = [3.0, 4.0, 0.0]  # ‖u‖ = 5
    command[2, 1] = [0.0, 0.0, -13.0]  # ‖u‖ = 13
    vel = np.zeros_like(P) + np.array([20.0, 0.0, 0.0])
    vel[1, 0] = [10.0, 0.0, 0.0]
    vel[2, 2] = [0.0, 0.0, 40.0]
    mode = np.array([False, True, False])
    m = compute_metrics(_run(sc, P, command=command, velocity=vel, mode=mode))
    assert m["mean_control_accel"] == pytest.approx(18.0 / 9.0)
    assert m["speed_min"] == 10.0 and m["speed_max"] == 40.0
    assert m["initial_min_separation"] == pytest.approx(5.0)
    assert m["min_separation"] == pytest.approx(2.0)
    # UAV 0 sits 5 m from the centre (surface 1 m) at samples 0–1; (1, 1, 1) is √38 − 4
    assert m["min_obstacle_clearance"] == pytest.approx(1.0)
    assert m["obstacle_contacts"] == 0
    assert m["single_file_fraction"] == pytest.approx(1.0 / 3.0)
    assert m["v_shape_fraction"] == pytest.approx(2.0 / 3.0)
    assert m["single_file_windows"] == [[0.5, 1.0]]
    assert m["mode_switches"] == 2
    assert (m["steps"], m["dt"], m["duration"]) == (2, 0.5, 1.0)


def test_obstacle_contacts_count_samples_at_or_inside_the_surface() -> None:
    sc = _scenario(3, [{"center": [0.0, 0.0, -5.0], "radius": 4.0}])
    p = P.copy()
    p[1, 0] = [0.0, 0.0, -1.0]  # on the surface: clearance 0 counts as contact
    p[2, 1] = [0.0, 0.0, -5.0]  # at the centre
    m = compute_metrics(_run(sc, p))
    assert m["obstacle_contacts"] == 2
    assert m["min_obstacle_clearance"] == pytest.approx(-4.0)
