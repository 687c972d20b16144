"""The sphere world against closed forms: signed distance, normal, clearance, detection."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavform.world import Spheres, World

coord = st.floats(-100.0, 100.0, allow_nan=False)


@given(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord), st.floats(0.1, 30.0))
def test_surface_is_distance_minus_radius_along_the_unit_normal(p, c, rho) -> None:  # type: ignore[no-untyped-def]
    p_a, c_a = np.array(p), np.array(c)
    world = Spheres(c_a.reshape(1, 1, 3), np.array([[rho]]), np.ones((1, 1), bool))
    d, n = world.surface(p_a.reshape(1, 1, 3), np.zeros(1), np.array([[0.0, 1.0, 0.0]]))
    r = np.linalg.norm(p_a - c_a)
    assert d[0, 0, 0] == pytest.approx(r - rho, abs=1e-9)
    if r > 1e-9:
        np.testing.assert_allclose(n[0, 0, 0], (p_a - c_a) / r, atol=1e-12)
        # the point lies on the ray from the centre, at the surface plus d
        np.testing.assert_allclose(c_a + (rho + d[0, 0, 0]) * n[0, 0, 0], p_a, atol=1e-9)


def test_the_normal_at_the_centre_is_the_fallback() -> None:
    world = Spheres(np.zeros((1, 1, 3)), np.array([[2.0]]), np.ones((1, 1), bool))
    d, n = world.surface(np.zeros((1, 1, 3)), np.zeros(1), np.array([[0.0, 1.0, 0.0]]))
    assert d[0, 0, 0] == -2.0
    np.testing.assert_array_equal(n[0, 0, 0], [0.0, 1.0, 0.0])


def test_clearance_skips_padding_and_is_inf_without_obstacles() -> None:
    centers = np.array([[[10.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    world = Spheres(centers, np.array([[2.0, 0.0]]), np.array([[True, False]]))
    got = world.clearance(np.zeros((1, 1, 3)), np.zeros(1))
    assert got[0, 0] == pytest.approx(8.0)
    empty = Spheres(np.zeros((1, 0, 3)), np.zeros((1, 0)), np.zeros((1, 0), bool))
    assert empty.clearance(np.zeros((1, 3, 3)), np.zeros(1)).tolist() == [[np.inf] * 3]


def test_detection_reads_the_leader_frame() -> None:
    """Obstacles 50 m ahead, 30 m to the left and right: valid, with the sign of their side."""
    d_f = np.array([[0.0, 1.0, 0.0]])  # heading +y: left is −x
    d_r = np.array([[-1.0, 0.0, 0.0]])
    d_u = np.array([[0.0, 0.0, 1.0]])
    centers = np.array([[[-30.0, 50.0, 20.0], [30.0, 50.0, 20.0], [0.0, -50.0, 20.0]]])
    world = Spheres(centers, np.full((1, 3), 10.0), np.ones((1, 3), bool))
    left, right = world.detection(
        np.array([[0.0, 0.0, 20.0]]), np.zeros(1), (d_f, d_r, d_u), np.array([75.0]),
        np.array([40.0]),
    )  # fmt: skip
    assert left.tolist() == [[True, False, False]]  # the third is behind
    assert right.tolist() == [[False, True, False]]


def test_behind_is_the_far_side_plus_margin() -> None:
    world = Spheres(np.array([[[100.0, 0.0, 0.0]]]), np.array([[10.0]]), np.ones((1, 1), bool))
    p = np.array([[[109.0, 5.0, 0.0], [111.5, 0.0, 0.0]]])
    got = world.behind(p, np.zeros(1), np.array([[1.0, 0.0, 0.0]]), np.array([1.0]))
    assert got[0, :, 0].tolist() == [True, False]


def test_a_world_is_a_world() -> None:
    assert issubclass(Spheres, World)


class _Shifted(Spheres):
    """The scenario's spheres 1,000 m to the side: a world of one's own, passed in."""

    def __init__(self, base: Spheres) -> None:
        super().__init__(base.centers + np.array([0.0, 1000.0, 0.0]), base.radii, base.mask)


def test_a_world_passed_in_is_the_one_flown() -> None:
    import uavform
    from uavform.config.batch import BatchParams

    sc = uavform.load_scenario("head-on", {"simulation.duration": 8.0})
    world = _Shifted(Spheres.from_params(BatchParams.from_scenarios([sc])))
    moved = uavform.simulate(sc, world=world)
    assert moved.metrics()["obstacle_contacts"] == 0
    assert moved.metrics()["min_obstacle_clearance"] > 900.0  # measured in the world flown
    assert not moved.command.any()  # nothing near: the V flies at v_ref
    assert uavform.simulate(sc).metrics()["min_obstacle_clearance"] < 100.0
    with pytest.raises(ValueError, match="world"):
        uavform.simulate_batch([sc, sc], world=world)
