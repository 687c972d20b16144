"""The learning environments on compiled features: a built-in world's obstacle features from
its parts equal those of the world's numpy ``surface`` query bit for bit (a world of one's own
still answers through it), and the compiled reward bookkeeping equals its numpy definition."""

from __future__ import annotations

import numpy as np
import pytest
from env_cases import short

from uavform import Scenario
from uavform.config.batch import BatchParams
from uavform.config.obstacles import obstacle_adapter
from uavform.engine.numba import records
from uavform.envs import FormationEnv, FormationVectorEnv, feature_threads, kernels, step_kernels
from uavform.envs.observation import observe
from uavform.envs.reward import TERMS, Weights, failed, reward_terms
from uavform.world import Shapes
from uavform.world.shapes import builtin_world

#: Built-in scenarios of every shape: spheres (at rest: the Spheres world), cylinders, boxes
#: on a route, walls straight and along a route, a moving sphere.
SHAPED = ("paper", "pole-forest", "urban-corner", "walled-corridor", "zigzag-canyon",
          "crossing-traffic", "urban-street")  # fmt: skip


def _mixed() -> Scenario:
    """Spheres, a box, a cylinder and a wall in one world, some of them moving."""
    sc = short("paper", seconds=6.0)
    extra = [
        {"shape": "box", "center": [160.0, 12.0, 20.0], "size": [20.0, 8.0, 30.0], "yaw": 30.0,
         "velocity": [-2.0, 0.5, 0.0]},
        {"shape": "cylinder", "center": [120.0, -10.0, 20.0], "radius": 3.0, "height": 30.0},
        {"shape": "wall", "points": [[200.0, -20.0], [220.0, -5.0], [240.0, -25.0]],
         "thickness": 2.0, "bottom": 0.0, "top": 40.0, "velocity": [0.0, 1.0, 0.0]},
        {"center": [90.0, 8.0, 20.0], "radius": 4.0, "velocity": [-3.0, 0.0, 0.0]},
    ]  # fmt: skip
    obstacles = [*sc.obstacles, *(obstacle_adapter.validate_python(o) for o in extra)]
    return sc.model_copy(update={"obstacles": obstacles})


def _scenario(name: str) -> Scenario:
    return _mixed() if name == "mixed" else short(name, seconds=6.0)


def _numpy_observation(ep: object, task: object, command: np.ndarray) -> tuple:
    """The observation through the world's numpy ``surface`` query."""
    parts = ep.parts  # type: ignore[attr-defined]
    ep.parts = lambda: None  # type: ignore[attr-defined]
    try:
        return observe(ep, task.config.features, command, task._scales)  # type: ignore[arg-type,attr-defined]
    finally:
        ep.parts = parts  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", [*SHAPED, "mixed"])
def test_compiled_obstacle_features_are_the_numpy_surface_ones_bit_for_bit(name: str) -> None:
    sc = _scenario(name)
    vec = FormationVectorEnv(3, sc, obstacles=4, reach=400.0)
    vec.reset(seed=1)
    rng = np.random.default_rng(1)
    n = sc.formation.count
    checked = 0
    for _ in range(120):
        vec.step(rng.uniform(-1, 1, (3, n, 3)).astype(np.float32))
        ep, task = vec.episodes, vec.task
        assert ep.parts() is not None
        u = rng.normal(size=ep.p.shape)
        got, got_sums = observe(ep, task.config.features, u, task._scales)
        want, want_sums = _numpy_observation(ep, task, u)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(got_sums, want_sums)
        checked += int(np.any(np.abs(got[..., 6:22]) < 1.0))
    assert checked > 0  # some obstacle was within reach


@pytest.mark.parametrize("name", [*SHAPED, "mixed"])
def test_compiled_surface_is_the_worlds_bit_for_bit_in_float64(name: str) -> None:
    sc = _scenario(name)
    P = BatchParams.from_scenarios([sc, sc])
    world = builtin_world(P)
    rng = np.random.default_rng(2)
    B, N = 2, 300
    points = rng.uniform(-50, 450, (B, N, 3))
    points[..., 2] = rng.uniform(-10, 70, (B, N))
    centres = P.obstacles.center[:, :, 0, :]
    points[:, : centres.shape[1]] = centres  # at a part's centre: the fallback normal
    t = rng.uniform(0, 20, B)
    fallback = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
    want_d, want_n = world.surface(points, t, fallback)
    real = world.mask[:, None, :]
    got_d, got_n = np.empty_like(want_d), np.empty_like(want_n)
    parts = kernels.Parts(records.pack_parts(P.obstacles), np.ascontiguousarray(world.mask), t,
                          isinstance(world, Shapes))  # fmt: skip
    kernels.surfaces(points, parts, fallback, got_d, got_n)
    np.testing.assert_array_equal(got_d, np.where(real, want_d, np.inf))
    np.testing.assert_array_equal(got_n, np.where(real[..., None], want_n, 0.0))
    assert np.array_equal(np.signbit(got_n), np.signbit(np.where(real[..., None], want_n, 0.0)))


class _OwnWorld(Shapes):
    """A world of one's own (here: the shapes world, answering through Python)."""

    calls = 0

    def surface(self, points, t, fallback):  # type: ignore[no-untyped-def]
        type(self).calls += 1
        return super().surface(points, t, fallback)


def test_a_world_of_ones_own_answers_through_its_surface_query_with_the_same_numbers() -> None:
    sc = _mixed()
    world = _OwnWorld.of_scenario(sc)
    own = FormationEnv(sc, world=world, obstacles=3)
    built = FormationEnv(sc, obstacles=3)
    a, _ = own.reset(seed=0)
    b, _ = built.reset(seed=0)
    assert own.episodes.parts() is None and built.episodes.parts() is not None
    rng = np.random.default_rng(3)
    _OwnWorld.calls = 0
    for _ in range(60):
        act = rng.uniform(-1, 1, (sc.formation.count, 3)).astype(np.float32)
        a, ra, *_ = own.step(act)
        b, rb, *_ = built.step(act)
        np.testing.assert_array_equal(a, b)
        assert ra == rb
    assert _OwnWorld.calls >= 60


def test_the_threaded_feature_kernel_is_the_serial_one() -> None:
    sc = _mixed()
    vec = FormationVectorEnv(6, sc, obstacles=3)
    vec.reset(seed=4)
    for _ in range(30):
        vec.step(np.zeros((6, 5, 3), np.float32))
    ep, task = vec.episodes, vec.task
    u = np.ones_like(ep.p)
    a = observe(ep, task.config.features, u, task._scales, kernels.fill)
    b = observe(ep, task.config.features, u, task._scales, feature_threads.fill_threaded)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.parametrize(("N", "seed"), [(1, 0), (5, 1), (12, 2), (300, 3)])
def test_the_compiled_reward_and_endings_are_their_numpy_definitions(N: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    B = 7
    sc = short(seconds=1.0, **{"formation.count": N}) if N > 1 else short(seconds=1.0)
    P = BatchParams.from_scenarios([sc] * B)
    N = P.count
    before, after = rng.normal(size=(B, N, 3)) * 5, rng.normal(size=(B, N, 3)) * 5
    fly0, fly1 = rng.uniform(size=(B, N)) > 0.2, rng.uniform(size=(B, N)) > 0.2
    tangent = rng.normal(size=(B, 3))
    sums = rng.uniform(0, 3, size=(B, len(kernels.SUMS)))
    sums[:, 5] = rng.uniform(size=B) > 0.6
    sums[:, 4] = np.floor(sums[:, 4])
    sep = rng.uniform(0, 10, B)
    sep[0] = np.nan
    floor = np.full(B, 2.0)
    k = rng.integers(0, 120, B)
    restart = rng.uniform(size=B) > 0.7
    weights = Weights(tracking=0.3, failure=7.0)
    w = np.array([getattr(weights, t) for t in TERMS])
    terms, reward, flags = np.empty((6, B)), np.empty(B), np.empty((4, B), dtype=bool)
    ret, length = rng.normal(size=B), rng.integers(0, 50, B)
    touched, closest = rng.uniform(size=B) > 0.5, rng.uniform(1, 20, B)
    outcome = (ret.copy(), length.copy(), touched.copy(), closest.copy())
    step_kernels.settle((before, after, fly0, fly1, tangent), sums,
                   (sep, floor, k, P.steps_each, P.v_ref, P.dt), w, restart, terms, reward,
                   flags, outcome, step_kernels.settle_room(N))  # fmt: skip
    contact = sums[:, 5] > 0
    ended = failed(contact, sep, floor)
    want = reward_terms(P, sums, (before, after, fly0 & fly1, tangent), ended)
    total = weights.total(want)
    keep = ~restart
    for i, name in enumerate(TERMS):
        np.testing.assert_array_equal(terms[i][keep], want[name][keep])
        assert np.array_equal(np.signbit(terms[i][keep]), np.signbit(want[name][keep]))
        assert np.all(terms[i][restart] == 0.0)
    np.testing.assert_array_equal(reward[keep], total[keep])
    np.testing.assert_array_equal(flags[0][keep], ended[keep])
    np.testing.assert_array_equal(flags[1][keep], ((k >= P.steps_each) & ~ended)[keep])
    np.testing.assert_array_equal(flags[2][keep], contact[keep])
    assert not flags[:, restart].any()
    s = np.where(np.isnan(sep), np.inf, sep)
    np.testing.assert_array_equal(outcome[0], np.where(restart, 0.0, ret + total))
    np.testing.assert_array_equal(outcome[1], np.where(restart, 0, length + 1))
    np.testing.assert_array_equal(outcome[2], np.where(restart, contact, touched | contact))
    np.testing.assert_array_equal(outcome[3], np.where(restart, s, np.minimum(closest, s)))


@pytest.mark.parametrize("seed", range(8))
def test_nearest_obstacles_and_neighbours_on_ties_come_lower_index_first(seed: int) -> None:
    from test_env_numbers import _features_by_hand

    rng = np.random.default_rng(seed)
    B, N, M = 3, int(rng.integers(2, 7)), int(rng.integers(1, 7))
    n_obs, n_nb = int(rng.integers(0, 4)), int(rng.integers(0, 4))
    p = rng.integers(-2, 3, size=(B, N, 3)).astype(np.float64)  # coincident UAVs, equal gaps
    v, offset, slot, command = (rng.uniform(-30, 30, size=(B, N, 3)) for _ in range(4))
    state = (p, v, rng.uniform(-3, 3, size=(B, 3)), offset, slot, command)
    q, _ = np.linalg.qr(rng.normal(size=(B, 3, 3)))
    dist = rng.integers(0, 3, size=(B, N, M)).astype(np.float64)  # many equal distances
    dist[rng.uniform(size=dist.shape) < 0.25] = np.inf
    dist[rng.uniform(size=dist.shape) < 0.1] = np.nan
    normal = rng.normal(size=(B, N, M, 3))
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    active = rng.uniform(size=(B, N)) > 0.2
    masks = (active, active | (rng.uniform(size=(B, N)) > 0.5), np.zeros(B, bool))
    scales = (np.full(B, 30.0), np.full(B, 8.0), 50.0, 5.0, 7.0)
    clearance = rng.uniform(-2, 12, size=(B, N))
    out = np.empty((B, N, 6 + 4 * n_obs + 4 * n_nb + 1), dtype=np.float32)
    sums = np.empty((B, len(kernels.SUMS)))
    kernels.features(state, np.ascontiguousarray(q), (dist, normal, clearance), masks, scales,
                     (n_obs, n_nb), out, sums)  # fmt: skip
    hand = np.where(np.isnan(dist), np.inf, dist)  # by hand, NaN is never near
    want, _ = _features_by_hand(state, q, (hand, normal, clearance), masks, scales,
                                (n_obs, n_nb))  # fmt: skip
    np.testing.assert_allclose(out, want.astype(np.float32), rtol=1e-6, atol=1e-6)
