"""The learning environments' numbers: the engine's own runs, closed forms, exact repeats and
the vector environment against single ones."""

from __future__ import annotations

import numpy as np
import pytest
from env_cases import short

from uavform import simulate
from uavform.envs import Features, FormationEnv, FormationVectorEnv

ZERO = np.zeros((5, 3), dtype=np.float32)


def _fly(env: FormationEnv, actions=None) -> tuple[np.ndarray, list[float]]:
    """Positions at every sample and rewards of one episode from reset(seed=0)."""
    env.reset(seed=0)
    ps, rewards = [env.episodes.p[0].copy()], []
    done, k = False, 0
    while not done:
        a = ZERO if actions is None else actions[k]
        _, r, term, trunc, _ = env.step(a)
        ps.append(env.episodes.p[0].copy())
        rewards.append(r)
        done, k = term or trunc, k + 1
    return np.array(ps), rewards


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_zero_residual_flies_the_paper_controller_run(backend: str) -> None:
    sc = short(seconds=3.0)
    run = simulate(sc, backend=backend)
    env = FormationEnv(sc, backend=backend)
    ps, _ = _fly(env)
    assert ps.shape == run.position.shape
    if backend == "numpy":  # the stepper's own numbers
        np.testing.assert_array_equal(ps, run.position)
    else:  # per-sample kernels against the whole-run loop (its C exp): 1e-12 of the scale
        scale = np.abs(run.position).max()
        assert np.abs(ps - run.position).max() <= 1e-12 * scale


def test_seeded_resets_repeat_exactly_and_other_seeds_differ(forest_sweep) -> None:
    env = FormationEnv(sweep=forest_sweep)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1, 1, size=(200, 5, 3)).astype(np.float32)

    def episode(seed: int) -> tuple[np.ndarray, np.ndarray, list[float]]:
        obs, _ = env.reset(seed=seed)
        first, sc = obs, env.episodes.scenarios[0]
        rewards = []
        for k in range(10):
            _, r, term, trunc, _ = env.step(actions[k])
            rewards.append(r)
            if term or trunc:
                break
        return first, np.array([o.center for o in sc.obstacles]), rewards

    a, b, c = episode(11), episode(11), episode(12)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert a[1].shape != c[1].shape or not np.array_equal(a[1], c[1])


@pytest.mark.parametrize("mode", ["residual", "direct"])
def test_the_vector_environment_equals_single_ones_step_by_step(forest_sweep, mode: str) -> None:
    B, steps = 4, 150  # 80 samples an episode: two or more episodes each, with autoresets
    vec = FormationVectorEnv(B, sweep=forest_sweep, action_mode=mode)
    singles = [FormationEnv(sweep=forest_sweep, action_mode=mode) for _ in range(B)]
    rng = np.random.default_rng(1)
    obs, _ = vec.reset(seed=40)
    firsts = [e.reset(seed=40 + b)[0] for b, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.array(firsts))
    done = [False] * B
    ended = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(B, 5, 3)).astype(np.float32)
        obs, rew, term, trunc, infos = vec.step(actions)
        for b, env in enumerate(singles):
            if done[b]:  # next-step autoreset: the single environment resets here
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(actions[b])
            np.testing.assert_array_equal(obs[b], o)
            assert rew[b] == r and term[b] == te and trunc[b] == tr
            done[b] = te or tr
            ended += done[b]
        if "outcome" in infos:
            assert set(np.flatnonzero(infos["_outcome"])) == {b for b in range(B) if done[b]}
    assert ended >= B  # every member started over at least once


def test_observation_closed_forms_at_the_start() -> None:
    sc = short(seconds=1.0)
    feats = Features(obstacles=2, neighbours=2, reach=50.0)
    env = FormationEnv(sc)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5, feats.size) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:, :6], 0.0, atol=1e-7)  # at its slot, at its velocity
    p = env.episodes.p[0]
    centres = np.array([o.center for o in sc.obstacles])
    radii = np.array([o.radius for o in sc.obstacles])
    for i in range(5):
        d = np.linalg.norm(p[i] - centres, axis=1) - radii
        order = np.argsort(d)[:2]
        np.testing.assert_allclose(obs[i, [6, 10]], np.clip(d[order] / 50.0, -1, 1), rtol=1e-6)
        n = (p[i] - centres[order[0]]) / np.linalg.norm(p[i] - centres[order[0]])
        # heading +x: the leader frame is (x, y, z)
        np.testing.assert_allclose(obs[i, 7:10], n, atol=1e-6)
        o = np.array(sc.formation.v_shape)
        rel = o - o[i]
        dist = np.linalg.norm(rel, axis=1)
        dist[i] = np.inf
        near = np.argsort(dist)[:2]
        np.testing.assert_allclose(obs[i, 14:17], rel[near[0]] / 50.0, atol=1e-6)
        np.testing.assert_allclose(obs[i, [17, 21]], dist[near] / 50.0, rtol=1e-6)
    assert obs[0, -1] == 0.0  # V-shape


def test_a_free_flight_earns_exactly_one_progress_per_step_and_nothing_else() -> None:
    sc = short(seconds=0.5, obstacles=[])
    env = FormationEnv(sc, weights={"progress": 1.0, "tracking": 0.0, "separation": 0.0,
                                    "clearance": 0.0, "effort": 0.0, "failure": 0.0})  # fmt: skip
    env.reset(seed=0)
    _, r, _, _, info = env.step(ZERO)
    assert r == pytest.approx(1.0, abs=1e-12)
    assert info["terms"]["tracking"] == pytest.approx(0.0, abs=1e-12)
    assert info["terms"]["separation"] == 0.0 and info["terms"]["clearance"] == 0.0
    assert info["terms"]["effort"] == pytest.approx(0.0, abs=1e-12)


def test_direct_zero_flies_straight_into_a_sphere_and_ends_at_the_first_contact() -> None:
    sphere = {"center": [60.0, 0.0, 20.0], "radius": 5.0}
    sc = short(seconds=4.0, obstacles=[sphere])
    env = FormationEnv(sc, action_mode="direct")
    env.reset(seed=0)
    p0, v0 = env.episodes.p[0].copy(), env.episodes.v[0].copy()
    dt = sc.simulation.dt
    ks = np.arange(0, 400)
    path = p0[None] + ks[:, None, None] * dt * v0[None]
    gap = np.linalg.norm(path - np.array(sphere["center"]), axis=-1) - sphere["radius"]
    first = int(np.flatnonzero((gap <= 0).any(axis=1))[0])
    k = 0
    while True:
        _, _, term, trunc, info = env.step(ZERO)
        k += 1
        if term or trunc:
            break
    assert term and info["contact"] and k == first
    assert info["terms"]["failure"] == -1.0 and not info["outcome"]["success"]
    np.testing.assert_allclose(env.episodes.p[0], path[first], rtol=1e-12)


def test_direct_actions_are_the_commanded_acceleration() -> None:
    sc = short(seconds=0.5, obstacles=[])
    env = FormationEnv(sc, action_mode="direct", action_scale=4.0)
    env.reset(seed=0)
    v0 = env.episodes.v[0].copy()
    a = np.zeros((5, 3), np.float32)
    a[:, 2] = 0.5
    env.step(a)
    want = np.broadcast_to(np.array([0, 0, 2.0]) * sc.simulation.dt, (5, 3))
    np.testing.assert_allclose(env.episodes.v[0] - v0, want, atol=1e-12)


def _features_by_hand(state, frame, surface, masks, scales, counts):
    """The feature table and the reward's sums, UAV by UAV, from their definitions."""
    p, v, p_l, offset, slot, command = state
    dist, normal, clearance = surface
    active, present, mode = masks
    v_max, d_col, reach, margin, accel = scales
    n_obs, n_nb = counts
    B, N = p.shape[:2]
    rows = np.zeros((B, N, 6 + 4 * n_obs + 4 * n_nb + 1))
    sums = np.zeros((B, 6))
    for b in range(B):
        R = frame[b]
        fly, there = np.flatnonzero(active[b]), np.flatnonzero(present[b])
        for i in there:
            for m in there[there > i]:
                sums[b, 0] += max(0.0, 1 - np.linalg.norm(p[b, m] - p[b, i]) / d_col[b])
        for i in fly:
            sums[b, 1] += min(np.linalg.norm(p[b, i] - p_l[b] - offset[b, i]) / reach, 1.0)
            sums[b, 2] += min(max(0.0, 1 - clearance[b, i] / margin), 2.0)
            sums[b, 3] += np.linalg.norm(command[b, i]) / accel
            row = [*(R @ (p[b, i] - p_l[b] - offset[b, i]) / reach),
                   *(R @ (v[b, i] - slot[b, i]) / v_max[b])]  # fmt: skip
            order = sorted((d, j) for j, d in enumerate(dist[b, i]) if np.isfinite(d))
            for q in range(n_obs):
                if q < len(order):
                    d, j = order[q]
                    row += [d / reach, *(R @ normal[b, i, j])]
                else:
                    row += [1.0, 0.0, 0.0, 0.0]
            near = sorted((np.linalg.norm(p[b, m] - p[b, i]), m) for m in there if m != i)
            for q in range(n_nb):
                if q < len(near):
                    d, m = near[q]
                    row += [*(R @ (p[b, m] - p[b, i]) / reach), d / reach]
                else:
                    row += [0.0, 0.0, 0.0, 1.0]
            row.append(float(mode[b]))
            rows[b, i] = np.clip(row, -1, 1)
        sums[b, 4] = len(fly)
        sums[b, 5] = float(bool(np.any(clearance[b, fly] <= 0)))
    return rows, sums


@pytest.mark.parametrize("seed", range(6))
def test_the_feature_kernel_is_its_table_and_the_sums_theirs(seed: int) -> None:
    from uavform.envs import kernels

    rng = np.random.default_rng(seed)
    B, N, M = int(rng.integers(1, 4)), int(rng.integers(1, 7)), int(rng.integers(0, 5))
    n_obs, n_nb = int(rng.integers(0, 4)), int(rng.integers(0, 4))
    p, v, offset, slot, command = (rng.uniform(-30, 30, size=(B, N, 3)) for _ in range(5))
    state = (p, v, rng.uniform(-30, 30, size=(B, 3)), offset, slot, command)
    q, _ = np.linalg.qr(rng.normal(size=(B, 3, 3)))  # orthonormal frames
    dist = rng.uniform(-10, 80, size=(B, N, M))
    dist[rng.uniform(size=dist.shape) < 0.3] = np.inf  # padding slots
    normal = rng.normal(size=(B, N, M, 3))
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    clearance = rng.uniform(-2, 12, size=(B, N))
    active = rng.uniform(size=(B, N)) > 0.25
    present = active | (rng.uniform(size=(B, N)) > 0.5)  # a failed UAV that holds its course
    mode = rng.uniform(size=B) > 0.5
    scales = (rng.uniform(20, 40, size=B), rng.uniform(4, 30, size=B), 50.0, 5.0, 7.0)
    out = np.empty((B, N, 6 + 4 * n_obs + 4 * n_nb + 1), dtype=np.float32)
    sums = np.empty((B, len(kernels.SUMS)))
    surface = (dist, normal, clearance)
    masks = (active, present, mode)
    kernels.features(state, np.ascontiguousarray(q), surface, masks, scales, (n_obs, n_nb), out,
                     sums)  # fmt: skip
    want, want_sums = _features_by_hand(state, q, surface, masks, scales, (n_obs, n_nb))
    np.testing.assert_allclose(out, want.astype(np.float32), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(sums, want_sums, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "overrides", "backend"),
    [
        ("paper", {"vehicle.model": "thrust-limited"}, "numba"),
        ("urban-corner", {}, "numba"),
        ("paper", {"disturbances.noise.position": 0.5, "disturbances.wind.velocity": [2.0, 0, 0]},
         "numpy"),
        ("narrow-passage", {"controller.safety_filter": "cbf"}, "numpy"),
    ],
)  # fmt: skip
def test_any_vehicle_route_disturbance_and_option_flies_the_engine_run(
    name: str, overrides: dict, backend: str
) -> None:
    sc = short(name, seconds=1.0, **overrides)
    run = simulate(sc, backend=backend)
    ps, _ = _fly(FormationEnv(sc, backend=backend))
    if run.provenance["backend"] == "numpy":
        np.testing.assert_array_equal(ps, run.position)
    else:
        assert np.abs(ps - run.position).max() <= 1e-12 * np.abs(run.position).max()


def test_a_controller_of_ones_own_flies_its_own_run_and_is_copied() -> None:
    from uavform.controllers import PaperController

    sc = short(seconds=1.0)
    mine = PaperController()
    run = simulate(sc, controller=PaperController())
    env = FormationEnv(sc, controller=mine)
    ps, _ = _fly(env)
    np.testing.assert_array_equal(ps, run.position)
    assert not hasattr(mine, "setup")  # the environment drove its own copy


def test_a_world_of_ones_own_is_what_the_uavs_observe() -> None:
    from uavform import BatchParams
    from uavform.world import Spheres

    sc = short(seconds=0.5)
    world = Spheres.from_params(BatchParams.from_scenarios([sc]))
    run = simulate(sc, world=world)
    env = FormationEnv(sc, world=world)
    ps, _ = _fly(env)
    np.testing.assert_array_equal(ps, run.position)
    assert env.episodes.world is not world  # its own copy, answering the same
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs, FormationEnv(sc).reset(seed=0)[0])
