"""Members of the vector environment restarted on new draws take them in place: their rows of
the batch and of the kernels' packing are overwritten, which equals a batch made anew (bit for
bit, every output), and a draw that does not fit makes a new batch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from env_cases import short

import uavform
from uavform.config.batch import BatchParams
from uavform.config.obstacle_batch import ObstacleParams
from uavform.engine.numba import records
from uavform.envs import FormationVectorEnv
from uavform.envs.episodes import CompiledEpisodes


def _twins(sweep: Path, B: int, **options: object) -> tuple[FormationVectorEnv, FormationVectorEnv]:
    """Two vector environments of ``sweep`` at the same seed: the first restarts members in
    place, the second makes a new batch at every restart."""
    a = FormationVectorEnv(B, sweep=sweep, **options)
    b = FormationVectorEnv(B, sweep=sweep, **options)
    a.reset(seed=11)
    b.reset(seed=11)
    b.episodes.in_place = False
    return a, b


def _assert_packing_is_a_rebuilds(ep: CompiledEpisodes) -> None:
    """The batch and the kernels' packing of it are those of a batch made anew from every
    member's current scenario."""
    P = ep.params
    size = P.obstacles.kind.shape[1:]
    rows = [ObstacleParams.from_lists([sc.obstacles]) for sc in ep.scenarios]
    fresh = BatchParams.from_scenarios(ep.scenarios, ObstacleParams.stack(rows, size))
    assert fresh.obstacles.kind.shape == P.obstacles.kind.shape  # padded as the batch is
    for name in ("dt", "steps_each", "uav_mask", "start", "d_f", "v_ref", "v_shape", "kp",
                 "d_col", "v_max", "centers", "radii", "mask"):  # fmt: skip
        np.testing.assert_array_equal(getattr(P, name), getattr(fresh, name), err_msg=name)
    for name in ("kind", "center", "radius", "half", "axis", "velocity", "shape"):
        np.testing.assert_array_equal(getattr(P.obstacles, name), getattr(fresh.obstacles, name))
    got, want = records.prepared(P).model, records.prepared(fresh).model
    for name in ("frame", "v_shape", "single_file", "uav_mask", "part", "mask", "slots",
                 "slots_off", "route"):  # fmt: skip
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    for field in got.member.dtype.names:
        np.testing.assert_array_equal(got.member[field], want.member[field], err_msg=field)


def test_members_restarted_in_place_equal_a_batch_made_anew(forest_sweep: Path) -> None:
    a, b = _twins(forest_sweep, 5, obstacles=3)
    P = a.episodes.params
    rebuilt = 0
    rng = np.random.default_rng(6)
    for _ in range(260):  # 80 samples an episode: every member restarts three times
        act = rng.uniform(-1, 1, (5, 5, 3)).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(a.episodes.p, b.episodes.p)
        rebuilt += a.episodes.params is not P
        P = a.episodes.params
    assert a.episodes.params is P and rebuilt <= 2  # in place, but where a draw did not fit
    _assert_packing_is_a_rebuilds(a.episodes)


def test_a_draw_that_does_not_fit_makes_a_new_batch_with_the_same_numbers() -> None:
    few = short("paper", seconds=1.0)
    more = short("pole-forest", seconds=2.0)  # more obstacles, and longer
    route = short("urban-corner", seconds=1.0)  # a route where the batch has none
    eps = [CompiledEpisodes([few, few]), CompiledEpisodes([few, few])]
    eps[1].in_place = False
    u = np.zeros_like(eps[0].p)
    for new, fits in ((more, False), (route, False), (few, True)):  # the batch grows
        first = eps[0].params
        for ep in eps:
            ep.step(u, np.array([1]), [new])
        assert (eps[0].params is first) == fits
        for _ in range(15):
            for ep in eps:
                ep.step(ep.sample.command)
            np.testing.assert_array_equal(eps[0].p, eps[1].p)
            np.testing.assert_array_equal(eps[0].sample.command, eps[1].sample.command)


def test_in_place_restarts_on_routes_and_moving_obstacles_equal_new_batches(
    tmp_path: Path,
) -> None:
    path = tmp_path / "mixed.toml"
    path.write_text(
        'base = "urban-corner"\nseed = 4\n[set]\n"simulation.duration" = 1.0\n'
        '[grid]\n"leader.speed_ref" = [20.0, 26.0]\n'
        '[random]\n"control.d_col" = { uniform = [6.0, 9.0] }\n'
    )
    a, b = _twins(path, 4, obstacles=3)
    P = a.episodes.params
    rng = np.random.default_rng(8)
    for _ in range(150):
        act = rng.uniform(-1, 1, (4, 5, 3)).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            np.testing.assert_array_equal(x, y)
    assert a.episodes.params is P
    _assert_packing_is_a_rebuilds(a.episodes)


def test_a_batch_refuses_rows_that_do_not_fit() -> None:
    sc = uavform.load_scenario("paper")
    P = BatchParams.from_scenarios([sc, sc])
    wider = BatchParams.from_scenarios([sc.with_overrides({"formation.count": 7})], like=P)
    assert P.fits(wider) is not None
    longer = BatchParams.from_scenarios([sc.with_overrides({"simulation.duration": 99.0})],
                                        like=P)  # fmt: skip
    assert "steps" in (P.fits(longer) or "")
    same = BatchParams.from_scenarios([sc.with_overrides({"control.kp": 0.5})], like=P)
    assert P.fits(same) is None
    P.put_rows(np.array([1]), same)
    assert P.kp[1] == 0.5 and P.kp[0] == sc.control.kp
