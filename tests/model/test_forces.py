"""The command terms (eqs. 8–13): tracking, APF obstacle repulsion, inter-UAV repulsion.

References are independent: hand values, and central finite differences of the potentials
``U = K/2 (1/d − 1/d_0)²`` (the terms are ``F = −∇U`` where no regularisation applies).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from uavform.model.forces import (
    collision_term,
    exact_views,
    obstacle_potential,
    obstacle_term,
    tracking_term,
)
from uavform.world.spheres import Spheres

K_OBS, D_OBS, D_MIN = 2000.0, 25.0, 0.5
K_COL, D_COL = 350.0, 8.0
LEFT_X = np.array([0.0, 1.0, 0.0])  # d_r for the paper heading +x
LEFT_345 = np.array([-0.8, 0.6, 0.0])  # d_r for heading (0.6, 0.8, 0)


def a(x: float) -> np.ndarray:
    return np.array([x], dtype=np.float64)


def obs_term(p, centers, radii, k=K_OBS, d_obs=D_OBS, d_min=D_MIN, d_r=LEFT_X, mask=None):
    """One batch member: ``p`` (N, 3), ``centers`` (M, 3), ``radii`` (M,) → (N, 3)."""
    out = sphere_term(
        np.asarray(p, float)[None],
        np.asarray(centers, float).reshape(1, -1, 3),
        np.asarray(radii, float).reshape(1, -1),
        a(k),
        a(d_obs),
        a(d_min),
        np.asarray(d_r, float)[None],
        None if mask is None else np.asarray(mask)[None],
    )
    return out[0]


def sphere_term(p, centers, radii, k, d_obs, d_min, d_r, mask=None):
    """The obstacle term of spheres, batch first: the world's geometry into eqs. 9–10."""
    world = Spheres(centers, radii, np.ones(radii.shape, bool) if mask is None else mask)
    distance, normal = world.surface(p, np.zeros(len(p)), d_r)
    return obstacle_term(distance, normal, k, d_obs, d_min, mask)


def col_term(p, k=K_COL, d_col=D_COL, d_min=D_MIN, d_r=LEFT_X):
    pos = np.asarray(p, float)[None]
    seen, pairs = exact_views(pos)
    out = collision_term(pos, seen, a(k), a(d_col), a(d_min), np.asarray(d_r, float)[None], pairs)
    return out[0]


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


# -- tracking (eq. 8) --------------------------------------------------------------------------
def test_tracking_term_by_hand() -> None:
    p = np.array([[[0.0, 0.0, 20.0], [-15.0, 14.0, 21.0]]])
    v = np.array([[[25.0, 0.0, 0.0], [20.0, 1.0, 0.0]]])
    desired = np.array([[[1.0, 0.0, 20.0], [-15.0, 15.0, 20.0]]])
    v_l = np.array([[24.0, 0.0, 0.0]])
    got = tracking_term(p, v, desired, v_l, a(5.0), a(6.0))
    # 5·(p^d − p) + 6·(v_l − v)
    expected = [[[5.0 - 6.0, 0.0, 0.0], [24.0, 5.0 - 6.0, -5.0]]]
    np.testing.assert_allclose(got, expected, rtol=1e-15)


# -- obstacles (eqs. 9–10, 13) -----------------------------------------------------------------
def _u_obs(p: np.ndarray, centers: np.ndarray, radii: np.ndarray, k: float, d_obs: float) -> float:
    total = 0.0
    for c, rho in zip(centers, radii, strict=True):
        d = math.dist(p, c) - rho
        if d < d_obs:
            total += 0.5 * k * (1.0 / d - 1.0 / d_obs) ** 2
    return total


def _grad(f, p: np.ndarray, h: float) -> np.ndarray:
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (f(p + e) - f(p - e)) / (2 * h)
    return g


@given(
    st.integers(0, 2**32 - 1),
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=3),
    st.floats(1.0, 40.0),
    st.floats(100.0, 5000.0),
    st.floats(5.0, 40.0),
)
def test_obstacle_term_is_minus_gradient_of_potential(
    seed: int, fractions: list, rho0: float, k: float, d_obs: float
) -> None:
    rng = np.random.default_rng(seed)
    d_min = 0.5
    p = rng.uniform(-50, 50, size=3)
    centers, radii = [], []
    for j, frac in enumerate(fractions):  # obstacle j at surface distance d_j ∈ [d_min, d_obs)
        rho = rho0 * (1 + j)
        d = d_min * 1.01 + frac * (0.99 * d_obs - 1.01 * d_min)
        centers.append(p - (rho + d) * _unit(rng))
        radii.append(rho)
    centers_a, radii_a = np.array(centers), np.array(radii)
    assume(all(math.dist(p, c) - r > 1.005 * d_min for c, r in zip(centers, radii, strict=True)))

    def potential(x: np.ndarray) -> float:
        return _u_obs(x, centers_a, radii_a, k, d_obs)

    f_fd = -_grad(potential, p, 1e-6)
    got = obs_term(p[None], centers_a, radii_a, k=k, d_obs=d_obs, d_min=d_min)[0]
    scale = k / d_min**3
    np.testing.assert_allclose(got, f_fd, rtol=1e-5, atol=1e-8 * scale)
    # and the library's own potential is the same function
    distance = Spheres(centers_a[None], radii_a[None], np.ones((1, len(radii_a)), bool)).distances(
        p[None, None]
    )
    lib_u = obstacle_potential(distance, a(k), a(d_obs))
    assert float(lib_u[0, 0]) == pytest.approx(potential(p), rel=1e-12)


def test_obstacle_term_by_hand() -> None:
    # UAV 10 m from the surface of a radius-5 sphere, straight along +x.
    got = obs_term([[15.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [5.0])
    mag = 2000.0 * (1 / 10 - 1 / 25) / 100  # = 1.2
    np.testing.assert_allclose(got, [[mag, 0.0, 0.0]], rtol=1e-14)


@pytest.mark.parametrize(
    "distance", [25.0, 25.0 + 1e-9, 40.0, 1e6], ids=["at-d_obs", "just-beyond", "far", "very-far"]
)
def test_obstacle_term_vanishes_from_d_obs_on(distance: float) -> None:
    p = [[5.0 + distance, 0.0, 0.0]]
    np.testing.assert_array_equal(obs_term(p, [[0.0, 0.0, 0.0]], [5.0]), np.zeros((1, 3)))


REG = 2000.0 * (1 / 0.5 - 1 / 25) / 0.25  # regularised magnitude at d_reg = d_min


@pytest.mark.parametrize(
    "d", [0.5, 0.3, 1e-9, 0.0, -0.5, -4.0], ids=["at-d_min", "below", "tiny", "on-surface",
                                                 "inside", "deep-inside"]
)  # fmt: skip
def test_obstacle_term_is_regularised_below_d_min(d: float) -> None:
    n = np.array([0.6, 0.0, -0.8])
    c = np.array([10.0, -3.0, 20.0])
    rho = 5.0
    p = c + (rho + d) * n
    got = obs_term([p], [c], [rho])[0]
    np.testing.assert_allclose(got, REG * n, rtol=1e-12)


@pytest.mark.parametrize(
    ("d_r", "label"), [(LEFT_X, "heading-x"), (LEFT_345, "heading-3-4")], ids=lambda x: str(x)
)
def test_obstacle_term_at_the_centre_pushes_along_d_r(d_r: np.ndarray, label: str) -> None:
    c = [100.0, 50.0, 20.0]
    got = obs_term([c, [100.0, 50.0 + 35.0, 20.0]], [c], [5.0], d_r=d_r)
    np.testing.assert_allclose(got[0], REG * d_r, rtol=1e-12)
    np.testing.assert_array_equal(got[1], 0.0)  # 30 m from the surface: beyond d_obs
    assert np.all(np.isfinite(got))


def test_obstacle_terms_add_over_obstacles_and_mask_switches_off() -> None:
    centers = [[-15.0, 0.0, 0.0], [0.0, 15.0, 0.0], [0.0, 0.0, 0.5]]
    radii = [5.0, 5.0, 0.0]
    p = [[0.0, 0.0, 0.0]]
    mag = 2000.0 * (1 / 10 - 1 / 25) / 100
    got = obs_term(p, centers, radii, mask=[True, True, False])
    np.testing.assert_allclose(got, [[mag, -mag, 0.0]], rtol=1e-14)
    got_all = obs_term(p, centers, radii)
    assert got_all[0, 2] < -1000.0  # the unmasked radius-0 slot does push


def test_obstacle_term_reads_gains_per_batch_member() -> None:
    p = np.array([[[15.0, 0.0, 0.0]], [[15.0, 0.0, 0.0]]])
    centers, radii = np.zeros((2, 1, 3)), np.full((2, 1), 5.0)
    got = sphere_term(
        p,
        centers,
        radii,
        np.array([2000.0, 1000.0]),
        np.array([25.0, 20.0]),
        np.array([0.5, 0.5]),
        np.array([LEFT_X, LEFT_X]),
    )
    np.testing.assert_allclose(got[:, 0, 0], [1.2, 1000.0 * (1 / 10 - 1 / 20) / 100], rtol=1e-14)


def test_obstacle_clearance_by_hand() -> None:
    p = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    c = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    got = Spheres(c, np.array([1.0, 2.0]), np.ones(2, bool)).distances(p)
    np.testing.assert_allclose(got, [[-1.0, 1.0], [4.0, 2.0]], rtol=1e-15)


# -- other UAVs (eqs. 11–12) -------------------------------------------------------------------
grid = st.integers(-40, 40).map(lambda i: 0.25 * i)  # separations are 0 or ≥ 0.25 m
grid_point = st.tuples(grid, grid, grid)


@given(
    st.lists(grid_point, min_size=2, max_size=7),
    st.floats(0.0, 2000.0),
    st.floats(1.0, 20.0),
    st.sampled_from([LEFT_X, LEFT_345]),
)
def test_collision_forces_sum_to_zero(points: list, k: float, d_col: float, d_r) -> None:
    u = col_term(points, k=k, d_col=d_col, d_r=d_r)
    assert u.shape == (len(points), 3)
    assert np.all(np.isfinite(u))
    scale = np.abs(u).sum()
    np.testing.assert_allclose(u.sum(axis=0), 0.0, atol=1e-12 * (1.0 + scale))


@given(st.lists(grid_point, min_size=2, max_size=6, unique=True), st.floats(1.0, 20.0))
def test_collision_term_is_minus_gradient_of_pair_potential(points: list, d_col: float) -> None:
    p = np.array(points)
    dist = np.linalg.norm(p[:, None] - p[None], axis=-1)
    off = ~np.eye(len(p), dtype=bool)
    # keep away from the kink at d_col so the finite difference is clean
    assume(np.all(np.abs(dist[off] - d_col) > 1e-3))

    def potential_of(i: int):
        def u(x: np.ndarray) -> float:
            total = 0.0
            for m, q in enumerate(p):
                d = math.dist(x, q)
                if m != i and d < d_col:
                    total += 0.5 * K_COL * (1.0 / d - 1.0 / d_col) ** 2
            return total

        return u

    got = col_term(p, d_col=d_col)
    for i in range(len(p)):
        f_fd = -_grad(potential_of(i), p[i], 1e-7)
        np.testing.assert_allclose(got[i], f_fd, rtol=1e-5, atol=1e-5)


def test_collision_pair_by_hand() -> None:
    got = col_term([[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]])
    mag = 350.0 * (1 / 4 - 1 / 8) / 16
    np.testing.assert_allclose(got, [[0.0, -mag, 0.0], [0.0, mag, 0.0]], rtol=1e-14)


@pytest.mark.parametrize(
    "distance", [8.0, 8.0 + 1e-9, 15.0 * math.sqrt(2)], ids=["at-d_col", "just-beyond", "paper-V"]
)
def test_collision_term_vanishes_from_d_col_on(distance: float) -> None:
    got = col_term([[1.0, 2.0, 3.0], [1.0 + distance, 2.0, 3.0]])
    np.testing.assert_array_equal(got, np.zeros((2, 3)))


COINCIDENT = 350.0 * (1 / 0.5 - 1 / 8) / 0.25  # magnitude with d_im = d_min


@pytest.mark.parametrize("d_r", [LEFT_X, LEFT_345], ids=["heading-x", "heading-3-4"])
def test_coincident_pair_pushed_along_plus_minus_d_r(d_r: np.ndarray) -> None:
    got = col_term([[5.0, 5.0, 20.0], [5.0, 5.0, 20.0], [50.0, 0.0, 20.0]], d_r=d_r)
    np.testing.assert_allclose(got[0], COINCIDENT * d_r, rtol=1e-12)  # i < m: +d_r
    np.testing.assert_allclose(got[1], -COINCIDENT * d_r, rtol=1e-12)  # i > m: −d_r
    np.testing.assert_array_equal(got[2], 0.0)


def test_three_coincident_uavs() -> None:
    got = col_term(np.zeros((3, 3)))
    # UAV 0: +d_r from both; UAV 1: −d_r from 0, +d_r from 2; UAV 2: −d_r from both
    np.testing.assert_allclose(got, [[0, 2 * COINCIDENT, 0], [0, 0, 0], [0, -2 * COINCIDENT, 0]])


def test_single_uav_feels_no_collision_term() -> None:
    np.testing.assert_array_equal(col_term([[0.0, 0.0, 0.0]]), np.zeros((1, 3)))


def test_near_coincident_uavs_give_a_finite_command() -> None:
    with np.errstate(all="ignore"):
        got = col_term([[0.0, 0.0, 20.0], [1e-110, 0.0, 20.0]])
    assert np.all(np.isfinite(got))
