"""Whole runs among shapes on the reference path: the corridor switches the formation exactly
while its walls are in the window, a single wall does not, and moving obstacles are measured
where they are."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import uavform
from uavform.config.scenario import Scenario
from uavform.results.metrics import compute_metrics
from uavform.results.series import clearance_of


def _walls(*ys: float, x0: float = 200.0, x1: float = 600.0) -> list[dict[str, Any]]:
    return [
        {"shape": "wall", "points": [[x0, y], [x1, y]], "thickness": 4.0, "bottom": 0.0,
         "top": 60.0}
        for y in ys
    ]  # fmt: skip


def _scenario(obstacles: list[dict[str, Any]], duration: float = 36.0) -> Scenario:
    base = uavform.load_scenario("open-field")
    return base.with_overrides({"simulation.duration": duration, "obstacles": obstacles})


def test_a_corridor_is_flown_in_single_file_exactly_while_its_walls_are_in_the_window() -> None:
    sc = _scenario(_walls(25.0, -25.0))
    run = uavform.simulate(sc, backend="numpy")
    x = run.leader_position[:, 0]
    reach = sc.detection.range
    expected = (x >= 200.0 - reach) & (x < 600.0)
    near_edge = (np.abs(x - (200.0 - reach)) < 1e-9) | (np.abs(x - 600.0) < 1e-9)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(run.mode[~near_edge].astype(bool), expected[~near_edge])
    summary = run.metrics()
    assert summary["obstacle_contacts"] == 0
    assert len(summary["single_file_windows"]) == 1


def test_a_single_wall_beside_the_route_keeps_the_v() -> None:
    run = uavform.simulate(_scenario(_walls(25.0), duration=20.0), backend="numpy")
    assert not run.mode.any()


def test_moving_obstacles_are_measured_where_they_are() -> None:
    """The engine measures clearance at each sample's time; recomputing it from the saved run
    (positions and times) gives the same numbers, and a crossing sphere passes in front."""
    crossing = {"center": [300.0, -150.0, 20.0], "radius": 6.0, "velocity": [0.0, 12.0, 0.0]}
    sc = _scenario([crossing], duration=20.0)
    run = uavform.simulate(sc, backend="numpy")
    live = run.metrics()
    again = compute_metrics(run)
    assert again["min_obstacle_clearance"] == pytest.approx(
        live["min_obstacle_clearance"], abs=1e-9
    )
    # the obstacle is where c0 + v t says, at every recorded sample
    centres = np.array(crossing["center"]) + np.outer(run.t, crossing["velocity"])
    by_hand = np.linalg.norm(run.position - centres[:, None, :], axis=-1) - 6.0
    np.testing.assert_allclose(clearance_of(run.position, sc, run.t), by_hand, atol=1e-9)
    assert by_hand.min() == pytest.approx(live["min_obstacle_clearance"], abs=1e-9)
