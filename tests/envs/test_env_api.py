"""The learning environments against the standard APIs: Gymnasium's and PettingZoo's checkers,
registration, the vector entry point, refusals."""

from __future__ import annotations

import importlib.metadata
import warnings

import gymnasium as gym
import numpy as np
import pytest
from env_cases import short
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import uavform.envs as envs
from uavform.controllers import PaperController
from uavform.envs import ENV_ID, FormationEnv, FormationVectorEnv


def test_check_env_passes_on_the_registered_environment() -> None:
    env = gym.make(ENV_ID, scenario=short(seconds=1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning of the checker is a failure here
        check_env(env.unwrapped, skip_render_check=True)


def test_check_env_passes_with_a_sweep_and_direct_actions(forest_sweep) -> None:
    env = gym.make(ENV_ID, sweep=forest_sweep, action_mode="direct")
    check_env(env.unwrapped, skip_render_check=True)


def test_parallel_api_test_passes() -> None:
    parallel_api_test(envs.parallel_env(scenario=short(seconds=1.0)), num_cycles=200)


def test_parallel_api_test_passes_with_a_failed_uav() -> None:
    sc = short(seconds=1.0, **{"disturbances.failure.uav": 2, "disturbances.failure.time": 0.3})
    parallel_api_test(envs.parallel_env(scenario=sc), num_cycles=200)


def test_a_failed_uav_leaves_the_agents_alone_and_terminated() -> None:
    sc = short(seconds=1.0, **{"disturbances.failure.uav": 2, "disturbances.failure.time": 0.3,
                               "disturbances.failure.mode": "remove"})  # fmt: skip
    env = envs.parallel_env(scenario=sc)
    env.reset(seed=0)
    assert env.agents == [f"uav_{i}" for i in range(5)]
    left_at = None
    k = 0
    while env.agents:
        live = list(env.agents)
        _, rew, term, trunc, _ = env.step({a: np.zeros(3, np.float32) for a in live})
        k += 1
        if "uav_2" in live and "uav_2" not in env.agents and env.agents:
            left_at = k
            assert term["uav_2"] and not trunc["uav_2"]
            assert all(not term[a] for a in env.agents)
            assert len({rew[a] for a in live}) == 1  # one team reward
    dt = sc.simulation.dt
    assert left_at is not None and left_at == int(np.ceil(0.3 / dt - 1e-9))


def test_the_id_is_registered_on_import_and_through_the_module_prefix() -> None:
    assert ENV_ID in gym.registry
    env = gym.make("uavform.envs:" + ENV_ID, scenario=short(seconds=0.5))
    assert isinstance(env.unwrapped, FormationEnv)
    envs.register_envs()  # again: nothing happens
    assert gym.registry[ENV_ID].vector_entry_point == "uavform.envs.vector:make_vector_env"


def test_the_gymnasium_entry_point_is_declared() -> None:
    points = importlib.metadata.entry_points(group="gymnasium.envs")
    ours = [p for p in points if p.value.startswith("uavform.")]
    assert ours, "pip install -e . declares the entry point"
    assert ours[0].load() is envs.register_envs


def test_make_vec_gives_the_native_vector_environment() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=4, scenario=short(seconds=0.5))
    assert isinstance(vec, FormationVectorEnv)
    obs, _ = vec.reset(seed=1)
    assert obs.shape == (4, 5, envs.Features().size)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    out = vec.step(vec.action_space.sample())
    assert out[1].shape == (4,) and out[2].dtype == bool


def test_make_vec_falls_back_to_single_environments_for_a_controller_of_ones_own() -> None:
    vec = gym.make_vec(ENV_ID, num_envs=2, scenario=short(seconds=0.5),
                       controller=PaperController())  # fmt: skip
    assert isinstance(vec, gym.vector.SyncVectorEnv)
    with pytest.raises(ValueError, match="make_vec"):
        FormationVectorEnv(2, short(seconds=0.5), controller=PaperController())
    obs, _ = vec.reset(seed=0)
    assert obs.shape[0] == 2


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"action_mode": "both"}, "action_mode"),
        ({"action_scale": 0.0}, "action_scale"),
        ({"weights": {"speed": 1.0}}, "unknown term 'speed'"),
        ({"weights": {"progress": float("nan")}}, "weights.progress"),
        ({"obstacles": -1}, "obstacles"),
        ({"reach": -5.0}, "reach"),
        ({"backend": "gpu"}, "backend"),
        ({"controller": "paper"}, "uavform.Controller"),
        ({"separation_floor": -1.0}, "separation_floor"),
    ],
)
def test_bad_options_are_refused_with_the_option_named(options: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FormationEnv(short(seconds=0.5), **options)


def test_a_wrong_action_and_a_step_after_the_end_are_refused() -> None:
    env = FormationEnv(short(seconds=0.1))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((5, 3)))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full((5, 3), np.nan))
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros((5, 3)))
        done = term or trunc
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((5, 3)))


def test_a_sweep_whose_draws_change_the_formation_size_is_refused(tmp_path) -> None:
    path = tmp_path / "sizes.toml"
    path.write_text('base = "paper"\n[set]\n"simulation.duration" = 0.5\n'
                    '[grid]\n"formation.count" = [5, 3]\n')  # fmt: skip
    vec = FormationVectorEnv(8, sweep=path)
    with pytest.raises(ValueError, match="must fly 5 UAVs"):
        vec.reset(seed=0)
