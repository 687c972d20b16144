"""Detection along a route: a straight route gives the straight rule, a turn into a narrow
street is recognised before the turn, and a corridor the route turns away from is not."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import obstacle_adapter
from uavform.model.route import RoutePath
from uavform.model.route_detection import route_sides as batch_sides
from uavform.model.shapes import window_sides

REACH, LATERAL = 75.0, 40.0


def _parts(*entries: dict) -> tuple[np.ndarray, ...]:
    obs = ObstacleParams.from_lists([[obstacle_adapter.validate_python(e) for e in entries]])
    real = obs.part_mask[0]
    return obs.center[0][real], obs.radius[0][real], obs.half[0][real], obs.axis[0][real]


def _wall(p0: list[float], p1: list[float]) -> dict:
    return {"shape": "wall", "points": [p0, p1], "thickness": 2.0, "bottom": 0.0, "top": 60.0}


def route_sides(
    path: RoutePath, progress: float, leader: np.ndarray, parts: tuple, reach: float,
    lateral: float,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """One member's parts against its route (the leader is on the route at ``progress``)."""
    np.testing.assert_allclose(path.position(np.array(progress)), leader, atol=1e-9)
    left, right = batch_sides(
        path.batch, np.array([progress]), tuple(a[None] for a in parts), np.array([reach]),
        np.array([lateral]),
    )  # fmt: skip
    return left[0], right[0]


def _flag(left: np.ndarray, right: np.ndarray) -> bool:
    return bool(left.any() and right.any())


@settings(max_examples=80, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.floats(-50.0, 250.0), st.integers(0, 2**31 - 1))
def test_on_a_straight_route_it_is_the_straight_rule(psi: float, along: float, seed: int) -> None:
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    start = np.array([5.0, -3.0, 20.0])
    path = RoutePath.through(np.array([start, start + 600.0 * d]), 30.0)
    leader = start + along * d
    rng = np.random.default_rng(seed)
    entries = []
    for _ in range(6):
        c = leader + rng.uniform(-120.0, 120.0, 3) * [1, 1, 0.2]
        kind = rng.integers(4)
        if kind == 0:
            entries.append({"center": list(c), "radius": float(rng.uniform(2, 20))})
        elif kind == 1:
            entries.append({"shape": "cylinder", "center": list(c), "radius": 4.0, "height": 50.0})
        elif kind == 2:
            entries.append({"shape": "box", "center": list(c), "size": [30.0, 12.0, 40.0],
                            "yaw": float(rng.uniform(0, 180))})  # fmt: skip
        else:
            entries.append(_wall(list(c[:2]), list(c[:2] + rng.uniform(-80, 80, 2))))
    parts = _parts(*entries)
    left, right = route_sides(path, along, leader, parts, REACH, LATERAL)
    frame = (d[None], np.array([[-d[1], d[0], 0.0]]))
    rel = parts[0] - leader
    l0, r0 = window_sides(
        rel @ frame[0][0], rel @ frame[1][0], rel[:, 2], parts[1:], (frame[0], frame[1]),
        np.full(len(rel), REACH), np.full(len(rel), LATERAL),
    )  # fmt: skip
    assert (left.tolist(), right.tolist()) == (l0.tolist(), r0.tolist())


def test_a_turn_into_a_narrow_street_is_seen_before_the_turn() -> None:
    """East to (300, 0), then north (r = 30 m: the turn starts at x = 270); a street 30 m wide
    runs north from y = 30. At (250, 0) the leader still flies east."""
    path = RoutePath.through(np.array([[0.0, 0, 20], [300.0, 0, 20], [300.0, 400, 20]]), 30.0)
    street = _parts(_wall([285.0, 30.0], [285.0, 300.0]), _wall([315.0, 30.0], [315.0, 300.0]))
    leader = np.array([250.0, 0.0, 20.0])
    assert _flag(*route_sides(path, 250.0, leader, street, REACH, LATERAL))
    # the straight rule, looking east, sees both walls on its left: no flag
    d_f, d_r = np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    rel = street[0] - leader
    left, right = window_sides(rel[:, 0], rel[:, 1], rel[:, 2], street[1:], (d_f, d_r),
                               np.full(2, REACH), np.full(2, LATERAL))  # fmt: skip
    assert left.all() and not right.any()
    # too far back along the route to see it: the street begins 67 m ahead of x = 250
    assert not _flag(*route_sides(path, 240.0, np.array([240.0, 0, 20]), street, REACH, LATERAL))


def test_a_corridor_the_route_turns_away_from_is_not_a_restriction() -> None:
    path = RoutePath.through(np.array([[0.0, 0, 20], [300.0, 0, 20], [300.0, 400, 20]]), 30.0)
    ahead = _parts(_wall([320.0, 15.0], [500.0, 15.0]), _wall([320.0, -15.0], [500.0, -15.0]))
    leader = np.array([250.0, 0.0, 20.0])
    left, right = route_sides(path, 250.0, leader, ahead, REACH, LATERAL)
    assert not _flag(left, right) and not left.any()  # both lie right of the turning route
    # a straight route through the same corridor is restricted there
    straight = RoutePath.through(np.array([[0.0, 0, 20], [600.0, 0, 20]]), 30.0)
    assert _flag(*route_sides(straight, 250.0, leader, ahead, REACH, LATERAL))
