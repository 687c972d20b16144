"""The built-ins with obstacles other than spheres at rest — a street, a walled corridor, a
forest of poles, crossing traffic — load, and a run of each behaves as its description says.

Expected switching times come from the geometry written in each file: the flag (eqs. 4-5,
docs/model.md "Obstacle shapes") rises when the first obstacle pair's near end comes within
``R_det`` ahead of the leader, who flies at ``speed_ref`` until the formation deforms.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import uavform
from uavform import Run
from uavform.config.obstacles import BoxObstacle, CylinderObstacle, SphereObstacle, WallObstacle

SHAPED = ("urban-street", "walled-corridor", "pole-forest", "crossing-traffic")


@functools.cache
def _run(name: str) -> Run:
    return uavform.simulate(uavform.load_scenario(name), backend="numpy")


@pytest.fixture(params=SHAPED)
def run(request: pytest.FixtureRequest) -> Run:
    return _run(request.param)


def test_they_are_listed_with_a_description() -> None:
    listed = uavform.builtin_scenarios()
    for name in SHAPED:
        assert listed[name]


def test_each_keeps_clear_and_ends_in_the_v(run: Run) -> None:
    m = run.metrics()
    assert m["obstacle_contacts"] == 0 and m["min_obstacle_clearance"] > 0.0
    assert m["separation_violations"] == 0
    assert not run.mode[-1]  # back in the V at the end
    assert m["final_position_error_max"] < 0.1  # m: settled in its slots


def _window(run: Run, front: float) -> tuple[float, float]:
    sc = run.scenario
    (window,) = run.metrics()["single_file_windows"]  # exactly one
    rise = (front - sc.detection.range) / sc.leader.speed_ref
    assert window[0] == pytest.approx(rise, abs=2 * sc.simulation.dt)
    return window[0], window[1]


def test_the_street_is_flown_in_single_file() -> None:
    run = _run("urban-street")
    boxes = run.scenario.obstacles
    assert all(isinstance(b, BoxObstacle) for b in boxes)
    left = min(b.center[1] - b.size[1] / 2 for b in boxes if b.center[1] > 0)  # type: ignore[union-attr]
    right = max(b.center[1] + b.size[1] / 2 for b in boxes if b.center[1] < 0)  # type: ignore[union-attr]
    span = np.ptp([o[1] for o in run.scenario.formation.v_shape])
    assert left - right < span  # the street is narrower than the V
    front = min(b.center[0] - b.size[0] / 2 for b in boxes)  # type: ignore[union-attr]
    back = max(b.center[0] + b.size[0] / 2 for b in boxes)  # type: ignore[union-attr]
    _, fall = _window(run, front)
    assert fall >= back / run.scenario.leader.speed_ref  # not before the leader leaves it
    inside = (run.leader_position[:, 0] > front) & (run.leader_position[:, 0] < back)
    assert run.mode[inside].all()  # single file the whole way down the street


def test_the_corridor_is_flown_in_single_file() -> None:
    run = _run("walled-corridor")
    walls = run.scenario.obstacles
    assert len(walls) == 2 and all(isinstance(w, WallObstacle) for w in walls)
    xs = [p[0] for w in walls for p in w.points]  # type: ignore[union-attr]
    file_length = -min(o[0] for o in run.scenario.formation.single_file)
    assert max(xs) - min(xs) > file_length  # longer than the single file
    _, fall = _window(run, min(xs))
    assert fall >= max(xs) / run.scenario.leader.speed_ref
    inside = (run.leader_position[:, 0] > min(xs)) & (run.leader_position[:, 0] < max(xs))
    assert run.mode[inside].all()


def test_the_pole_forest_switches_between_close_pairs() -> None:
    run = _run("pole-forest")
    assert all(isinstance(o, CylinderObstacle) for o in run.scenario.obstacles)
    m = run.metrics()
    assert m["single_file_windows"] and m["v_shape_fraction"] > 0.5


def test_the_crossing_obstacle_crosses_ahead_of_the_leader() -> None:
    run = _run("crossing-traffic")
    (ob,) = run.scenario.obstacles
    assert isinstance(ob, SphereObstacle)
    v = np.array(ob.velocity)
    heading = np.array(run.scenario.leader.heading)
    assert v @ heading == 0.0 and np.linalg.norm(v) > 0  # across the route
    t_cross = -ob.center[1] / v[1]  # its centre on the route (y = 0)
    k = int(np.argmin(np.abs(run.t - t_cross)))
    ahead = ob.center[0] - run.leader_position[k, 0]
    assert ahead > ob.radius  # the leader is still before it
    m = run.metrics()
    assert m["v_shape_fraction"] == 1.0  # one side blocked at a time: the V is kept
