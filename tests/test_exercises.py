"""The exercise checks of notebooks 01-03: each accepts the reference solution and names typical mistakes."""

import numpy as np
import pytest
import torch
from torch import nn

from igx_lite.course import exercises, solutions
from igx_lite.maddpg import gumbel_max_onehot, gumbel_noise, gumbel_softmax


def fails(check, wrong, *phrases):
    with pytest.raises(AssertionError) as error:
        check(wrong)
    for phrase in phrases:
        assert phrase in str(error.value), str(error.value)


@pytest.mark.parametrize("check, solution", [
    (exercises.check_critic_target, solutions.critic_target),
    (exercises.check_critic_loss, solutions.critic_loss),
    (exercises.check_actor_loss, solutions.actor_loss),
    (exercises.check_intrinsic_reward, solutions.intrinsic_reward),
    (exercises.check_selection_weights, solutions.selection_weights),
    (exercises.check_explore_phase, solutions.explore_phase),
])
def test_every_check_accepts_its_reference_solution_and_reports_an_unwritten_stub(check, solution, capsys):
    assert check(solution) is True
    assert "correct" in capsys.readouterr().out

    def stub(*args):
        raise NotImplementedError

    assert check(stub) is False
    assert "not written yet" in capsys.readouterr().out


# -- the critic target and loss ------------------------------------------------------------
def _target_parts(learner, next_obs):
    with torch.no_grad():
        logits = learner.target_actors(next_obs.transpose(0, 1))
        a = gumbel_max_onehot(logits, learner.generator).transpose(0, 1).flatten(1)
        joint = torch.cat([learner.joint_view(next_obs), a], dim=1).expand(learner.n_agents, -1, -1)
        return learner.target_critics(joint).squeeze(-1)  # (A, B)


def test_a_critic_target_without_the_discount_is_named():
    fails(exercises.check_critic_target,
          lambda learner, r, o2: r.T + _target_parts(learner, o2),
          "wrong value", "max |got - expected|", "the discount is missing")


def test_a_critic_target_in_the_batch_first_layout_is_a_wrong_shape():
    fails(exercises.check_critic_target, lambda learner, r, o2: solutions.critic_target(learner, r, o2).T,
          "wrong shape", "expected (4, 32)", "got (32, 4)", "transposed")


def test_a_critic_target_that_carries_gradient_is_refused():
    fails(exercises.check_critic_target, lambda learner, r, o2: solutions.critic_target(learner, r, o2).requires_grad_(),
          "carries a gradient", "torch.no_grad()")


def test_a_critic_target_from_the_online_critics_is_named():
    def online(learner, r, o2):
        learner.target_critics = learner.critics
        return solutions.critic_target(learner, r, o2)

    fails(exercises.check_critic_target, online, "wrong value", "the *target* critics")


def test_a_critic_loss_summed_over_the_batch_or_without_gradient_is_named():
    def summed(learner, obs, onehot, y):
        return solutions.critic_loss(learner, obs, onehot, y) * len(obs)

    fails(exercises.check_critic_loss, summed, "wrong value", "averaged over the batch, not summed")

    def detached(learner, obs, onehot, y):
        return solutions.critic_loss(learner, obs, onehot, y).detach()

    fails(exercises.check_critic_loss, detached, "gradient missing", "adversary_0")


# -- the actor loss ------------------------------------------------------------------------
def _actor_loss_with(own_action, others_from_actors=False):
    """The reference actor loss with agent i's own action (and optionally the others') made another way."""
    def loss(learner, obs, onehot):
        A = learner.n_agents
        logits = learner.actors(obs.transpose(0, 1))
        O = learner.joint_view(obs)
        out = []
        for i in range(A):
            own = own_action(logits[i], learner.generator)
            joint = [own if j == i else (gumbel_softmax(logits[j], learner.generator) if others_from_actors
                                         else onehot[:, j]) for j in range(A)]
            q = learner.critics(torch.cat([O, *joint], 1).expand(A, -1, -1))[i, :, 0]
            out.append(-q.mean() + learner.config.actor_logit_reg * logits[i].pow(2).mean())
        return torch.stack(out)
    return loss


def test_an_actor_loss_without_the_straight_through_trick_sends_no_gradient_through_the_critic():
    fails(exercises.check_actor_loss, _actor_loss_with(gumbel_max_onehot),
          "gradient wrong", "adversary_0", "no gradient comes through the critic", "straight-through")


def test_an_actor_loss_on_the_soft_sample_has_the_wrong_value():
    def soft(logits, generator):  # the soft sample's value as well as its gradient
        return torch.softmax(logits + gumbel_noise(logits.shape, generator), dim=-1)

    fails(exercises.check_actor_loss, _actor_loss_with(soft), "wrong value", "max |got - expected|")


def test_an_actor_loss_taking_the_others_actions_from_their_actors_reaches_their_actors():
    fails(exercises.check_actor_loss, _actor_loss_with(gumbel_softmax, others_from_actors=True),
          "adversary_0)'s loss reaches the actors of adversary_1, adversary_2, agent_0", "must come from the buffer")


def test_an_actor_loss_that_keeps_the_buffers_action_in_its_own_slot_is_caught():
    def buffer_action(learner, obs, onehot):  # agent i's own slot left at the buffer's action
        A = learner.n_agents
        logits = learner.actors(obs.transpose(0, 1))
        gumbel_softmax(logits, learner.generator)
        q = learner.critics(torch.cat([learner.joint_view(obs), onehot.flatten(1)], 1).expand(A, -1, -1))
        return -q[:, :, 0].mean(1) + learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))

    fails(exercises.check_actor_loss, buffer_action, "wrong value")


def test_an_actor_loss_without_the_logit_penalty_is_named():
    def no_penalty(learner, obs, onehot):
        logits = learner.actors(obs.transpose(0, 1)).detach()
        penalty = learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
        return solutions.actor_loss(learner, obs, onehot) - penalty

    fails(exercises.check_actor_loss, no_penalty, "logit penalty")


# -- the intrinsic reward --------------------------------------------------------------------
def test_an_intrinsic_reward_over_the_padding_is_named_for_the_prey_only():
    def over_padding(icm, obs, actions, next_obs):
        with torch.no_grad():
            phi = icm.encode(obs.transpose(0, 1))
            a = nn.functional.one_hot(actions.T, icm.n_actions).float()
            predicted = icm.forward_model(torch.cat([phi, a], dim=2))
            return icm.config.eta * 0.5 * (predicted - next_obs.transpose(0, 1)).pow(2).sum(2).T

    fails(exercises.check_intrinsic_reward, over_padding, "wrong for agent_0 only", "includes the padding")


def test_an_intrinsic_reward_without_eta_or_the_half_is_named():
    eta = 0.01
    fails(exercises.check_intrinsic_reward, lambda *a: solutions.intrinsic_reward(*a) / eta, "eta")
    fails(exercises.check_intrinsic_reward, lambda *a: solutions.intrinsic_reward(*a) * 2, "the factor 1/2")


# -- selection and the exploration phase -------------------------------------------------------
def test_selection_weights_without_the_square_root_or_unnormalised_are_named():
    def no_root(archive, power):
        cells = list(archive.entries)
        w = np.array([1 / (archive.entries[c].chosen + 1) for c in cells])
        return cells, w / w.sum()

    fails(exercises.check_selection_weights, no_root, "wrong value", "the square root is missing")

    def unnormalised(archive, power):
        cells = list(archive.entries)
        return cells, np.array([1 / (archive.entries[c].chosen + 1) ** power for c in cells])

    fails(exercises.check_selection_weights, unnormalised, "not normalised")


def test_a_phase_that_selects_without_the_square_root_picks_another_cell():
    original = solutions.selection_weights

    def no_root(archive, power):
        return original(archive, 1.0)

    solutions.selection_weights = no_root
    try:
        fails(exercises.check_explore_phase, solutions.explore_phase, "wrong selection", "chosen")
    finally:
        solutions.selection_weights = original


def test_a_phase_that_does_not_return_to_the_cell_or_count_the_phase_is_named():
    def no_return(explorer, buffer, episode):
        restore = explorer.game.restore
        explorer.game.restore = lambda snapshot: explorer.game.observe()  # stays where the game is
        try:
            return solutions.explore_phase(explorer, buffer, episode)
        finally:
            explorer.game.restore = restore

    fails(exercises.check_explore_phase, no_return, "stored obs differ", "restore its snapshot")

    def uncounted(explorer, buffer, episode):
        solutions.explore_phase(explorer, buffer, episode)
        explorer.phases -= 1

    fails(exercises.check_explore_phase, uncounted, "explorer.phases")
