"""The obstacle generators beyond spheres: each layout obeys its field's rules, checked with
closed-form distances written here (not the library's), in the leader frame of several
headings; the sphere forest keeps its documented draw order; layouts repeat per seed."""

from __future__ import annotations

import itertools
import math
import tomllib
from typing import Any

import numpy as np
import pytest

from uavform import dump_scenario
from uavform.config.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    SphereObstacle,
    WallObstacle,
)
from uavform.config.scenario import Scenario
from uavform.sweep.generators import (
    Canyon,
    Crossing,
    Forest,
    Gap,
    GeneratorError,
    Urban,
    generate_obstacles,
)

TOL = 1e-9
HEADINGS = [(1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (-1.0, 0.0, 0.0)]


def _scenario(heading: tuple[float, float, float]) -> Scenario:
    return Scenario().with_overrides(
        {"leader.heading": list(heading), "leader.start": [5.0, -3.0, 30.0]}
    )


def _frame(sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    fx, fy, _ = sc.leader.heading
    return np.array(sc.leader.start), np.array([fx, fy]), np.array([-fy, fx])


def _local(sc: Scenario, xy: Any) -> tuple[float, float]:
    """(forward, left) m of a world (x, y)."""
    start, d_f, d_r = _frame(sc)
    rel = np.asarray(xy[:2], dtype=float) - start[:2]
    return float(rel @ d_f), float(rel @ d_r)


def _in(value: float, pair: tuple[float, float]) -> bool:
    return pair[0] - TOL <= value <= pair[1] + TOL


def _segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Horizontal distance m ``(N,)`` from points ``p`` ``(N, 2)`` to segment ``a b``."""
    ab = b - a
    t = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1))


def _outside(horizontal: np.ndarray, z: np.ndarray, bottom: float, top: float) -> np.ndarray:
    """Distance m to a vertical prism from a horizontal distance to its cross-section and
    the heights (exact outside; points inside give 0)."""
    dz = np.maximum(np.maximum(bottom - z, z - top), 0.0)
    return np.asarray(np.hypot(np.maximum(horizontal, 0.0), dz))


def _distance(ob: Any, points: np.ndarray) -> np.ndarray:
    """Closed-form distance m ``(N,)`` of ``points`` ``(N, 3)`` to an obstacle, 0 inside."""
    p, z = points[:, :2], points[:, 2]
    if isinstance(ob, SphereObstacle):
        return np.maximum(np.linalg.norm(points - np.array(ob.center), axis=1) - ob.radius, 0.0)
    if isinstance(ob, CylinderObstacle):
        rho = np.linalg.norm(p - np.array(ob.center[:2]), axis=1) - ob.radius
        return _outside(rho, z, ob.center[2] - ob.height / 2, ob.center[2] + ob.height / 2)
    if isinstance(ob, BoxObstacle):
        psi = math.radians(ob.yaw)
        u, v = np.array([math.cos(psi), math.sin(psi)]), np.array([-math.sin(psi), math.cos(psi)])
        rel = p - np.array(ob.center[:2])
        q = np.abs(np.stack([rel @ u, rel @ v], axis=1)) - np.array(ob.size[:2]) / 2
        horizontal = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        lz = ob.size[2] / 2
        return _outside(horizontal, z, ob.center[2] - lz, ob.center[2] + lz)
    assert isinstance(ob, WallObstacle)
    pts = np.array(ob.points)
    horizontal = np.min([_segment(p, a, b) for a, b in itertools.pairwise(pts)], axis=0)
    return _outside(horizontal - ob.thickness / 2, z, ob.bottom, ob.top)


def _clear_of_starts(sc: Scenario, obs: list[Any], margin: float) -> None:
    starts = np.asarray(sc.start_positions())
    for ob in obs:
        assert _distance(ob, starts).min() >= margin - TOL


def _valid(sc: Scenario, obs: list[Any]) -> None:
    Scenario.model_validate(
        {**tomllib.loads(dump_scenario(sc)), "obstacles": [o.model_dump() for o in obs]}
    )


def _draws(field: Any, sc: Scenario, seed: int = 0, n: int = 15) -> list[list[Any]]:
    rng = np.random.default_rng(seed)
    return [generate_obstacles(field, sc, rng) for _ in range(n)]


# -- forest of cylinders ---------------------------------------------------------------------
@pytest.mark.parametrize("heading", HEADINGS)
def test_cylinder_forest_stands_on_the_ground_in_its_region(
    heading: tuple[float, float, float],
) -> None:
    field = Forest(
        generator="forest", shape="cylinder", count=(4, 9), radius=(1.0, 4.0), margin=6.0,
        height=(25.0, 45.0), min_gap=3.0, region=((-40.0, -40.0), (200.0, 40.0)),
    )  # fmt: skip
    sc = _scenario(heading)
    (f0, l0), (f1, l1) = field.region
    for obs in _draws(field, sc):
        assert 4 <= len(obs) <= 9
        for o in obs:
            assert isinstance(o, CylinderObstacle)
            assert _in(o.radius, field.radius) and _in(o.height, (25.0, 45.0))
            assert o.center[2] == pytest.approx(o.height / 2, abs=TOL)  # base on z = 0
            f, left = _local(sc, o.center)
            assert _in(f, (f0, f1)) and _in(left, (l0, l1))
        for i, a in enumerate(obs):
            for b in obs[:i]:
                gap = math.dist(a.center[:2], b.center[:2]) - a.radius - b.radius
                assert gap >= 3.0 - TOL
        _clear_of_starts(sc, obs, 6.0)
        _valid(sc, obs)


def test_forests_draw_in_the_documented_order() -> None:
    """Without min_gap and margin every first draw is kept, so the layout is the stream read
    in the order docs/sweeps.md gives: the count, then per obstacle radius, forward, left,
    and ``up`` (sphere) or height (cylinder)."""
    sc = _scenario((0.6, 0.8, 0.0))
    start, d_f, d_r = _frame(sc)
    region = ((100.0, -30.0), (300.0, 30.0))
    for shape in ("sphere", "cylinder"):
        kw: dict[str, Any] = {"up": (-2.0, 3.0)} if shape == "sphere" else {"height": (30.0, 50.0)}
        field = Forest(
            generator="forest", shape=shape, count=(3, 8), region=region, margin=0.0, **kw
        )
        obs = generate_obstacles(field, sc, np.random.default_rng(42))
        rng = np.random.default_rng(42)
        n = int(rng.integers(3, 9))
        assert len(obs) == n
        for o in obs:
            r, f, left = rng.uniform(3.0, 8.0), rng.uniform(100.0, 300.0), rng.uniform(-30.0, 30.0)
            xy = start[:2] + f * d_f + left * d_r
            assert o.radius == r and o.center[:2] == pytest.approx(tuple(xy), abs=1e-12)
            if shape == "sphere":
                assert o.center[2] == pytest.approx(30.0 + rng.uniform(-2.0, 3.0), abs=1e-12)
            else:
                assert isinstance(o, CylinderObstacle) and o.height == rng.uniform(30.0, 50.0)


# -- gap in a wall ---------------------------------------------------------------------------
@pytest.mark.parametrize("heading", HEADINGS)
def test_wall_gates_leave_their_width_across_the_route(heading: tuple[float, float, float]) -> None:
    field = Gap(
        generator="gap", shape="wall", count=(1, 3), width=(8.0, 14.0), thickness=(1.0, 3.0),
        span=(30.0, 60.0), height=(35.0, 50.0), region=((40.0, -10.0), (300.0, 10.0)),
    )  # fmt: skip
    sc = _scenario(heading)
    for obs in _draws(field, sc):
        assert len(obs) % 2 == 0 and 2 <= len(obs) <= 6
        for a, b in zip(obs[::2], obs[1::2], strict=True):  # one gate: left wall, right wall
            assert isinstance(a, WallObstacle) and isinstance(b, WallObstacle)
            assert a.thickness == b.thickness and a.top == b.top and a.bottom == b.bottom == 0.0
            assert _in(a.thickness, (1.0, 3.0)) and _in(a.top, (35.0, 50.0))
            (fa0, la0), (fa1, la1) = (_local(sc, p) for p in a.points)
            (fb0, lb0), (fb1, lb1) = (_local(sc, p) for p in b.points)
            assert fa0 == pytest.approx(fa1) == pytest.approx(fb0) == pytest.approx(fb1)
            assert _in(fa0, (40.0, 300.0))
            assert la1 > la0 and lb1 < lb0  # each runs outwards from the gap
            assert _in(la1 - la0, (30.0, 60.0)) and la1 - la0 == pytest.approx(lb0 - lb1)
            free = (la0 - lb0) - a.thickness  # between the round inner ends
            assert _in(free, (8.0, 14.0))
            assert _in((la0 + lb0) / 2, (-10.0, 10.0))
        _clear_of_starts(sc, obs, field.margin)
        _valid(sc, obs)


# -- urban -----------------------------------------------------------------------------------
@pytest.mark.parametrize("orientation", ["along", "across"])
@pytest.mark.parametrize("heading", HEADINGS)
def test_urban_grid_has_its_streets_and_blocks(
    heading: tuple[float, float, float], orientation: str
) -> None:
    field = Urban(
        generator="urban", blocks=(2, 4), rows=(1, 2), block=(60.0, 90.0), depth=(20.0, 40.0),
        orientation=orientation, street=(15.0, 25.0), height=(20.0, 70.0),  # type: ignore[arg-type]
        start=(60.0, 90.0), offset=(-3.0, 3.0),
    )  # fmt: skip
    along, across = ((60.0, 90.0), (20.0, 40.0))[:: 1 if orientation == "along" else -1]
    sc = _scenario(heading)
    yaw = math.degrees(math.atan2(heading[1], heading[0]))
    for obs in _draws(field, sc):
        boxes = []
        for o in obs:
            assert isinstance(o, BoxObstacle) and o.yaw == pytest.approx(yaw)
            lx, ly, lz = o.size
            assert _in(lx, along) and _in(ly, across) and _in(lz, (20.0, 70.0))
            assert o.center[2] == pytest.approx(lz / 2)
            f, left = _local(sc, o.center)
            boxes.append((f - lx / 2, f + lx / 2, left - ly / 2, left + ly / 2))
        fronts = sorted({round(b[0], 6) for b in boxes})
        backs = sorted({round(b[1], 6) for b in boxes})
        assert 2 <= len(fronts) <= 4 and _in(fronts[0], (60.0, 90.0))
        assert len(obs) % (2 * len(fronts)) == 0 and 1 <= len(obs) // (2 * len(fronts)) <= 2
        streets = [a - b for a, b in zip(fronts[1:], backs[:-1], strict=False)]
        inner_left = min(b[2] for b in boxes if b[2] > 0)
        inner_right = max(b[3] for b in boxes if b[3] < 0)
        width = inner_left - inner_right
        assert _in(width, (15.0, 25.0))  # the route's street, face to face
        assert _in((inner_left + inner_right) / 2, (-3.0, 3.0))
        assert all(s == pytest.approx(width, abs=1e-6) for s in streets)  # cross streets
        for front in fronts:  # rows of one column: a street between each and the next
            for side in (1.0, -1.0):
                column = sorted(
                    (b for b in boxes if round(b[0], 6) == front and side * b[2] > 0),
                    key=lambda b: side * b[2],
                )
                for near, far in itertools.pairwise(column):
                    between = far[2] - near[3] if side > 0 else near[2] - far[3]
                    assert between == pytest.approx(width, abs=1e-6)
        for b in boxes:  # nothing stands on the route
            assert b[2] >= inner_left - TOL or b[3] <= inner_right + TOL
        _clear_of_starts(sc, obs, field.margin)
        _valid(sc, obs)


# -- canyon ----------------------------------------------------------------------------------
def _turn(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b))


@pytest.mark.parametrize("heading", HEADINGS)
def test_canyon_keeps_its_width_and_the_route_inside(heading: tuple[float, float, float]) -> None:
    field = Canyon(
        generator="canyon", width=(18.0, 26.0), length=(150.0, 300.0), bends=(0, 3),
        bend=(1.0, 4.0), thickness=(1.0, 2.5), height=(30.0, 50.0), start=(40.0, 80.0),
        offset=(-2.0, 2.0), route_clearance=1.0,
    )  # fmt: skip
    sc = _scenario(heading)
    for obs in _draws(field, sc):
        assert len(obs) == 2
        left, right = obs
        assert isinstance(left, WallObstacle) and isinstance(right, WallObstacle)
        assert left.thickness == right.thickness and _in(left.thickness, (1.0, 2.5))
        assert left.top == right.top and _in(left.top, (30.0, 50.0)) and left.bottom == 0.0
        lp = np.array([_local(sc, p) for p in left.points])
        rp = np.array([_local(sc, p) for p in right.points])
        assert len(lp) == len(rp) and 2 <= len(lp) <= 5  # bends + 1 segments
        centre = (lp + rp) / 2
        assert _in(centre[0, 0], (40.0, 80.0)) and _in(centre[0, 1], (-2.0, 2.0))
        seg = np.diff(centre, axis=0)
        assert _in(float(np.linalg.norm(seg, axis=1).sum()), (150.0, 300.0))
        assert abs(_turn(np.array([1.0, 0.0]), seg[0])) < 1e-9  # enters along the route
        for a, b in itertools.pairwise(seg):
            assert _in(abs(_turn(a, b)), (1.0, 4.0))
        for k in range(len(seg)):  # each pair of segments parallel, the free width between
            dl, dr = lp[k + 1] - lp[k], rp[k + 1] - rp[k]
            assert abs(_turn(dl, dr)) < 1e-9
            n = np.array([-dl[1], dl[0]]) / np.linalg.norm(dl)
            free = (lp[k] - rp[k]) @ n - left.thickness
            assert _in(free, (18.0, 26.0))
        route = np.stack([np.linspace(centre[0, 0], max(lp[:, 0].max(), rp[:, 0].max()), 400),
                          np.zeros(400)], axis=1)  # fmt: skip
        for wall in (lp, rp):
            gap = np.min([_segment(route, a, b) for a, b in itertools.pairwise(wall)],
                         axis=0) - left.thickness / 2  # fmt: skip
            assert gap.min() >= 1.0 - TOL
        assert lp[0, 1] > 0.0 > rp[0, 1]  # the route enters between the walls
        _clear_of_starts(sc, obs, field.margin)
        _valid(sc, obs)


def test_a_canyon_that_cannot_hold_the_route_is_refused() -> None:
    field = Canyon(generator="canyon", width=(10.0, 10.0), route_clearance=6.0)
    with pytest.raises(GeneratorError, match="with the leader's route inside it"):
        generate_obstacles(field, _scenario((1.0, 0.0, 0.0)), np.random.default_rng(0))


# -- crossing --------------------------------------------------------------------------------
@pytest.mark.parametrize("shape", ["sphere", "cylinder"])
@pytest.mark.parametrize("heading", HEADINGS)
def test_crossing_obstacles_cross_the_route_ahead_of_the_leader(
    heading: tuple[float, float, float], shape: str
) -> None:
    field = Crossing(
        generator="crossing", count=(1, 4), shape=shape, radius=(2.0, 6.0),  # type: ignore[arg-type]
        speed=(4.0, 12.0), distance=(150.0, 250.0), ahead=(10.0, 50.0), margin=4.0,
    )  # fmt: skip
    sc = _scenario(heading)
    _, d_f, d_r = _frame(sc)
    v_ref = sc.leader.speed_ref
    for obs in _draws(field, sc):
        assert 1 <= len(obs) <= 4
        for o in obs:
            assert isinstance(o, CylinderObstacle if shape == "cylinder" else SphereObstacle)
            v = np.array(o.velocity)
            assert v[2] == 0.0 and abs(v[:2] @ d_f) < 1e-12  # perpendicular to the route
            speed = float(np.linalg.norm(v))
            assert _in(speed, (4.0, 12.0)) and _in(o.radius, (2.0, 6.0))
            f, left = _local(sc, o.center)
            t_cross = -left / (v[:2] @ d_r)  # when its centre is on the route
            assert t_cross > 0.0
            assert _in(f, (150.0, 250.0))  # the crossing point ahead of the start
            assert _in(f - v_ref * t_cross, (10.0, 50.0))  # the leader still that far before it
        _clear_of_starts(sc, obs, 4.0)
        _valid(sc, obs)


@pytest.mark.parametrize("side", ["left", "right"])
def test_crossing_comes_from_the_side_asked(side: str) -> None:
    field = Crossing(generator="crossing", count=(5, 5), side=side)  # type: ignore[arg-type]
    sc = _scenario((0.6, 0.8, 0.0))
    for o in generate_obstacles(field, sc, np.random.default_rng(3)):
        left = _local(sc, o.center)[1]
        assert (left > 0) == (side == "left")


# -- determinism -----------------------------------------------------------------------------
FIELDS = {
    "cylinders": Forest(generator="forest", shape="cylinder"),
    "wall-gap": Gap(generator="gap", shape="wall", count=(1, 2)),
    "urban": Urban(generator="urban"),
    "canyon": Canyon(generator="canyon", bends=(1, 3)),
    "crossing": Crossing(generator="crossing", count=(1, 3)),
}


@pytest.mark.parametrize("field", FIELDS.values(), ids=FIELDS.keys())
def test_a_seed_gives_one_layout(field: Any) -> None:
    sc = _scenario((1.0, 0.0, 0.0))
    first = _draws(field, sc, seed=5, n=3)
    assert _draws(field, sc, seed=5, n=3) == first
    assert _draws(field, sc, seed=6, n=3) != first


# -- the starts ------------------------------------------------------------------------------
NEAR_THE_STARTS = {
    "urban": Urban(generator="urban", start=(-150.0, 20.0), street=(15.0, 60.0), margin=3.0),
    "canyon": Canyon(generator="canyon", start=(-60.0, 40.0), width=(20.0, 70.0), margin=3.0),
    "wall-gap": Gap(
        generator="gap", shape="wall", width=(5.0, 70.0), region=((-40.0, -5.0), (40.0, 5.0))
    ),
    "crossing": Crossing(
        generator="crossing",
        count=(3, 3),
        radius=(5.0, 15.0),
        speed=(1.0, 3.0),
        distance=(-40.0, 20.0),
        ahead=(-150.0, -50.0),
    ),
}


@pytest.mark.parametrize("field", NEAR_THE_STARTS.values(), ids=NEAR_THE_STARTS.keys())
def test_structures_drawn_over_the_starts_are_drawn_again(field: Any) -> None:
    """Ranges that often put a wall, a building or a crossing obstacle on a UAV's start: every
    layout kept is ``margin`` clear of every start."""
    sc = _scenario((0.6, 0.8, 0.0))
    for obs in _draws(field, sc, n=30):
        _clear_of_starts(sc, obs, field.margin)
        _valid(sc, obs)
