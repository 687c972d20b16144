"""The compiled backend on obstacles of every shape, moving ones included, against the numpy
reference (:class:`uavform.world.shapes.Shapes`): sample by sample on random batches, on
both obstacle searches, and run by run; plus the restricted-space rule's edge cases and
moving obstacles against their closed-form positions.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("numba")

from compiled_checks import RTOL, RUN_ARRAYS, SAMPLE_FIELDS, assert_run_close

import uavform
from uavform.config.batch import BatchParams
from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import Obstacle, obstacle_adapter
from uavform.engine import loop as engine
from uavform.engine import reference
from uavform.engine.loop import simulate_batch
from uavform.engine.numba import records
from uavform.engine.numba import step as step_numba
from uavform.model.geometry import leader_frame
from uavform.world.shapes import Shapes


def assert_same_sample(s: reference.Sample, r: reference.Sample, what: str) -> None:
    for name in SAMPLE_FIELDS:
        assert_run_close(getattr(s, name), getattr(r, name), f"{what} {name}")


# -- random batches of every shape -----------------------------------------------------------
def _velocity(rng: np.random.Generator) -> list[float]:
    return [float(x) for x in rng.normal(0.0, 6.0, 3)] if rng.random() < 0.4 else [0.0] * 3


def random_obstacle(rng: np.random.Generator, span: float) -> Obstacle:
    """A sphere, cylinder, box (any yaw, sometimes 0 or 90°) or wall of 1–4 segments (some
    along an axis), moving in 40 % of cases."""
    c = [float(x) for x in rng.uniform(-span, span, 3)]
    kind = int(rng.integers(4))
    data: dict[str, Any] = {"velocity": _velocity(rng)}
    if kind == 0:
        data |= {"center": c, "radius": float(rng.uniform(1.0, 15.0))}
    elif kind == 1:
        data |= {"shape": "cylinder", "center": c, "radius": float(rng.uniform(0.5, 10.0)),
                 "height": float(rng.uniform(2.0, 60.0))}  # fmt: skip
    elif kind == 2:
        yaw = float(rng.choice([0.0, 90.0, rng.uniform(-180.0, 180.0)]))
        data |= {"shape": "box", "center": c, "yaw": yaw,
                 "size": [float(x) for x in rng.uniform(0.5, 30.0, 3)]}  # fmt: skip
    else:
        steps = rng.normal(0.0, 15.0, (int(rng.integers(1, 5)), 2))
        if rng.random() < 0.3:
            steps[:, 1] = 0.0  # segments along x
        points = np.cumsum(np.vstack([c[:2], steps]), axis=0)
        bottom = c[2] - float(rng.uniform(1.0, 30.0))
        data |= {"shape": "wall", "points": points.tolist(),
                 "thickness": float(rng.uniform(0.3, 6.0)), "bottom": bottom,
                 "top": bottom + float(rng.uniform(2.0, 50.0))}  # fmt: skip
    return obstacle_adapter.validate_python(data)


def random_batch(rng: np.random.Generator, B: int, N: int, M: int, span: float) -> BatchParams:
    """``B`` members with random gains and headings, ``N`` UAV slots (padded) and up to ``M``
    obstacles of every shape each (members differ in count: padded slots and parts)."""
    members = [
        [random_obstacle(rng, span) for _ in range(int(rng.integers(0, M + 1)))] for _ in range(B)
    ]
    members[0] = members[0] or [random_obstacle(rng, span)]
    ob = ObstacleParams.from_lists(members)
    centers, radii = ob.bounds()
    uav_mask = np.ones((B, N), dtype=bool)
    for b in range(1, B):
        uav_mask[b, rng.integers(1, N + 1) :] = False
    angle = rng.uniform(0.0, 2.0 * np.pi, B)
    d_f, d_r, d_u = leader_frame(np.stack([np.cos(angle), np.sin(angle), np.zeros(B)], axis=1))
    v_min = rng.uniform(1.0, 15.0, B)

    def u(lo: float, hi: float) -> np.ndarray:
        return rng.uniform(lo, hi, B)

    return BatchParams(
        dt=u(0.005, 0.05), steps=400, steps_each=np.full(B, 400), uav_mask=uav_mask,
        start=rng.uniform(-10, 10, (B, 3)), d_f=d_f, d_r=d_r, d_u=d_u,
        v_ref=v_min + u(0, 20), lambda_s=u(0.1, 3), e_th=u(0, 5), e_scale=u(1, 20),
        v_shape=rng.uniform(-30, 30, (B, N, 3)), single_file=rng.uniform(-30, 30, (B, N, 3)),
        smoothing=u(0.01, 1.0), det_range=u(10, 120), det_lateral=u(0, 60), kp=u(0.5, 8),
        kv=u(0.5, 8), k_obs=u(100, 5000), d_obs=u(5, 40), d_min=u(0.05, 2), k_col=u(10, 500),
        d_col=u(2, 20), v_min=v_min, v_max=v_min + u(20, 40), centers=centers, radii=radii,
        mask=ob.mask, obstacles=ob,
    )  # fmt: skip


def random_state(
    rng: np.random.Generator, P: BatchParams, k: int, span: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """UAVs anywhere, near part centres (inside and around the parts) and exactly at some;
    the leader anywhere or just behind a part, looking at it."""
    B, N = P.batch, P.count
    at = P.obstacles.centers_at(k * P.dt)
    p = rng.uniform(-span, span, (B, N, 3))
    p_l = rng.uniform(-span, span, (B, 3))
    for b in range(B):
        where = np.argwhere(P.obstacles.part_mask[b])
        if not len(where):
            continue
        for i in range(N):
            j, s = where[rng.integers(len(where))]
            if rng.random() < 0.7:
                p[b, i] = at[b, j, s] + (0.0 if rng.random() < 0.15 else rng.normal(0, 8, 3))
        if rng.random() < 0.6:
            j, s = where[rng.integers(len(where))]
            ahead = rng.uniform(0.0, P.det_range[b])
            p_l[b] = at[b, j, s] - ahead * P.d_f[b] + rng.normal(0, 3, 3) * [1, 1, 0.3]
    v = rng.normal(0, 15, (B, N, 3))
    o_prev = rng.uniform(-30, 30, (B, N, 3))
    return p, v, p_l, o_prev


@pytest.mark.parametrize("seed", range(6))
def test_every_shape_sample_matches_numpy_on_both_searches(seed: int) -> None:
    """Random batches mixing every shape, moving or not, padded, at random samples ``k``:
    the compiled sample equals the reference's (flags identical), all pairs and tree alike;
    the cases do have UAVs pushed by prisms, UAVs inside parts and both flag values."""
    rng = np.random.default_rng(1000 + seed)
    flags: set[bool] = set()
    by_prism = inside = 0
    for _ in range(12):
        span = float(rng.choice([20.0, 60.0]))
        P = random_batch(rng, int(rng.integers(1, 4)), int(rng.integers(1, 7)), 6, span)
        k = int(rng.integers(0, P.steps + 1))
        p, v, p_l, o_prev = random_state(rng, P, k, span)
        r = reference.sample(P, p, v, p_l, o_prev, k)
        for search in ("all-pairs", "index"):
            s = step_numba.sample(P, p, v, p_l, o_prev, search=search, k=k)
            assert_same_sample(s, r, f"seed {seed} k {k} {search}")
        flags |= set(r.mode.tolist())
        d, _ = Shapes(P.obstacles).surface(p, k * P.dt, P.d_r)
        prism = P.obstacles.shape[:, None, :] > 0  # not a sphere
        near = (d < P.d_obs[:, None, None]) & prism & P.uav_mask[..., None]
        by_prism += int(near.sum())
        inside += int((r.clearance[P.uav_mask] < 0).sum())
    assert flags == {False, True}
    assert by_prism > 0 and inside > 0, (by_prism, inside)


def test_prism_parts_push_in_the_compiled_sample() -> None:
    """A box (yaw 90°) and a bent wall, no sphere: with and without them, the commands differ
    by eq. 13's push along the nearest face's outward normal, ``d`` the distance to that face,
    and the clearance is ``d`` (closed forms)."""
    box = {"shape": "box", "center": [0.0, 0.0, 0.0], "size": [20.0, 10.0, 8.0], "yaw": 90.0}
    wall = {"shape": "wall", "points": [[40.0, 0.0], [60.0, 0.0], [60.0, 20.0]],
            "thickness": 2.0, "bottom": -10.0, "top": 10.0}  # fmt: skip
    P = random_batch(np.random.default_rng(5), 1, 5, 1, 10.0)
    same = P.v_shape  # one target offset whatever the flag: the tracking terms agree
    P = replace(P, single_file=same, k_obs=np.array([1000.0]), d_obs=np.array([10.0]),
                d_min=np.array([0.5]), d_col=np.array([1e-3]))  # fmt: skip
    with_them = ObstacleParams.from_lists([[obstacle_adapter.validate_python(o)
                                            for o in (box, wall)]])  # fmt: skip
    without = ObstacleParams.from_lists([[]])
    # the box spans |x| ≤ 5, |y| ≤ 10, |z| ≤ 4; the wall is 1 m thick about y = 0 and x = 60;
    # the last UAV is 4 m from both segments inside the bend: the first one's normal wins
    p = np.array([[[8.0, 2.0, 0.0], [1.0, -13.0, 1.0], [50.0, 4.0, 0.0], [65.0, 10.0, 0.0],
                   [55.0, 5.0, 0.0]]])  # fmt: skip
    normal = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 1.0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    d = np.array([3.0, 3.0, 3.0, 4.0, 4.0])
    state = (p, np.zeros_like(p), p[:, 0] - [[30.0, 0.0, 0.0]], P.v_shape)
    u = {}
    for name, ob in (("with", with_them), ("without", without)):
        Q = replace(P, obstacles=ob, centers=ob.bounds()[0], radii=ob.bounds()[1], mask=ob.mask)
        s = step_numba.sample(Q, *state)
        assert_same_sample(s, reference.sample(Q, *state), name)
        u[name] = s.command[0]
        if name == "with":
            np.testing.assert_allclose(s.clearance[0], d, rtol=1e-12)
    push = (1000.0 * (1.0 / d - 1.0 / 10.0) / d**2)[:, None] * normal
    np.testing.assert_allclose(u["with"] - u["without"], push, rtol=0, atol=1e-9)


# -- the restricted-space flag ---------------------------------------------------------------
def _flag_batch(boxes: list[tuple[float, float]], reach: float) -> BatchParams:
    """One member per box ``(s_near, s_far)``: an axis-aligned box spanning those forward
    distances ahead of a leader at the origin heading +x, 20 m wide across the route (both
    sides), with ``R_det = reach`` and ``W_det = 30`` m."""
    rng = np.random.default_rng(1)
    P = random_batch(rng, len(boxes), 3, 1, 10.0)
    obs = [
        [obstacle_adapter.validate_python(
            {"shape": "box", "center": [(lo + hi) / 2, 0.0, 0.0], "size": [hi - lo, 20.0, 10.0]}
        )]
        for lo, hi in boxes
    ]  # fmt: skip
    ob = ObstacleParams.from_lists(obs)
    B = len(boxes)
    d_f, d_r, d_u = leader_frame(np.tile([1.0, 0.0, 0.0], (B, 1)))
    return replace(
        P, obstacles=ob, centers=ob.bounds()[0], radii=ob.bounds()[1], mask=ob.mask,
        d_f=d_f, d_r=d_r, d_u=d_u, det_range=np.full(B, reach), det_lateral=np.full(B, 30.0),
    )  # fmt: skip


def test_flag_counts_vertices_strictly_ahead_and_up_to_the_range() -> None:
    """A box behind the leader whose front face is at ``s = 0`` exactly: nothing strictly
    ahead, no flag; the same box just ahead, or with its back face at ``s = R_det`` exactly:
    flag; just beyond ``R_det``: none; straddling the leader: flag (its edges cross ``s =
    0``). Compiled and reference alike."""
    reach = 64.0
    beyond = math.nextafter(reach, math.inf)
    boxes = [(-8.0, 0.0), (0.0, 8.0), (reach, reach + 8.0), (beyond, beyond + 8.0), (-4.0, 4.0)]
    expected = [False, True, True, False, True]
    P = _flag_batch(boxes, reach)
    B = P.batch
    p = np.full((B, 3, 3), 500.0)
    args = (p, np.zeros_like(p), np.zeros((B, 3)), np.zeros_like(p))
    for search in ("all-pairs", "index"):
        assert step_numba.sample(P, *args, search=search).mode.tolist() == expected
    assert reference.sample(P, *args).mode.tolist() == expected


# -- moving obstacles ------------------------------------------------------------------------
def test_moving_sphere_is_where_its_closed_form_says() -> None:
    """A sphere moving at ``v`` from among 8 static ones to near 3 others: at sample ``k`` the
    clearance of a UAV near it is ``‖p − (c + v k Δt)‖ − ρ``, on both searches, up to the
    last sample (the tree's swept bound holds it there; its bound at ``t = 0`` is pruned
    once the three near the end are seen)."""
    v = np.array([3.0, -4.0, 1.0])
    moving = {"center": [0.0, 0.0, 0.0], "radius": 2.0, "velocity": v.tolist()}
    start = [{"center": [-20.0 - 10.0 * (j % 2), 20.0 + 10.0 * (j // 2 % 2), 12.0 * (j // 4)],
              "radius": 3.0} for j in range(8)]  # fmt: skip
    end = [{"center": c, "radius": 2.0} for c in ([95.0, -80, 20], [60.0, -115, 20],
                                                  [25.0, -80, 20])]  # fmt: skip
    static = start + end
    P = random_batch(np.random.default_rng(2), 1, 3, 1, 10.0)
    ob = ObstacleParams.from_lists([[obstacle_adapter.validate_python(o)
                                     for o in (*static, moving)]])  # fmt: skip
    P = replace(P, obstacles=ob, centers=ob.bounds()[0], radii=ob.bounds()[1], mask=ob.mask,
                dt=np.array([0.05]), d_obs=np.array([10.0]))  # fmt: skip
    for k in (0, 1, P.steps // 2, P.steps):  # at the last, 100 m from where it started
        centre = v * (k * 0.05)
        p = centre + np.array([[[4.0, 0.0, 0.0], [0.0, -7.0, 0.0], [0.0, 0.0, 8.0]]])
        want = np.linalg.norm(p[0] - centre, axis=1) - 2.0
        for search in ("all-pairs", "index"):
            s = step_numba.sample(P, p, p * 0, p[:, 0] - 90.0, p * 0, search=search, k=k)
            np.testing.assert_allclose(s.clearance[0], want, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="`k`"):
        step_numba.sample(P, p, p * 0, p[:, 0], p * 0, search="index", k=P.steps + 1)


def test_swept_bounds_hold_every_moving_obstacle_throughout() -> None:
    """Every part's bounding sphere at ``t ∈ [0, K Δt]`` lies inside the swept sphere."""
    rng = np.random.default_rng(3)
    P = random_batch(rng, 3, 2, 8, 40.0)
    mid, reach = records.swept_bounds(P)
    c0, r0 = P.obstacles.bounds()
    v = P.obstacles.velocity
    for f in np.linspace(0.0, 1.0, 11):
        t = f * P.steps * P.dt
        centre = c0 + v * t[:, None, None]
        gap = np.linalg.norm(centre - mid, axis=-1) + r0 - reach
        assert np.all(gap[P.obstacles.mask] <= 1e-9 * (1.0 + reach[P.obstacles.mask]))


# -- whole runs ------------------------------------------------------------------------------
def _mixed_scenarios() -> list[uavform.Scenario]:
    """Two members on the paper's settings: a bent corridor of two 2-segment walls, a pole,
    a yawed box and two crossing obstacles; and a shorter one with one wall and a moving
    cylinder (fewer obstacle slots and parts: padding)."""
    paper = uavform.load_scenario("paper", {"simulation.duration": 14.0})
    walls = [
        {"shape": "wall", "points": [[90.0, side * 17.0], [170.0, side * 17.0],
                                     [230.0, side * 23.0]],
         "thickness": 3.0, "bottom": 0.0, "top": 60.0}
        for side in (1.0, -1.0)
    ]  # fmt: skip
    rest = [
        {"shape": "cylinder", "center": [270.0, 9.0, 20.0], "radius": 3.0, "height": 50.0},
        {"shape": "box", "center": [300.0, -14.0, 20.0], "size": [10.0, 6.0, 40.0],
         "yaw": 30.0},
        {"center": [330.0, 50.0, 20.0], "radius": 3.0, "velocity": [0.0, -5.0, 0.0]},
        {"shape": "box", "center": [250.0, -50.0, 20.0], "size": [4.0, 4.0, 30.0],
         "velocity": [0.0, 5.0, 0.0]},
    ]  # fmt: skip
    other = [
        walls[0],
        {"shape": "cylinder", "center": [200.0, -40.0, 20.0], "radius": 4.0, "height": 40.0,
         "velocity": [0.0, 4.0, 0.0]},
    ]  # fmt: skip
    base = paper.to_dict()
    return [
        uavform.Scenario.model_validate({**base, "obstacles": walls + rest}),
        uavform.Scenario.model_validate(
            {**base, "obstacles": other, "simulation": {**base["simulation"], "duration": 11.0}}
        ),
    ]


@pytest.mark.parametrize("search", ["auto", "tree"])
def test_mixed_shape_runs_match_numpy(search: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole compiled run equals the reference's: positions and every recorded array
    within 1e-12 of their scale, modes identical, measures equal; the formation does switch
    to single file in the corridor and the obstacles push. ``tree``: every member on the
    obstacle tree (moving obstacles included)."""
    if search == "tree":
        monkeypatch.setattr(records, "ALL_PAIRS_OBSTACLES", 0)
    scs = _mixed_scenarios()
    params = BatchParams.from_scenarios(scs)
    assert engine.compiled_batch("numba", params, False)
    a = simulate_batch(scs, backend="numba")
    b = simulate_batch(scs, backend="numpy")
    for ra, rb in zip(a, b, strict=True):
        assert ra.provenance["backend"] == "numba" and rb.provenance["backend"] == "numpy"
        for name in RUN_ARRAYS:
            assert_run_close(getattr(ra, name), getattr(rb, name), name)
        np.testing.assert_array_equal(ra.mode, rb.mode)
        ma, mb = ra.metrics(), rb.metrics()
        assert ma.keys() == mb.keys()
        for key in ma:
            if isinstance(mb[key], float):
                assert ma[key] == pytest.approx(mb[key], rel=RTOL, abs=RTOL), key
            elif key != "provenance":
                assert ma[key] == mb[key], key
    first = b[0].metrics()
    assert 0.0 < first["single_file_fraction"] < 1.0
    assert first["min_obstacle_clearance"] < scs[0].control.d_obs


def test_check_memory_and_the_engine_agree_on_shapes() -> None:
    """A shape world is compiled when numba is asked for, and the memory check counts it so."""
    scs = _mixed_scenarios()
    assert engine.compiled_batch("auto", BatchParams.from_scenarios(scs), False)
    engine.check_memory(scs, backend="numba")
