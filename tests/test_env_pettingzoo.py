"""The PettingZoo face passes PettingZoo's own API and seed tests."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from igx_lite.env import TagGame
from igx_lite.parallel import parallel_env

from igx_lite.errors import ConfigError


def test_parallel_env_passes_pettingzoos_parallel_api_test():
    parallel_api_test(parallel_env(), num_cycles=300)


def test_parallel_env_passes_pettingzoos_seed_test():
    parallel_seed_test(lambda: parallel_env(max_steps=50))


def test_parallel_env_gives_the_cores_observations_rewards_and_visibility():
    env, game = parallel_env(), TagGame()
    obs, infos = env.reset(seed=9)
    core = game.reset(seed=9)
    for i, name in enumerate(env.possible_agents):
        np.testing.assert_array_equal(obs[name], core[i, : game.obs_dims[i]])
        np.testing.assert_array_equal(infos[name]["visible"], game.visibility()[i])
        assert env.observation_space(name).contains(obs[name])
    actions = np.array([1, 2, 3, 4])
    obs, rewards, terms, truncs, _ = env.step(dict(zip(env.possible_agents, actions.tolist())))
    core, core_rewards, _ = game.step(actions)
    assert list(rewards.values()) == core_rewards.tolist()
    assert not any(terms.values()) and not any(truncs.values())
    assert env.state().shape == env.state_space.shape == (62,)


def test_parallel_env_truncates_after_max_steps_and_then_has_no_agents():
    env = parallel_env(max_steps=4)
    env.reset(seed=0)
    for t in range(4):
        _, _, _, truncs, _ = env.step({a: 0 for a in env.agents})
    assert all(truncs.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_parallel_env_validates_its_config():
    with pytest.raises(ConfigError, match="view_radius"):
        parallel_env(view_radius=0)
