"""The compiled backend on routes against the numpy reference: the route geometry kernels
against :class:`~uavform.model.routes.Routes`, samples at random places along random routes
(detection along the route among obstacles of every shape, slot velocities, the leader's
advance), whole runs of batches that mix route and straight members (every recorded array,
the leader's arc length included, and every measure, the route's included), the stepper, and
the compiled orbit against its closed form."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("numba")

from compiled_checks import (
    RTOL,
    RUN_ARRAYS,
    SAMPLE_FIELDS,
    assert_batch_matches_numpy,
    assert_run_close,
    assert_summary_close,
)

import uavform
from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario, ScenarioError, load_scenario
from uavform.engine import loop as engine
from uavform.engine import reference
from uavform.engine.loop import make_stepper
from uavform.engine.numba import route as route_kernels
from uavform.engine.numba import step as step_numba
from uavform.engine.numba.records import pack_route
from uavform.model.route import RoutePath
from uavform.model.routes import Routes

Waypoints = list[list[float]]


# -- random routes and the obstacles along them ------------------------------------------------
def random_route(rng: np.random.Generator, turns: int) -> tuple[Waypoints, float]:
    """Waypoints of a route with ``turns`` turns (0.3–2.0 rad either way), legs 150–250 m
    that climb or descend up to 15 m each, and a turn radius of 10–50 m."""
    heading = rng.uniform(0.0, 2.0 * math.pi)
    points = [np.array([0.0, 0.0, 20.0])]
    for _ in range(turns + 1):
        length = rng.uniform(150.0, 250.0)
        step = [length * math.cos(heading), length * math.sin(heading), rng.uniform(-15, 15)]
        points.append(points[-1] + step)
        heading += float(rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 2.0))
    return [p.tolist() for p in points], float(rng.uniform(10.0, 50.0))


def obstacles_along(
    rng: np.random.Generator, path: RoutePath, sigma: float, count: int
) -> list[dict[str, Any]]:
    """``count`` obstacles of every shape (sphere, cylinder, box, wall) beside the path from
    20 m behind arc length ``sigma`` m to 100 m ahead of it, within 50 m either side."""
    out: list[dict[str, Any]] = []
    for _ in range(count):
        s = np.array(sigma + rng.uniform(-20.0, 100.0))
        _, left, _ = path.frame(s)
        c = path.position(s) + left * rng.uniform(-50.0, 50.0) + [0.0, 0.0, rng.normal(0, 3)]
        kind = int(rng.integers(4))
        if kind == 0:
            out.append({"center": c.tolist(), "radius": float(rng.uniform(2.0, 15.0))})
        elif kind == 1:
            out.append({"shape": "cylinder", "center": c.tolist(),
                        "radius": float(rng.uniform(1.0, 8.0)), "height": 80.0})  # fmt: skip
        elif kind == 2:
            out.append({"shape": "box", "center": c.tolist(), "yaw": float(rng.uniform(-180, 180)),
                        "size": [float(x) for x in rng.uniform(3.0, 40.0, 3)]})  # fmt: skip
        else:
            steps = rng.normal(0.0, 30.0, (int(rng.integers(1, 4)), 2))
            corners = np.cumsum(np.vstack([c[:2], steps]), axis=0)
            out.append({"shape": "wall", "points": corners.tolist(), "thickness": 2.0,
                        "bottom": 0.0, "top": 60.0})  # fmt: skip
    return out


def route_scenario(
    rng: np.random.Generator, duration: float, obstacles: int, turn: int | None = 0
) -> tuple[Scenario, float]:
    """A random route (1–4 turns) on the paper's settings with a random follower velocity
    and ``obstacles`` obstacles about an arc length ``σ`` m up to 60 m before its turn
    number ``turn`` (``None``: a random one); drawn again until it loads (no UAV inside an
    obstacle at the start). Returns the scenario and ``σ``."""
    while True:
        waypoints, radius = random_route(rng, int(rng.integers(1, 5)))
        path = RoutePath.through(np.array(waypoints), radius)
        arcs = path.start[path.radius > 0.0]
        chosen = (
            arcs[int(rng.integers(len(arcs)))] if turn is None else arcs[min(turn, len(arcs) - 1)]
        )
        sigma = max(0.0, float(chosen - rng.uniform(0.0, 60.0)))
        over = {
            "leader.route": waypoints, "leader.turn_radius": radius,
            "obstacles": obstacles_along(rng, path, sigma, obstacles),
            "control.follower_velocity": str(rng.choice(["slot", "leader"])),
            "simulation.duration": duration,
        }  # fmt: skip
        try:
            return load_scenario("paper", over), sigma
        except ScenarioError:
            continue


def circle(r: float, laps: int) -> Waypoints:
    """A circle of radius ``r`` m about the origin at z = 20 m, flown ``laps`` times
    counter-clockwise from ``(0, −r)``: the corners of a square of side ``2r``, rounded by
    ``r``."""
    corners = [[r, -r], [r, r], [-r, r], [-r, -r]]
    return [[x, y, 20.0] for x, y in [[0.0, -r], *corners * laps, [0.0, -r]]]


# -- the route geometry ------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_route_kernels_match_the_routes_of_numpy(seed: int) -> None:
    """Position, tangent, turn rate at arc lengths before the start, on every piece, exactly
    at piece starts and past the end; projections of points anywhere onto windows of the
    route (an empty one included): the compiled kernels give :class:`Routes`' numbers."""
    rng = np.random.default_rng(seed)
    paths = [RoutePath.through(np.array(w), r)
             for w, r in (random_route(rng, t) for t in (1, 2, 3, 4))]  # fmt: skip
    routes = Routes.stack(paths)
    P = replace(BatchParams.from_scenarios([load_scenario("paper")] * 4), routes=routes)
    rt = pack_route(P)
    for b, path in enumerate(paths):
        count = int(routes.count[b])
        sigma = np.concatenate([rng.uniform(-50.0, path.length + 100.0, 40), path.start])
        pos, tan, rate = path.position(sigma), path.tangent(sigma), path.turn_rate(sigma)
        for i, s in enumerate(sigma):
            np.testing.assert_allclose(route_kernels.route_point(b, s, rt, count), pos[i],
                                       rtol=0, atol=1e-12 * path.length)  # fmt: skip
            np.testing.assert_allclose(route_kernels.route_tangent(b, s, rt, count), tan[i],
                                       rtol=0, atol=1e-15)  # fmt: skip
            assert route_kernels.route_turn_rate(b, s, rt, count) == pytest.approx(
                rate[i], rel=1e-12, abs=1e-15
            )
        points = np.concatenate([path.position(sigma[:20]), np.zeros((20, 3))])
        points[:, :2] += rng.normal(0.0, 60.0, (40, 2))
        lo = rng.uniform(-100.0, path.length, 40)
        hi = lo + rng.choice([0.0, 50.0, 300.0, 2.0 * path.length], 40)
        lo[0], hi[0] = -100.0, -50.0  # no piece reaches into it: the first is taken
        for i, x in enumerate(points):
            want_s, want_q = routes.project(np.tile(x, (4, 1, 1)),
                                            (np.full(4, lo[i]), np.full(4, hi[i])))  # fmt: skip
            s, q, z = route_kernels.project(b, x[0], x[1], rt, count, lo[i], hi[i])
            assert s == pytest.approx(want_s[b, 0], rel=1e-12, abs=1e-12 * path.length)
            assert q == pytest.approx(want_q[b, 0], rel=1e-12, abs=1e-12 * path.length)
            assert z == pytest.approx(path.position(np.array(s))[2], rel=1e-12)


# -- samples at random places along random routes ----------------------------------------------
def _sample_case(rng: np.random.Generator) -> tuple[BatchParams, tuple[np.ndarray, ...], int]:
    """A batch of 1–3 members (a quarter of them straight, the paper's) with their leaders
    on their routes before a turn, among obstacles; UAVs around them."""
    scenarios, sigma = [], []
    for _ in range(int(rng.integers(1, 4))):
        if rng.random() < 0.25:
            scenarios.append(load_scenario("paper", {"simulation.duration": 5.0}))
            sigma.append(0.0)
        else:
            sc, at = route_scenario(rng, 5.0, int(rng.integers(1, 9)), None)
            scenarios.append(sc)
            sigma.append(at)
    P = BatchParams.from_scenarios(scenarios)
    B, N = P.batch, P.count
    progress = np.array(sigma) + rng.uniform(-5.0, 5.0, B)
    p_l = P.start.copy()
    if P.routes is not None:
        on = P.routes.on[:, None]
        p_l = np.where(on, P.routes.position(progress[:, None])[:, 0], P.start)
        progress = np.where(P.routes.on, progress, 0.0)
    p = p_l[:, None, :] + rng.normal(0.0, 30.0, (B, N, 3))
    v = rng.normal(0.0, 15.0, (B, N, 3))
    o_prev = rng.uniform(-30.0, 30.0, (B, N, 3))
    return P, (p, v, p_l, o_prev, progress), int(rng.integers(0, 100))


@pytest.mark.parametrize("seed", range(4))
def test_route_samples_match_numpy(seed: int) -> None:
    """Every field of the compiled sample (flag, offsets, leader and slot velocities,
    commands, clearance, arc length) equals the reference's on both searches, and so does
    the step to the next sample; the cases have both flags, and flags that the straight rule
    in the sample's leader frame would have got wrong (the route rule is what they test)."""
    rng = np.random.default_rng(100 + seed)
    flags: set[bool] = set()
    bent = 0
    for _ in range(15):
        P, (p, v, p_l, o_prev, progress), k = _sample_case(rng)
        r = reference.sample(P, p, v, p_l, o_prev, k, progress)
        for search in ("all-pairs", "index"):
            s = step_numba.sample(P, p, v, p_l, o_prev, search=search, k=k, progress=progress)
            for name in SAMPLE_FIELDS:
                assert_run_close(getattr(s, name), getattr(r, name), f"{search} {name}")
        for a, b in zip(step_numba.advance(P, p, v, p_l, s), reference.advance(P, p, v, p_l, r),
                        strict=True):  # fmt: skip
            assert_run_close(a, b, "advance")
        flags |= set(r.mode.tolist())
        if P.routes is not None:  # the straight rule in the sample's own frame
            on, here = P.routes.on[:, None], P.routes.frame(progress[:, None])
            d_f, d_r, d_u = (np.where(on, a[:, 0], b) for a, b in zip(here, (P.d_f, P.d_r, P.d_u),
                                                                      strict=True))  # fmt: skip
            Q = replace(P, routes=None, slot_velocity=None, d_f=d_f, d_r=d_r, d_u=d_u)
            bent += int((reference.sample(Q, p, v, p_l, o_prev, k).mode != r.mode).sum())
    assert flags == {False, True}
    assert bent > 0


# -- whole runs --------------------------------------------------------------------------------
def _mixed_batch(seed: int) -> list[Scenario]:
    """A circle of radius 40 m to be flown twice (18 s of it at Δt 0.02 s, followers on
    their slots' velocity), two random routes among obstacles of every shape about their
    first turn (one with 3 UAVs), and the paper's straight run."""
    rng = np.random.default_rng(seed)
    loop = load_scenario("paper", {
        "leader.route": circle(40.0, 2), "leader.turn_radius": 40.0, "obstacles": [],
        "simulation.duration": 18.0, "simulation.dt": 0.02,
    })  # fmt: skip
    first, _ = route_scenario(rng, 12.0, 8)
    second, _ = route_scenario(rng, 10.0, 6)
    second = second.with_overrides({
        "formation.count": 3, "formation.v_shape": [[0, 0, 0], [-15, 15, 0], [-15, -15, 0]],
        "formation.single_file": [[0, 0, 0], [-15, 0, 0], [-30, 0, 0]],
    })  # fmt: skip
    return [loop, first, second, load_scenario("paper", {"simulation.duration": 12.0})]


@pytest.mark.parametrize("seed", range(2))
def test_mixed_route_batches_run_compiled_and_match_numpy(seed: int) -> None:
    """The whole compiled run of a batch mixing routes and a straight member equals the
    reference's: every recorded array (the leader's arc length too) within 1e-12 of its
    scale and every measure, the route's included. The loop is measured lap by lap: at no
    more than 25 m/s for 18 s its leader cannot finish the 503 m, and its centre ends on the
    second lap (past half the route); the straight member has no route measures."""
    scenarios = _mixed_batch(seed)
    assert engine.compiled_batch("numba", BatchParams.from_scenarios(scenarios), False)
    a, b = assert_batch_matches_numpy(scenarios)
    assert a[0].provenance["backend"] == "numba" and b[0].provenance["backend"] == "numpy"
    loop = a[0].metrics()
    assert loop["route_time"] is None and 0.5 < loop["route_progress"] < 450.0 / (4 * math.pi * 40)
    assert loop["cross_track_max"] < 10.0
    assert "route_length" not in a[3].metrics() and a[3].progress is None
    assert a[1].progress is not None and np.all(np.diff(a[1].progress) > 0)


def test_route_runs_switch_to_single_file_in_a_bent_street() -> None:
    """A right-angle turn into a street narrower than the V, walled on both sides: the
    compiled run equals the reference's, and the formation goes to single file."""
    walls = [
        {"shape": "wall", "points": [[200.0 + side * 15.0, 60.0], [200.0 + side * 15.0, 400.0]],
         "thickness": 2.0, "bottom": 0.0, "top": 60.0}
        for side in (-1.0, 1.0)
    ]  # fmt: skip
    corner = load_scenario("paper", {
        "leader.route": [[0.0, 0.0, 20.0], [200.0, 0.0, 20.0], [200.0, 400.0, 20.0]],
        "leader.turn_radius": 30.0, "obstacles": walls, "simulation.duration": 18.0,
    })  # fmt: skip
    a, _ = assert_batch_matches_numpy([corner])
    assert a[0].metrics()["single_file_fraction"] > 0.1


def test_the_stepper_on_a_route_matches_numpy() -> None:
    """``make_stepper(..., backend="numba")`` steps a route batch on the compiled model: the
    runs equal the numpy stepper's, arrays and measures."""
    rng = np.random.default_rng(7)
    scenarios = [route_scenario(rng, 6.0, 6)[0], load_scenario("paper", {
        "leader.route": circle(60.0, 1), "leader.turn_radius": 60.0, "obstacles": [],
        "simulation.duration": 5.0,
    })]  # fmt: skip
    runs = {}
    for backend in ("numba", "numpy"):
        stepper = make_stepper(scenarios, backend=backend, record=True)  # type: ignore[arg-type]
        assert stepper.model.backend == backend
        stepper.run()
        runs[backend] = stepper.runs()
    for ra, rb in zip(runs["numba"], runs["numpy"], strict=True):
        for name in RUN_ARRAYS:
            assert_run_close(getattr(ra, name), getattr(rb, name), name)
        assert_summary_close(ra.summary, rb.summary)


def test_the_compiled_orbit_flies_the_circle_at_the_speed_of_eq3() -> None:
    """The compiled leader on a circle of radius ``R``: on the circle at the angle ``σ / R``
    turned, ``σ`` growing by eq. 3's speed × Δt per sample (closed forms, no reference)."""
    R = 150.0
    sc = load_scenario("paper", {
        "leader.route": circle(R, 2), "leader.turn_radius": R, "obstacles": [],
        "simulation.duration": 40.0,
    })  # fmt: skip
    run = uavform.simulate(sc, backend="numba")
    assert run.provenance["backend"] == "numba"
    sigma, p_l = run.progress, run.leader_position
    assert sigma is not None
    phi = sigma / R - math.pi / 2
    np.testing.assert_allclose(p_l[:, :2], R * np.stack([np.cos(phi), np.sin(phi)], -1),
                               rtol=0, atol=1e-9)  # fmt: skip
    lead = sc.leader
    excess = np.maximum(0.0, run.centre_error - lead.error_threshold)
    speed = lead.speed_ref * np.exp(-lead.lambda_s * excess / lead.error_scale)
    np.testing.assert_allclose(np.diff(sigma), speed[:-1] * sc.simulation.dt, rtol=RTOL)


def test_check_memory_counts_route_batches_as_compiled() -> None:
    """A route batch runs compiled whenever numba is there, and the memory check agrees."""
    scenarios = _mixed_batch(0)
    assert engine.compiled_batch("auto", BatchParams.from_scenarios(scenarios), False)
    engine.check_memory(scenarios, backend="numba")


def test_route_builtins_run_compiled_and_match_numpy() -> None:
    """``orbit``, ``urban-corner`` and ``zigzag-canyon`` in one batch, cut to 15, 18 and 20 s
    (past the corner into the street, and the canyon's first bend; members of different
    durations and worlds: padded): the compiled runs equal the reference's, arrays and
    measures, and the street and the canyon do put the formation in single file."""
    cut = {"orbit": 15.0, "urban-corner": 18.0, "zigzag-canyon": 20.0}
    scenarios = [load_scenario(n, {"simulation.duration": d}) for n, d in cut.items()]
    assert engine.compiled_batch("auto", BatchParams.from_scenarios(scenarios), False)
    a, _ = assert_batch_matches_numpy(scenarios)
    assert all(run.provenance["backend"] == "numba" for run in a)
    assert all(run.metrics()["single_file_fraction"] > 0.0 for run in a[1:])
