"""The route path against closed forms: straight legs, arcs of the turn radius, arc length,
the level frame, climbs, and the refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavform.model.route import RouteError, RoutePath


def test_a_straight_route_is_the_line_and_goes_on_past_its_end() -> None:
    path = RoutePath.through(np.array([[0.0, 0.0, 20.0], [300.0, 400.0, 20.0]]), 30.0)
    assert path.length == pytest.approx(500.0)
    sigma = np.array([0.0, 250.0, 500.0, 600.0])
    np.testing.assert_allclose(
        path.position(sigma),
        [[0, 0, 20], [150, 200, 20], [300, 400, 20], [360, 480, 20]],
        atol=1e-12,
    )
    np.testing.assert_allclose(path.tangent(sigma), np.tile([0.6, 0.8, 0.0], (4, 1)))
    _d_f, d_r, d_u = path.frame(sigma)
    np.testing.assert_allclose(d_r, np.tile([-0.8, 0.6, 0.0], (4, 1)))
    np.testing.assert_allclose(d_u, np.tile([0.0, 0.0, 1.0], (4, 1)))


def test_a_right_angle_corner_is_a_quarter_circle_of_the_turn_radius() -> None:
    """East 200 m, then north 200 m, r = 50 m: the arc starts at (150, 0), ends at (200, 50),
    is centred at (150, 50) and is π r / 2 long."""
    r = 50.0
    path = RoutePath.through(np.array([[0.0, 0, 10], [200.0, 0, 10], [200.0, 200, 10]]), r)
    arc = math.pi * r / 2
    assert path.length == pytest.approx(150.0 + arc + 150.0)
    for frac in np.linspace(0.0, 1.0, 9):
        sigma = 150.0 + frac * arc
        p = path.position(np.array(sigma))
        assert np.linalg.norm(p - [150.0, 50.0, 10.0]) == pytest.approx(r, abs=1e-9)
        phi = frac * math.pi / 2  # turned so far
        np.testing.assert_allclose(p, [150 + r * math.sin(phi), 50 - r * math.cos(phi), 10],
                                   atol=1e-9)  # fmt: skip
        np.testing.assert_allclose(path.tangent(np.array(sigma)), [math.cos(phi), math.sin(phi), 0],
                                   atol=1e-12)  # fmt: skip
        if frac < 1.0:  # at its end the next leg begins
            assert path.curvature(np.array(sigma)) == pytest.approx(1 / r)
    np.testing.assert_allclose(path.position(np.array(150.0 + arc + 100.0)), [200, 150, 10],
                               atol=1e-9)  # fmt: skip
    assert path.curvature(np.array(100.0)) == 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(100.0, 300.0), st.floats(-1.2, 1.2), st.floats(-0.3, 0.3)),
             min_size=1, max_size=5),
    st.floats(5.0, 40.0),
)  # fmt: skip
def test_the_path_is_parametrised_by_arc_length_and_smooth(legs: list, r: float) -> None:
    """Legs of 100–300 m turning by up to ±69°, climbing up to ±17°: the speed along the
    parameter is 1 and the tangent is continuous (finite differences)."""
    pts = [np.array([0.0, 0.0, 20.0])]
    heading = 0.0
    for length, turn, climb in legs:
        heading += turn
        step = np.array([math.cos(heading), math.sin(heading), math.tan(climb)])
        pts.append(pts[-1] + length * step / np.linalg.norm(step))
    try:
        path = RoutePath.through(np.array(pts), r)
    except RouteError:
        return  # a leg too short for its arcs: refused, as the next test checks
    sigma = np.linspace(0.0, path.length + 50.0, 4001)
    p = path.position(sigma)
    ds = np.linalg.norm(np.diff(p, axis=0), axis=1)
    np.testing.assert_allclose(ds, np.diff(sigma), rtol=1e-3)  # chords of arcs are shorter
    t = path.tangent(sigma)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-12)
    step = float(sigma[1] - sigma[0])
    np.testing.assert_allclose((p[2:] - p[:-2]) / (2 * step), t[1:-1], atol=step / r)
    assert np.max(np.linalg.norm(np.diff(t, axis=0), axis=1)) < 2 * step / r + 1e-9
    np.testing.assert_allclose(path.position(np.array(0.0)), pts[0], atol=1e-12)


def test_a_climb_keeps_the_frame_level() -> None:
    path = RoutePath.through(np.array([[0.0, 0.0, 0.0], [300.0, 0.0, 400.0]]), 10.0)
    np.testing.assert_allclose(path.tangent(np.array(10.0)), [0.6, 0.0, 0.8])
    d_f, d_r, d_u = path.frame(np.array(10.0))
    np.testing.assert_allclose((d_f, d_r, d_u), ([1, 0, 0], [0, 1, 0], [0, 0, 1]), atol=1e-15)


@pytest.mark.parametrize(
    ("points", "field", "rule"),
    [
        ([[0, 0, 0]], "route", "at least 2 waypoints"),
        ([[0, 0, 0], [0, 0, 0]], "route.1", "must differ from waypoint 0"),
        ([[0, 0, 0], [0, 0, 50]], "route.1", "must not be vertical"),
        ([[0, 0, 0], [100, 0, 0], [0, 0, 0]], "route.1", "must not turn back"),
        ([[0, 0, 0], [100, 0, 0], [100, 30, 0]], "route.2", "too short for its turns"),
    ],
)
def test_routes_that_cannot_be_flown_are_refused(points: list, field: str, rule: str) -> None:
    with pytest.raises(RouteError) as err:
        RoutePath.through(np.array(points, float), 50.0)
    assert err.value.field == field and rule in err.value.rule


def test_projection_onto_a_straight_route_is_the_leader_frame() -> None:
    path = RoutePath.through(np.array([[10.0, -5.0, 20.0], [310.0, 395.0, 20.0]]), 30.0)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-200.0, 600.0, (200, 3))
    sigma, q = path.project(pts)
    rel = pts - [10.0, -5.0, 20.0]
    np.testing.assert_allclose(sigma, rel @ [0.6, 0.8, 0.0], atol=1e-9)  # behind: negative
    np.testing.assert_allclose(q, rel @ [-0.8, 0.6, 0.0], atol=1e-9)


def test_projection_round_a_corner() -> None:
    """East 200 m then north, r = 50 m (arc centred at (150, 50)): a point inside the turn is
    measured from the arc, one past it from the second leg."""
    r = 50.0
    path = RoutePath.through(np.array([[0.0, 0, 10], [200.0, 0, 10], [200.0, 200, 10]]), r)
    arc = math.pi * r / 2
    cases = {
        (100.0, 20.0, 10.0): (100.0, 20.0),  # beside the first leg, left of it
        (150 + 30 * math.sin(0.5), 50 - 30 * math.cos(0.5), 0.0): (150.0 + 0.5 * r, 20.0),
        (230.0, 120.0, 30.0): (150.0 + arc + 70.0, -30.0),  # right of the second leg
        (-20.0, -7.0, 10.0): (-20.0, -7.0),  # before the start
    }
    for point, (s_want, q_want) in cases.items():
        sigma, q = path.project(np.array(point))
        assert (float(sigma), float(q)) == pytest.approx((s_want, q_want), abs=1e-9), point
