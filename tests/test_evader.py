"""A fixed prey (the scripted evader), Go-Explore without curiosity, and lean model files (experiment 4)."""

import numpy as np
import torch

from igx_lite.env import TagGame
from igx_lite.evader import FixedAgents, evader_actions
from igx_lite.goexplore import GoExploreConfig
from igx_lite.lab.run_folder import MODEL, load_model, train_run
from igx_lite.maddpg import MADDPG, MADDPGConfig
from igx_lite.train import Trainer
from conftest import small_run

P, L = 3, 2  # predators, landmarks: the prey's observation is vel 2, pos 2, landmarks 4, predators 6


def prey_obs(pos=(0.0, 0.0), predators=()):
    """A prey observation: its position and the relative positions of visible predators (others zero)."""
    obs = np.zeros((1, 16))
    obs[0, 2:4] = pos
    for k, rel in predators:
        obs[0, 4 + 2 * L + 2 * k : 6 + 2 * L + 2 * k] = rel
    return obs


def test_the_evader_flees_the_nearest_visible_predator_and_steers_back_near_the_border():
    act = lambda obs: int(evader_actions(obs, P, L)[0])  # noqa: E731
    assert act(prey_obs()) == 0  # nobody in sight, inside: stay
    assert act(prey_obs(predators=[(0, (0.3, 0.0))])) == 1  # predator at +x: move -x
    assert act(prey_obs(predators=[(2, (0.0, -0.2))])) == 4  # predator at -y: move +y
    assert act(prey_obs(predators=[(0, (0.4, 0.0)), (1, (0.0, 0.1))])) == 3  # the nearer one (at +y) counts
    assert act(prey_obs(pos=(0.85, 0.1))) == 1  # near the +x border, nobody in sight: back towards the centre
    chaser = [(0, (-0.2, 0.05))]  # a predator to the left: inside, flee +x; at the +x border, slip away -y
    assert act(prey_obs(pos=(0.0, 0.0), predators=chaser)) == 2 and act(prey_obs(pos=(0.85, 0.0), predators=chaser)) == 3
    batch = np.concatenate([prey_obs(), prey_obs(predators=[(0, (0.3, 0.0))])])
    assert evader_actions(batch, P, L).tolist() == [0, 1]


def test_with_an_evader_the_prey_acts_by_the_rule_and_the_critics_targets_assume_it():
    config = small_run("maddpg", seed=5, prey="evader")
    t = Trainer(config)
    game = TagGame(config.game)
    obs = game.reset(seed=11)
    for _ in range(20):
        a = t.learner.act(obs, t.act_rng)
        assert a[P] == evader_actions(obs[P : P + 1], P, L)[0]
        obs, _, _ = game.step(a)
    # The targets: with a fixed rule, the prey's next action is the rule's, whatever its target actor says.
    learner = FixedAgents(MADDPG(game.obs_dims, 5, MADDPGConfig(hidden=8), seed=0), {P: lambda o: np.full(len(o), 2)})
    next_obs = torch.from_numpy(np.stack([game.reset(seed=s) for s in range(6)]))  # (B, A, D)
    rewards = torch.zeros(6, 4)
    state = learner.generator.get_state()
    y = learner.critic_targets(rewards, next_obs)
    learner.generator.set_state(state)
    from igx_lite.maddpg import gumbel_max_onehot

    with torch.no_grad():
        acts = gumbel_max_onehot(learner.target_actors(next_obs.transpose(0, 1)), learner.generator)
        acts[P] = torch.nn.functional.one_hot(torch.full((6,), 2), 5).float()
        joint = torch.cat([learner.joint_view(next_obs), acts.transpose(0, 1).flatten(1)], dim=1)
        by_hand = learner.config.gamma * learner.target_critics(joint.expand(4, -1, -1)).squeeze(-1)
    torch.testing.assert_close(y, by_hand)


def test_fixed_agents_leave_every_random_draw_and_the_other_agents_actions_as_they_were():
    """The wrapper draws the learner's noise for every agent, the fixed ones too: a run's numbers do not move."""
    game = TagGame(small_run().game)
    plain = MADDPG(game.obs_dims, 5, MADDPGConfig(hidden=8), seed=0)
    wrapped = FixedAgents(MADDPG(game.obs_dims, 5, MADDPGConfig(hidden=8), seed=0), {P: lambda o: np.full(len(o), 2)})
    rng_plain, rng_wrapped = np.random.default_rng(1), np.random.default_rng(1)
    obs = game.reset(seed=3)
    for _ in range(5):
        a, b = plain.act(obs, rng_plain), wrapped.act(obs, rng_wrapped)
        assert np.array_equal(a[:P], b[:P]) and b[P] == 2
        obs, _, _ = game.step(b)
    assert rng_plain.bit_generator.state == rng_wrapped.bit_generator.state
    obs = torch.from_numpy(np.stack([game.reset(seed=s) for s in range(6)]))  # (B, A, D)
    batch = (obs, torch.zeros(6, 4, dtype=torch.int64), torch.zeros(6, 4), obs)
    plain.update(*batch)
    wrapped.update(*batch)
    assert torch.equal(plain.generator.get_state(), wrapped.generator.get_state())  # the same Gumbel draws


def test_go_explore_without_curiosity_explores_and_learns_from_extrinsic_rewards_only(tmp_path):
    summary = train_run(small_run("ge", seed=6, goexplore=GoExploreConfig(explore_steps=5)), tmp_path / "r", progress=False)
    assert summary["explore_steps"] == 30 and "explore" in summary["exploration"]
    assert all(v is None for v in summary["exploration"]["intrinsic_ratio"].values())
    assert "intrinsic_reward_agent_0" not in (tmp_path / "r" / "metrics.csv").read_text().split("\n")[0]


def test_a_model_file_keeps_the_policies_without_optimiser_state_and_plays_the_same(tmp_path):
    config = small_run("icm", seed=7, prey="evader")
    train_run(config, tmp_path / "r", progress=False)
    state = torch.load(tmp_path / "r" / MODEL, weights_only=True)
    assert set(state) - {"format", "version"} == {"config", "actors", "curiosity"} and "optim" not in state["curiosity"]
    loaded = load_model(tmp_path / "r")
    assert isinstance(loaded.learner, FixedAgents) and set(loaded.fixed) == {P}  # the evader comes back with the config
    whole = Trainer(config)
    whole.train(progress=False)
    seeds = range(3)
    np.testing.assert_array_equal(loaded.play_greedy(seeds), whole.play_greedy(seeds))
    torch.testing.assert_close(loaded.curiosity.encoder.state_dict(), whole.curiosity.encoder.state_dict())
