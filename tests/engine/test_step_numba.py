"""The compiled backend against the numpy reference: same numbers, sample by sample and run by run.

The kernels reproduce numpy's rounding, so the comparisons are at a relative 1e-12 and in fact
find no difference at all. The neighbour searches (UAV grid, obstacle tree) are checked
against the all-pairs loops, and on a 20,000-UAV scene against local numpy references.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial import cKDTree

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
from uavform.config.obstacle_batch import ObstacleParams
from uavform.engine import reference
from uavform.engine.numba import loop as loop_numba
from uavform.engine.numba import step as step_numba
from uavform.model.forces import (
    collision_term,
    exact_views,
    obstacle_term,
    tracking_term,
)
from uavform.model.formation import restricted_space, smooth_offsets, target_offsets
from uavform.model.geometry import leader_frame, min_pair_distance, offsets_to_world
from uavform.model.leader import centre_error, leader_speed
from uavform.world.spheres import Spheres

KERNEL_MODULES = (
    "uavform.engine.numba.step",
    "uavform.engine.numba.loop",
    "uavform.engine.numba.measures",
    "uavform.engine.numba.command",
    "uavform.engine.numba.records",
    "uavform.engine.numba.neighbours",
    "uavform.engine.numba.obstacle_tree",
    "uavform.engine.numba.obstacles",
    "uavform.engine.numba.terms",
)


def assert_same(a: np.ndarray | None, b: np.ndarray | None, what: str) -> None:
    """Equal to a relative ``RTOL``, ``NaN`` and ``inf`` in the same places (``None``: on
    both sides)."""
    if a is None or b is None:
        assert a is None and b is None, f"{what}: present on one side only"
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    if a.dtype == bool:
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=0.0, equal_nan=True, err_msg=what)


def assert_same_sample(s: reference.Sample, r: reference.Sample, what: str = "") -> None:
    for name in SAMPLE_FIELDS:
        assert_same(getattr(s, name), getattr(r, name), f"{what} {name}")


# -- random batches ------------------------------------------------------------------------------
def make_params(
    rng: np.random.Generator,
    B: int,
    N: int,
    M: int,
    *,
    pad_uavs: bool = True,
    pad_obstacles: bool = True,
    span: float = 60.0,
    radius: tuple[float, float] = (0.0, 20.0),
) -> BatchParams:
    """A batch of ``B`` members with random gains, headings, offsets, obstacles and masks."""
    uav_mask = np.ones((B, N), dtype=bool)
    mask = np.ones((B, M), dtype=bool)
    for b in range(B):
        if pad_uavs and N > 1:
            uav_mask[b, rng.integers(1, N + 1) :] = False
        if pad_obstacles and M:
            mask[b, rng.integers(0, M + 1) :] = False
    angle = rng.uniform(0, 2 * np.pi, B)
    heading = np.stack([np.cos(angle), np.sin(angle), np.zeros(B)], axis=1)
    d_f, d_r, d_u = leader_frame(heading)
    v_shape = rng.uniform(-30, 30, (B, N, 3)) * uav_mask[..., None]
    single_file = rng.uniform(-30, 30, (B, N, 3)) * uav_mask[..., None]
    centers = rng.uniform(-span, span, (B, M, 3)) * mask[..., None]
    radii = rng.uniform(*radius, (B, M)) * mask
    v_min = rng.uniform(1, 15, B)

    def u(lo: float, hi: float) -> np.ndarray:
        return rng.uniform(lo, hi, B)

    return BatchParams(
        dt=u(0.005, 0.05), steps=10, steps_each=np.full(B, 10), uav_mask=uav_mask,
        start=rng.uniform(-10, 10, (B, 3)), d_f=d_f, d_r=d_r, d_u=d_u,
        v_ref=v_min + u(0, 20), lambda_s=u(0.1, 3), e_th=u(0, 5), e_scale=u(1, 20),
        v_shape=v_shape, single_file=single_file, smoothing=u(0.01, 1.0),
        det_range=u(10, 120), det_lateral=u(5, 60), kp=u(0.5, 8), kv=u(0.5, 8),
        k_obs=u(100, 5000), d_obs=u(5, 40), d_min=u(0.05, 2), k_col=u(10, 500),
        d_col=u(2, 20), v_min=v_min, v_max=v_min + u(20, 40), centers=centers, radii=radii,
        mask=mask, obstacles=ObstacleParams.spheres(centers, radii, mask),
    )  # fmt: skip


def make_state(
    rng: np.random.Generator, P: BatchParams, span: float = 60.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    B, N = P.batch, P.count
    p = rng.uniform(-span, span, (B, N, 3))
    v = rng.normal(0, 15, (B, N, 3))
    p_l = rng.uniform(-span, span, (B, 3))
    o_prev = rng.uniform(-30, 30, (B, N, 3))
    return p, v, p_l, o_prev


def both(P: BatchParams, p, v, p_l, o_prev, search: step_numba.Search = "auto"):
    return (
        step_numba.sample(P, p, v, p_l, o_prev, search=search),
        reference.sample(P, p, v, p_l, o_prev),
    )


@st.composite
def batches(draw: st.DrawFn):
    """A random batch and state, with coincident UAVs, UAVs at obstacle centres, a zero
    velocity command and UAVs at the leader sometimes."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    B, N, M = draw(st.integers(1, 3)), draw(st.integers(1, 7)), draw(st.integers(0, 6))
    P = make_params(rng, B, N, M, pad_uavs=draw(st.booleans()), pad_obstacles=draw(st.booleans()))
    p, v, p_l, o_prev = make_state(rng, P, span=draw(st.sampled_from([15.0, 60.0])))
    if N > 1 and draw(st.booleans()):
        p[:, 1] = p[:, 0]  # coincident UAVs (real or padding)
    if N > 2 and draw(st.booleans()):
        p[:, 2] = p[:, 0]  # three at one point
    if M and draw(st.booleans()):
        p[:, -1] = P.centers[:, 0]  # a UAV at an obstacle centre
    if draw(st.booleans()):
        p_l[:] = p[:, 0]  # leader on a UAV
    if draw(st.booleans()):
        v[:, 0] = 0.0
    return P, p, v, p_l, o_prev


# -- one sample ----------------------------------------------------------------------------------
@given(batches())
def test_sample_and_advance_match_numpy(batch) -> None:
    P, p, v, p_l, o_prev = batch
    s, r = both(P, p, v, p_l, o_prev)
    assert_same_sample(s, r)
    for a, b, name in zip(
        step_numba.advance(P, p, v, p_l, s),
        reference.advance(P, p, v, p_l, r),
        "p v p_l".split(),
        strict=True,
    ):
        assert_same(a, b, name)


@given(batches())
def test_index_path_matches_all_pairs(batch) -> None:
    P, p, v, p_l, o_prev = batch
    r = step_numba.sample(P, p, v, p_l, o_prev, search="all-pairs")
    assert_same_sample(step_numba.sample(P, p, v, p_l, o_prev, search="index"), r, "index")


def test_advance_takes_a_command_of_ones_own() -> None:
    """A driver's own command (a learning environment's action) steps like the reference."""
    rng = np.random.default_rng(2)
    P = make_params(rng, 3, 4, 2)
    p, v, p_l, o_prev = make_state(rng, P)
    s = reference.sample(P, p, v, p_l, o_prev)
    u = rng.normal(0.0, 30.0, p.shape)
    got = step_numba.advance_with(P, p, v, p_l, u, s.leader_velocity)
    want = reference.advance(P, p, v, p_l, replace(s, command=u))
    for a, b, name in zip(got, want, "p v p_l".split(), strict=True):
        assert_same(a, b, name)


def test_zero_velocity_command_falls_back_to_v_min_d_f() -> None:
    rng = np.random.default_rng(3)
    P = make_params(rng, 2, 3, 2)
    p, v, p_l, o_prev = make_state(rng, P)
    s = reference.sample(P, p, v, p_l, o_prev)
    s = replace(s, command=np.zeros_like(s.command))
    v0 = np.zeros_like(v)
    for a, b in zip(
        step_numba.advance(P, p, v0, p_l, s), reference.advance(P, p, v0, p_l, s), strict=True
    ):
        assert_same(a, b, "advance")


def test_nan_positions_spread_like_the_reference() -> None:
    rng = np.random.default_rng(4)
    P = make_params(rng, 3, 6, 4, pad_uavs=False)
    p, v, p_l, o_prev = make_state(rng, P)
    p[0, 2, 1] = np.nan  # a real UAV of member 0
    p[1, 5, :] = np.nan  # another member's last UAV
    with np.errstate(invalid="ignore"):
        for search in ("all-pairs", "index"):
            s, r = both(P, p, v, p_l, o_prev, search)
            assert_same_sample(s, r, search)


def test_no_obstacles_and_single_uav() -> None:
    rng = np.random.default_rng(5)
    for N, M in ((1, 0), (1, 3), (4, 0)):
        P = make_params(rng, 2, N, M)
        s, r = both(P, *make_state(rng, P))
        assert_same_sample(s, r, f"N={N} M={M}")


def test_sample_accepts_non_contiguous_state() -> None:
    rng = np.random.default_rng(6)
    P = make_params(rng, 2, 5, 3)
    p, v, p_l, o_prev = make_state(rng, P)
    pf = np.asfortranarray(p)
    s, r = both(P, pf, v[:, :, :], p_l, o_prev)
    assert_same_sample(s, r)


# -- neighbour search at scale -------------------------------------------------------------------
@pytest.mark.parametrize(
    ("n", "span", "m"),
    [(400, 60.0, 0), (300, 400.0, 120), (250, 4000.0, 40)],
    ids=["dense-cluster", "sparse-with-obstacles", "very-sparse"],
)
def test_grid_and_tree_match_all_pairs(n: int, span: float, m: int) -> None:
    rng = np.random.default_rng(n)
    P = make_params(rng, 2, n, m, pad_uavs=False, span=span, radius=(0.0, 30.0))
    p, v, p_l, o_prev = make_state(rng, P, span=span)
    p[:, 10] = p[:, 3]  # a coincident pair on the grid
    if m:
        p[:, 20] = P.centers[:, 0]
    auto = step_numba.sample(P, p, v, p_l, o_prev)  # grid (n > 32), tree when m > 32
    pairs = step_numba.sample(P, p, v, p_l, o_prev, search="all-pairs")
    assert_same_sample(auto, pairs, "auto vs all-pairs")
    assert_same_sample(auto, reference.sample(P, p, v, p_l, o_prev), "auto vs numpy")


@pytest.mark.parametrize("split", ["serial", "by-member", "by-uav"], ids=lambda s: f"threads-{s}")
def test_every_driver_matches_numpy(split: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Force each way of splitting the work (members share nothing, so all agree)."""
    never, always = 10**18, 0
    work, uavs = {
        "serial": (never, never),
        "by-member": (always, never),
        "by-uav": (always, always),
    }[split]
    monkeypatch.setattr(step_numba, "PARALLEL_WORK", work)
    monkeypatch.setattr(loop_numba, "UAV_PARALLEL", uavs)
    rng = np.random.default_rng(9)
    P = make_params(rng, 5, 120, 40, span=80.0)  # members with and without grid / tree
    p, v, p_l, o_prev = make_state(rng, P, span=80.0)
    p[:, 7] = p[:, 2]
    for call in range(4):  # threaded plans time both kernels in turn: serial, threaded, …
        s, r = both(P, p, v, p_l, o_prev)
        assert_same_sample(s, r, f"{split} call {call}")
        for a, b in zip(
            step_numba.advance(P, p, v, p_l, s), reference.advance(P, p, v, p_l, r), strict=True
        ):
            assert_same(a, b, f"{split} advance, call {call}")


def test_kernel_choice_probes_both_then_keeps_the_faster() -> None:
    calls: list[str] = []

    def fast(*_: object) -> None:
        calls.append("fast")

    def slow(*_: object) -> None:
        calls.append("slow")
        time.sleep(0.002)

    choice = loop_numba.Choice(slow, fast)
    for _ in range(2 * choice.PROBE + 6):
        choice()
    assert calls[: 2 * choice.PROBE] == ["slow", "fast"] * choice.PROBE
    assert calls[2 * choice.PROBE :] == ["fast"] * 6


def test_min_separation_on_a_sparse_lattice_is_exact() -> None:
    """No pair within ``d_col``: the grid must still find the exact minimum."""
    rng = np.random.default_rng(7)
    P = make_params(rng, 1, 27 * 8, 0, pad_uavs=False)
    d_col = float(P.d_col[0])
    g = np.stack(np.meshgrid(*[np.arange(6)] * 3, indexing="ij"), -1).reshape(-1, 3)[: P.count]
    for spacing in (1.0, 1.7, 9.0):
        p = (g * spacing * d_col + rng.uniform(-0.01, 0.01, (P.count, 3)))[None]
        s = step_numba.sample(P, p, p * 0.0, p[:, 0], P.v_shape)
        assert_same(s.min_separation, min_pair_distance(p), f"spacing {spacing}")


def test_sparse_20000_uav_scene_runs_on_the_grid() -> None:
    """One sample of 20,000 UAVs and 200 obstacles; checked against numpy on subsets."""
    rng = np.random.default_rng(8)
    n, m, span = 20_000, 200, 1200.0
    P = make_params(rng, 1, n, m, pad_uavs=False, pad_obstacles=False, span=span)
    P = replace(P, d_col=np.array([8.0]), d_obs=np.array([25.0]))
    p, v, p_l, o_prev = make_state(rng, P, span=span)
    s = step_numba.sample(P, p, v, p_l, o_prev)
    assert np.isfinite(s.command).all()
    nearest, _ = cKDTree(p[0]).query(p[0], k=2)  # rounds its own way: within 1e-15
    assert_same(s.min_separation, nearest[:, 1].min(keepdims=True), "min separation")
    # clearance: numpy's own formula in blocks
    world = Spheres.from_params(P)
    for lo in range(0, n, 2000):
        ref = world.distances(p[:, lo : lo + 2000]).min(axis=-1)
        assert_same(s.clearance[:, lo : lo + 2000], ref, "clearance")
    # commands of a subset: numpy on each UAV's neighbourhood, kept in index order
    t0 = np.zeros(1)
    chi = restricted_space(*world.detection(p_l, t0, (P.d_f, P.d_r, P.d_u), P.det_range,
                                            P.det_lateral))  # fmt: skip
    o_leader = smooth_offsets(o_prev, target_offsets(chi, P.v_shape, P.single_file), P.smoothing)
    o = offsets_to_world(o_leader, P.d_f, P.d_r, P.d_u)
    e_c = centre_error(p, p_l, o, P.uav_mask)
    v_l = leader_speed(e_c, P.v_ref, P.lambda_s, P.e_th, P.e_scale)[:, None] * P.d_f
    for got, want, what in ((s.mode, chi, "mode"), (s.offset_leader, o_leader, "offsets"),
                            (s.offset, o, "offset"), (s.centre_error, e_c, "e_c"),
                            (s.leader_velocity, v_l, "v_l")):  # fmt: skip
        assert_same(got, want, what)
    track = tracking_term(p, v, p_l[:, None] + o, v_l, P.kp, P.kv)
    for i in rng.choice(n, 60, replace=False):
        near = np.flatnonzero(np.linalg.norm(p[0] - p[0, i], axis=-1) < 3 * float(P.d_col[0]))
        sub = p[:, near]
        col = collision_term(sub, *exact_views(sub)[:1], P.k_col, P.d_col, P.d_min, P.d_r,
                             exact_views(sub)[1])[0, near == i][0]  # fmt: skip
        distance, normal = world.surface(p[:, [i]], t0, P.d_r)
        obs = obstacle_term(distance, normal, P.k_obs, P.d_obs, P.d_min, P.mask)
        assert_same(s.command[0, i], (track[0, i] + obs[0, 0]) + col, f"command of UAV {i}")


# -- whole runs ----------------------------------------------------------------------------------
#: Above this many UAV-steps × (UAVs + obstacles) the numpy reference takes minutes: such a
#: scenario runs with fewer UAVs and a shorter duration, unless UAVFORM_SLOW_TESTS is set.
FULL_RUN_BUDGET = 1e9


@pytest.mark.parametrize("name", sorted(uavform.builtin_scenarios()))
def test_full_run_matches_numpy(name: str) -> None:
    sc = uavform.load_scenario(name)
    n = sc.formation.count
    if n * (n + len(sc.obstacles)) * sc.steps > FULL_RUN_BUDGET and not os.environ.get(
        "UAVFORM_SLOW_TESTS"
    ):
        sc = uavform.load_scenario(name, {"formation.count": 120, "simulation.duration": 10.0})
    a = uavform.simulate(sc, backend="numba")
    b = uavform.simulate(sc, backend="numpy")
    for field in RUN_ARRAYS:
        assert_run_close(getattr(a, field), getattr(b, field), field)
    assert_summary_close(a.summary, b.summary)


def test_batch_of_mixed_members_matches_numpy() -> None:
    base = uavform.load_scenario("paper")
    scs = [
        base.with_overrides({"simulation.duration": 4.0}),
        uavform.load_scenario("open-field").with_overrides({"simulation.duration": 3.0}),
        base.with_overrides({"simulation.duration": 5.0, "leader.heading": [0.6, 0.8, 0.0]}),
    ]
    assert_batch_matches_numpy(scs)


# -- module behaviour ----------------------------------------------------------------------------
def test_auto_backend_is_numba_for_small_and_large_batches() -> None:
    from uavform.engine import loop as engine

    sc = uavform.load_scenario("paper")
    for batch in (1, 20):
        assert engine.compiled_batch("auto", BatchParams.from_scenarios([sc] * batch), False)
    swarmish = uavform.load_scenario("paper", {"formation.count": 40})
    assert engine.compiled_batch("auto", BatchParams.from_scenarios([swarmish]), False)


def test_import_raises_importerror_without_numba(monkeypatch: pytest.MonkeyPatch) -> None:
    for mod in KERNEL_MODULES:
        monkeypatch.delitem(sys.modules, mod, raising=False)
    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(ImportError):
        importlib.import_module("uavform.engine.numba.step")


def test_import_compiles_nothing() -> None:
    code = (
        f"import importlib\nms = [importlib.import_module(m) for m in {KERNEL_MODULES!r}]\n"
        "ds = [o for m in ms for o in vars(m).values() if hasattr(o, 'signatures')]\n"
        "assert len(ds) > 20, len(ds)\n"
        "assert not any(d.signatures for d in ds), [d for d in ds if d.signatures]\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# -- the whole-run loop --------------------------------------------------------------------
def test_one_compiled_loop_serves_every_plain_batch() -> None:
    """Small members, a member on the grid and one on the obstacle tree, in one batch."""
    paper = uavform.load_scenario("paper", {"simulation.duration": 3.0})
    many = [{"center": [60.0 + 9.0 * j, (-1) ** j * 40.0, 20.0], "radius": 3.0} for j in range(40)]
    scs = [
        paper,
        paper.with_overrides({"formation.count": step_numba.ALL_PAIRS_UAVS + 8,
                              "simulation.duration": 2.0}),
        uavform.load_scenario("open-field", {"simulation.duration": 2.5}),
        uavform.Scenario.model_validate({**paper.to_dict(), "obstacles": many}),
    ]  # fmt: skip
    assert_batch_matches_numpy(scs)


def test_wide_member_split_across_threads_matches_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """A member whose UAV tasks are split across threads (and probed against one thread)."""
    monkeypatch.setattr(loop_numba, "UAV_PARALLEL", 0)
    monkeypatch.setattr(loop_numba.Choice, "PROBE", 2)
    sc = uavform.load_scenario("swarm", {"formation.count": 600, "simulation.duration": 0.3})
    a = uavform.simulate(sc, backend="numba")
    b = uavform.simulate(sc, backend="numpy")
    for field in RUN_ARRAYS:
        assert_run_close(getattr(a, field), getattr(b, field), field)
    assert_summary_close(a.summary, b.summary)


@pytest.mark.parametrize("every", [1, 7])
def test_thinned_and_metrics_only_runs_match_numpy(every: int) -> None:
    base = uavform.load_scenario("narrow-passage")
    scs = [base, base.with_overrides({"simulation.duration": 11.0, "formation.count": 3})]
    for metrics_only in (False, True):
        a = uavform.engine.loop.simulate_batch(scs, backend="numba", record_every=every,
                                               metrics_only=metrics_only)  # fmt: skip
        b = uavform.engine.loop.simulate_batch(scs, backend="numpy", record_every=every,
                                               metrics_only=metrics_only)  # fmt: skip
        for ra, rb in zip(a, b, strict=True):
            np.testing.assert_array_equal(ra.step, rb.step)
            for field in RUN_ARRAYS:
                assert_run_close(getattr(ra, field), getattr(rb, field), field)
            assert_summary_close(ra.summary, rb.summary)


def test_progress_reports_chunks() -> None:
    sc = uavform.load_scenario("paper")
    calls: list[tuple[int, int]] = []
    uavform.simulate(sc, backend="numba", progress=lambda d, t: calls.append((d, t)))
    total = sc.steps + 1
    assert calls[-1] == (total, total)
    assert len(calls) == -(-total // loop_numba.CHUNK)
