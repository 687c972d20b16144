"""Obstacles of every shape against closed forms: signed distance and normal (outside, inside,
edges and corners), the normal as the distance's gradient, the force as the potential's
gradient, moving obstacles, the extended detection rule and its reduction to eq. 4."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import BoxObstacle, obstacle_adapter
from uavform.model.forces import obstacle_potential, obstacle_term
from uavform.world import Shapes, Spheres

FALLBACK = np.array([[0.0, 1.0, 0.0]])
EAST = (np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.0, 1.0]]))


def world_of(*entries: dict[str, Any], members: int = 1) -> Shapes:
    """A :class:`Shapes` world of ``entries`` (raw ``[[obstacles]]`` tables) for each member."""
    obstacles = [obstacle_adapter.validate_python(e) for e in entries]
    return Shapes(ObstacleParams.from_lists([obstacles] * members))


def surface_at(world: Shapes, point: tuple[float, ...], t: float = 0.0) -> tuple[Any, Any]:
    d, n = world.surface(np.array([[point]], float), np.array([t]), FALLBACK)
    return d[0, 0], n[0, 0]


CYLINDER = {"shape": "cylinder", "center": [0.0, 0.0, 10.0], "radius": 5.0, "height": 20.0}
BOX = {"shape": "box", "center": [0.0, 0.0, 0.0], "size": [20.0, 10.0, 6.0], "yaw": 90.0}
WALL = {"shape": "wall", "points": [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]],
        "thickness": 4.0, "bottom": 0.0, "top": 30.0}  # fmt: skip
S2 = math.sqrt(0.5)

CASES = {
    # shape, point (m): signed distance (m), outward normal
    "cylinder beside": (CYLINDER, (8, 0, 10), 3.0, (1, 0, 0)),
    "cylinder diagonal": (CYLINDER, (6, 8, 5), 5.0, (0.6, 0.8, 0)),
    "cylinder above": (CYLINDER, (1, 2, 24), 4.0, (0, 0, 1)),
    "cylinder below": (CYLINDER, (0, 0, -3), 3.0, (0, 0, -1)),
    "cylinder past the rim": (CYLINDER, (8, 0, 24), 5.0, (0.6, 0, 0.8)),
    "cylinder inside near the side": (CYLINDER, (4, 0, 10), -1.0, (1, 0, 0)),
    "cylinder inside near the top": (CYLINDER, (0, 1, 19), -1.0, (0, 0, 1)),
    # the box is 20 m long along y (yaw 90°), 10 m wide along x, 6 m tall
    "box beyond the end": (BOX, (0, 15, 0), 5.0, (0, 1, 0)),
    "box beside": (BOX, (8, 0, 0), 3.0, (1, 0, 0)),
    "box horizontal corner": (BOX, (8, 14, 0), 5.0, (0.6, 0.8, 0)),
    "box vertex": (BOX, (8, 14, 15), 13.0, (3 / 13, 4 / 13, 12 / 13)),
    "box edge": (BOX, (-9, 0, -6), 5.0, (-0.8, 0, -0.6)),
    "box inside near a side": (BOX, (4, 0, 0), -1.0, (1, 0, 0)),
    "box inside near the bottom": (BOX, (0, 0, -2.5), -0.5, (0, 0, -1)),
    "wall beside": (WALL, (50, 7, 10), 5.0, (0, 1, 0)),
    "wall outside a joint": (WALL, (105, -5, 10), math.hypot(5, 5) - 2.0, (S2, -S2, 0)),
    "wall inside a joint": (WALL, (96, 5, 10), 2.0, (-1, 0, 0)),
    "wall past the end cap": (WALL, (100, 110, 10), 8.0, (0, 1, 0)),
    "wall beyond the start": (WALL, (-6, 0, 29), 4.0, (-1, 0, 0)),
    "wall above": (WALL, (50, 0, 35), 5.0, (0, 0, 1)),
    "wall above the rim": (WALL, (50, 5, 34), 5.0, (0, 0.6, 0.8)),
    "wall inside": (WALL, (50, 1, 10), -1.0, (0, 1, 0)),
    "wall inside the second segment": (WALL, (101.5, 50, 10), -0.5, (1, 0, 0)),
}


@pytest.mark.parametrize("case", CASES)
def test_distance_and_normal_match_closed_forms(case: str) -> None:
    entry, point, distance, normal = CASES[case]
    d, n = surface_at(world_of(entry), point)
    assert d[0] == pytest.approx(distance, abs=1e-12)
    np.testing.assert_allclose(n[0], normal, atol=1e-12)
    assert np.linalg.norm(n[0]) == pytest.approx(1.0, abs=1e-12)


def test_a_yawed_box_is_the_rotated_box() -> None:
    """A box at yaw ψ answers at R(ψ)p what the unrotated box answers at p."""
    plain = world_of({**BOX, "yaw": 0.0, "center": [3.0, -2.0, 1.0]})
    turned = world_of({**BOX, "yaw": 30.0, "center": [3.0, -2.0, 1.0]})
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(3)
    for p in rng.uniform(-25.0, 25.0, (50, 3)):
        d0, n0 = surface_at(plain, tuple(p + np.array([3.0, -2.0, 1.0])))
        d1, n1 = surface_at(turned, tuple(rot @ p + np.array([3.0, -2.0, 1.0])))
        assert d1[0] == pytest.approx(d0[0], abs=1e-9)
        np.testing.assert_allclose(n1[0], rot @ n0[0], atol=1e-9)


def _closest_point_distance(entry: dict[str, Any], p: np.ndarray) -> float:
    """Distance from an outside point to a wall or box by clamping to its core (an independent
    construction: the nearest point of a rectangle is the clamped point)."""
    if entry["shape"] == "wall":
        best = np.inf
        for a, b in zip(entry["points"][:-1], entry["points"][1:], strict=True):
            a, b = np.array(a), np.array(b)
            tau = np.clip(np.dot(p[:2] - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            horizontal = max(np.linalg.norm(p[:2] - (a + tau * (b - a))) - 2.0, 0.0)
            z = np.clip(p[2], entry["bottom"], entry["top"])
            best = min(best, math.hypot(horizontal, p[2] - z))
        return float(best)
    psi = math.radians(entry["yaw"])
    c, s = math.cos(psi), math.sin(psi)
    rel = p - np.array(entry["center"])
    local = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1], rel[2]])
    half = np.array(entry["size"]) / 2
    return float(np.linalg.norm(local - np.clip(local, -half, half)))


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["wall", "box"]), st.tuples(*[st.floats(-60.0, 160.0)] * 2),
       st.floats(-20.0, 50.0))  # fmt: skip
def test_outside_the_distance_is_that_to_the_nearest_point(kind: str, xy: Any, z: float) -> None:
    entry = WALL if kind == "wall" else {**BOX, "yaw": 25.0}
    p = np.array([xy[0], xy[1], z])
    d, _ = surface_at(world_of(entry), tuple(p))
    expected = _closest_point_distance(entry, p)
    if expected > 1e-6:
        assert d[0] == pytest.approx(expected, rel=1e-9, abs=1e-9)
    else:
        assert d[0] <= expected + 1e-9  # on or inside the surface


@pytest.mark.parametrize(
    "entry", [CYLINDER, {**BOX, "yaw": 30.0}, WALL], ids=["cylinder", "box", "wall"]
)
def test_the_normal_is_the_gradient_of_the_distance(entry: dict[str, Any]) -> None:
    world = world_of(entry)
    rng = np.random.default_rng(7)
    points = rng.uniform([-30, -30, -10], [130, 130, 45], (400, 3))
    h = 1e-6
    checked = 0
    for p in points:
        d, n = surface_at(world, tuple(p))
        grad = np.array([
            (surface_at(world, tuple(p + h * e))[0][0] - surface_at(world, tuple(p - h * e))[0][0])
            / (2 * h)
            for e in np.eye(3)
        ])  # fmt: skip
        if abs(d[0]) < 1e-3 or np.linalg.norm(grad - n[0]) > 1e-3:
            # ridges (equal distance to two faces or parts) have no gradient: skip them,
            # but they must be rare
            continue
        np.testing.assert_allclose(grad, n[0], atol=1e-5)
        checked += 1
    assert checked > 360


@pytest.mark.parametrize(
    "entry", [CYLINDER, {**BOX, "yaw": 30.0}, WALL], ids=["cylinder", "box", "wall"]
)
def test_the_obstacle_force_is_minus_the_gradient_of_its_potential(entry: dict[str, Any]) -> None:
    world = world_of(entry)
    k_obs, d_obs, d_min = np.array([2000.0]), np.array([12.0]), np.array([0.5])
    rng = np.random.default_rng(11)
    h = 1e-6

    def potential(p: np.ndarray) -> float:
        d, _ = world.surface(p[None, None, :], np.zeros(1), FALLBACK)
        return float(obstacle_potential(d, k_obs, d_obs, world.mask)[0, 0])

    checked = 0
    for p in rng.uniform([-20, -20, -10], [120, 120, 40], (4000, 3)):
        d, n = world.surface(p[None, None, :], np.zeros(1), FALLBACK)
        if not (d_min[0] + 1e-3 < d[0, 0, 0] < d_obs[0] - 1e-3):
            continue
        force = obstacle_term(d, n, k_obs, d_obs, d_min, world.mask)[0, 0]
        grad = np.array(
            [(potential(p + h * e) - potential(p - h * e)) / (2 * h) for e in np.eye(3)]
        )
        if np.linalg.norm(np.cross(n[0, 0, 0], -grad)) > 1e-3 * np.linalg.norm(grad):
            continue  # a ridge between two parts or faces
        np.testing.assert_allclose(force, -grad, rtol=1e-5, atol=1e-7)
        checked += 1
    assert checked > 20


def test_spheres_answer_as_the_sphere_world_does() -> None:
    rng = np.random.default_rng(5)
    centers = rng.uniform(-50.0, 50.0, (2, 4, 3))
    radii = rng.uniform(1.0, 20.0, (2, 4))
    mask = np.array([[True, True, True, False], [True, False, True, True]])
    radii = np.where(mask, radii, 0.0)
    spheres = Spheres(centers, radii, mask)
    shapes = Shapes(ObstacleParams.spheres(centers, radii, mask))
    points = rng.uniform(-60.0, 60.0, (2, 5, 3))
    t = np.zeros(2)
    fallback = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    d0, n0 = spheres.surface(points, t, fallback)
    d1, n1 = shapes.surface(points, t, fallback)
    np.testing.assert_array_equal(
        np.where(mask[:, None], d1, 0.0), np.where(mask[:, None], d0, 0.0)
    )
    np.testing.assert_array_equal(n1[mask[:, None].repeat(5, 1)], n0[mask[:, None].repeat(5, 1)])
    np.testing.assert_allclose(
        shapes.clearance(points, t), spheres.clearance(points, t), atol=1e-12
    )
    direction = np.array([[1.0, 0.0, 0.0], [0.6, 0.8, 0.0]])
    margin = np.array([2.0, 5.0])
    np.testing.assert_array_equal(
        shapes.behind(points, t, direction, margin) & mask[:, None],
        spheres.behind(points, t, direction, margin) & mask[:, None],
    )


headings = st.floats(0.0, 2 * math.pi)


@settings(max_examples=300, deadline=None)
@given(headings, st.tuples(*[st.floats(-120.0, 120.0)] * 3), st.floats(0.5, 40.0),
       st.floats(1.0, 100.0), st.floats(0.0, 50.0))  # fmt: skip
def test_point_cores_follow_eq_4_exactly(
    psi: float, c: Any, rho: float, reach: float, lateral: float
) -> None:
    """A sphere and a cylinder as tall as it (a point core) are valid, and on the side, exactly
    where eq. 4 says the sphere is."""
    heading = np.array([[math.cos(psi), math.sin(psi), 0.0]])
    frame = (heading, np.array([[-math.sin(psi), math.cos(psi), 0.0]]), EAST[2])
    leader = np.array([[1.5, -2.0, 20.0]])
    center = np.array(c)
    args = (leader, np.zeros(1), frame, np.array([reach]), np.array([lateral]))
    expected = Spheres(center.reshape(1, 1, 3), np.array([[rho]]), np.ones((1, 1), bool))
    left0, right0 = expected.detection(*args)
    sphere = world_of({"center": list(c), "radius": rho, "velocity": [0.0, 0.0, 0.0]})
    cylinder = world_of({"shape": "cylinder", "center": list(c), "radius": rho, "height": 2 * rho})
    for world in (sphere, cylinder):
        left, right = world.detection(*args)
        assert (left.tolist(), right.tolist()) == (left0.tolist(), right0.tolist())


def _flag(world: Shapes, x: float, reach: float = 75.0, lateral: float = 40.0) -> bool:
    """χ for a leader at (x, 0, 20) flying east."""
    left, right = world.detection(
        np.array([[x, 0.0, 20.0]]), np.zeros(1), EAST, np.array([reach]), np.array([lateral])
    )
    return bool(left.any() and right.any())


def _side_wall(y: float, x0: float = 200.0, x1: float = 600.0) -> dict[str, Any]:
    return {"shape": "wall", "points": [[x0, y], [x1, y]], "thickness": 4.0, "bottom": 0.0,
            "top": 60.0}  # fmt: skip


def test_a_corridor_of_two_walls_is_restricted_while_ahead_and_in_it() -> None:
    corridor = world_of(_side_wall(25.0), _side_wall(-25.0))
    # the walls' cores start at x = 200 and end at x = 600; R_det = 75 m
    assert [_flag(corridor, x) for x in (0.0, 124.0, 125.0, 126.0, 300.0, 599.0, 600.0, 700.0)] == [
        False, False, True, True, True, True, False, False,
    ]  # fmt: skip
    # too far aside (|q| − thickness/2 > W_det): never
    wide = world_of(_side_wall(43.0), _side_wall(-43.0))
    assert not any(_flag(wide, x) for x in np.linspace(0.0, 700.0, 71))
    # a single wall on one side: never
    one = world_of(_side_wall(25.0))
    assert not any(_flag(one, x) for x in np.linspace(0.0, 700.0, 71))
    # above the walls' top: never
    left, right = corridor.detection(
        np.array([[300.0, 0.0, 61.0]]), np.zeros(1), EAST, np.array([75.0]), np.array([40.0])
    )
    assert not left.any() and not right.any()


def test_a_wall_across_the_route_is_on_both_sides_and_a_gap_splits_it() -> None:
    across = world_of({"shape": "wall", "points": [[300.0, -200.0], [300.0, 200.0]],
                       "thickness": 2.0, "bottom": 0.0, "top": 60.0})  # fmt: skip
    assert [_flag(across, x) for x in (200.0, 230.0, 299.0, 301.0)] == [False, True, True, False]

    def gap(width: float) -> Shapes:
        half = width / 2 + 1.0  # the cores stop half the thickness short of the gap
        return world_of(
            {"shape": "wall", "points": [[300.0, half], [300.0, 200.0]], "thickness": 2.0,
             "bottom": 0.0, "top": 60.0},
            {"shape": "wall", "points": [[300.0, -half], [300.0, -200.0]], "thickness": 2.0,
             "bottom": 0.0, "top": 60.0},
        )  # fmt: skip

    assert _flag(gap(79.0), 250.0) and not _flag(gap(81.0), 250.0)  # edges at ±W_det = 40 m


def test_a_box_ahead_is_valid_from_its_near_face() -> None:
    """An 80 m long building beside the route: valid once its near face is within R_det and
    until the leader passes its far face, on the left only."""
    box = world_of({"shape": "box", "center": [340.0, 30.0, 20.0], "size": [80.0, 20.0, 50.0]})
    for x, expected in ((220.0, False), (226.0, True), (379.0, True), (381.0, False)):
        left, right = box.detection(
            np.array([[x, 0.0, 20.0]]), np.zeros(1), EAST, np.array([75.0]), np.array([40.0])
        )
        assert (bool(left[0, 0]), bool(right[0, 0])) == (expected, False), x


def test_moving_obstacles_stand_where_they_have_moved() -> None:
    v = [3.0, -2.0, 0.5]
    moving = world_of({**CYLINDER, "velocity": v}, {"center": [50.0, 0.0, 0.0], "radius": 2.0,
                                                    "velocity": [0.0, 4.0, 0.0]})  # fmt: skip
    for t in (0.0, 1.0, 7.25):
        at = world_of({**CYLINDER, "center": [3.0 * t, -2.0 * t, 10.0 + 0.5 * t]},
                      {"center": [50.0, 4.0 * t, 0.0], "radius": 2.0})  # fmt: skip
        points = np.array([[[8.0, 1.0, 12.0], [47.0, 3.0, 1.0], [20.0, -9.0, 30.0]]])
        d0, n0 = at.surface(points, np.zeros(1), FALLBACK)
        d1, n1 = moving.surface(points, np.array([t]), FALLBACK)
        np.testing.assert_allclose(d1, d0, atol=1e-12)
        np.testing.assert_allclose(n1, n0, atol=1e-12)
        np.testing.assert_allclose(
            moving.clearance(points, np.array([t])), at.clearance(points, np.zeros(1)), atol=1e-12
        )
    # closed form: the sphere, 2 m in radius, reaches (50, 20, 0) at t = 18/4 − … = 4.5 s
    point = np.array([[[50.0, 20.0, 0.0]]])
    clear = [moving.clearance(point, np.array([t]))[0, 0] for t in (0.0, 4.5, 5.0)]
    np.testing.assert_allclose(clear, [18.0, 0.0, -2.0], atol=1e-12)


def test_behind_is_the_far_side_along_the_direction() -> None:
    """A box 20 m long (yaw 90°: along y), 10 m wide: along +x its far side is 5 m beyond the
    centre, along +y 10 m, along the diagonal 5·0.6 + 10·0.8 = 11 m."""
    box = world_of({**BOX, "center": [100.0, 0.0, 0.0]})
    for direction, reach in (((1, 0, 0), 5.0), ((0, 1, 0), 10.0), ((0.6, 0.8, 0), 11.0)):
        e = np.array([direction], float)
        base = np.array([100.0, 0.0, 0.0])
        points = np.array([[base + (reach + 1.9) * e[0], base + (reach + 2.1) * e[0]]])
        behind = box.behind(points, np.zeros(1), e, np.array([2.0]))
        assert behind[0, :, 0].tolist() == [True, False], direction


def test_a_world_without_route_detection_looks_along_the_tangent() -> None:
    """The default ``World.route_detection`` is ``detection`` in the frame at the leader."""
    from uavform.model.route import RoutePath
    from uavform.world.contract import World

    seen: list[tuple[np.ndarray, ...]] = []

    class Recording(World):
        mask = np.zeros((1, 0), dtype=bool)

        def surface(self, points, t, fallback):  # type: ignore[no-untyped-def]
            raise AssertionError

        def clearance(self, points, t):  # type: ignore[no-untyped-def]
            raise AssertionError

        def detection(self, leader, t, frame, reach, lateral):  # type: ignore[no-untyped-def]
            seen.append(frame)
            return np.zeros((1, 0), dtype=bool), np.zeros((1, 0), dtype=bool)

        def behind(self, points, t, direction, margin):  # type: ignore[no-untyped-def]
            raise AssertionError

    path = RoutePath.through(np.array([[0.0, 0, 20], [100.0, 0, 20], [100.0, 100, 20]]), 40.0)
    course = path.batch.course(np.array([60.0 + 10.0 * np.pi]))  # half way round the arc
    Recording().route_detection(
        path.position(np.array([70.0]))[None], np.zeros(1), course, np.ones(1), np.ones(1)
    )
    (frame,) = seen
    np.testing.assert_allclose(frame[0], [[np.sqrt(0.5), np.sqrt(0.5), 0.0]], atol=1e-12)


@pytest.mark.parametrize("turns", [1, -3, 2**40, 10**12])
def test_a_box_yaw_is_taken_modulo_a_full_turn(turns: int) -> None:
    """Whole turns added to a yaw (degrees) leave the box where it was, however many."""
    base = BoxObstacle(shape="box", center=(0.0, 0.0, 0.0), size=(4.0, 2.0, 2.0), yaw=30.0)
    spun = BoxObstacle(
        shape="box", center=(0.0, 0.0, 0.0), size=(4.0, 2.0, 2.0), yaw=30.0 + 360.0 * turns
    )
    np.testing.assert_allclose(spun.parts()[0].axis, base.parts()[0].axis, rtol=0, atol=1e-15)


def test_a_huge_box_yaw_turns_by_its_exact_remainder() -> None:
    """1e17 degrees (an exact float) is 10**17 mod 360 degrees, computed here in integers."""
    remainder = 10**17 % 360
    box = BoxObstacle(shape="box", center=(0.0, 0.0, 0.0), size=(4.0, 2.0, 2.0), yaw=1e17)
    psi = math.radians(remainder)
    np.testing.assert_allclose(box.parts()[0].axis, (math.cos(psi), math.sin(psi)), atol=1e-15)
