"""Reference solutions of the write-it-yourself exercises of notebooks 01-03.

Written agent by agent, as the equations read, rather than stacked like the library;
:mod:`igx_lite.course.exercises` checks each against the library's own computation. Under
test the notebooks check these, which proves every exercise can be solved.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from igx_lite.env import N_ACTIONS
from igx_lite.maddpg import gumbel_max_onehot, gumbel_softmax


# -- notebook 01: MADDPG -----------------------------------------------------------------
def critic_target(learner, rewards, next_obs):
    """y_i = r_i + gamma * Q'_i(O', a'_1..a'_n), a'_j ~ mu'_j(o'_j): (n_agents, B).

    rewards (B, A), next_obs (B, A, D). Agent j's Gumbel noise is drawn in agent order
    from ``learner.generator``, as the library does.
    """
    A = learner.n_agents
    with torch.no_grad():  # the target is a constant of the critic's loss
        logits = learner.target_actors(next_obs.transpose(0, 1))  # (A, B, n): mu'_j(o'_j) for every j
        next_actions = [gumbel_max_onehot(logits[j], learner.generator) for j in range(A)]  # (B, n) each: a'_j
        critic_in = torch.cat([learner.joint_view(next_obs), *next_actions], dim=1)  # (B, |O| + A * n)
        q_next = learner.target_critics(critic_in.expand(A, -1, -1))  # (A, B, 1): Q'_i(O', a'), every critic i
        y = [rewards[:, i] + learner.config.gamma * q_next[i, :, 0] for i in range(A)]  # no terminal states
    return torch.stack(y)


def critic_loss(learner, obs, actions_onehot, targets):
    """L(theta_i) = mean_b (Q_i(O, a_1..a_n) - y_i)^2 on the buffer's joint actions: (n_agents,)."""
    A = learner.n_agents
    critic_in = torch.cat([learner.joint_view(obs), actions_onehot.flatten(1)], dim=1)  # (B, |O| + A * n)
    q = learner.critics(critic_in.expand(A, -1, -1))  # (A, B, 1): Q_i(O, a), every critic i
    return torch.stack([(q[i, :, 0] - targets[i]).pow(2).mean() for i in range(A)])


def actor_loss(learner, obs, actions_onehot):
    """-mean_b Q_i(O, a_1..GS(mu_i(o_i))..a_n) + lambda mean mu_i(o_i)^2: (n_agents,).

    Agent i's own action is the straight-through Gumbel-softmax sample of its policy (a
    one-hot forward, the soft sample's gradient backward); the others' come from the buffer.
    """
    A = learner.n_agents
    logits = learner.actors(obs.transpose(0, 1))  # (A, B, n): mu_i(o_i)
    O = learner.joint_view(obs)  # (B, |O|)
    losses = []
    for i in range(A):
        own = gumbel_softmax(logits[i], learner.generator)  # (B, n), straight-through
        joint_actions = [own if j == i else actions_onehot[:, j] for j in range(A)]
        q_i = learner.critics(torch.cat([O, *joint_actions], dim=1).expand(A, -1, -1))[i, :, 0]  # (B,): critic i
        losses.append(-q_i.mean() + learner.config.actor_logit_reg * logits[i].pow(2).mean())
    return torch.stack(losses)


# -- notebook 02: curiosity -----------------------------------------------------------------
def intrinsic_reward(icm, obs, actions, next_obs):
    """r^ir_i = eta * 1/2 ||x'_{t+1} - x_{t+1}||^2 over agent i's real entries: (B, n_agents).

    obs, next_obs (B, A, D) padded; actions (B, A). The forward model predicts the next
    observation (``ICMConfig.target = "observation"``).
    """
    rewards = []
    with torch.no_grad():  # a reward is a constant for the learner
        phi = icm.encode(obs.transpose(0, 1))  # (A, B, hidden): phi_i(o_t)
        a = nn.functional.one_hot(actions.T, icm.n_actions).float()  # (A, B, n)
        predicted = icm.forward_model(torch.cat([phi, a], dim=2))  # (A, B, D): x'_{t+1}
        for i, d in enumerate(icm.obs_dims):
            error = predicted[i, :, :d] - next_obs[:, i, :d]  # (B, d): agent i's entries, not the padding
            rewards.append(icm.config.eta * 0.5 * error.pow(2).sum(dim=1))
    return torch.stack(rewards, dim=1)


# -- notebook 03: Go-Explore -------------------------------------------------------------------
def selection_weights(archive, power):
    """The archive's cells and their probabilities, proportional to 1 / (chosen + 1) ** power."""
    cells = list(archive.entries)
    w = np.array([1.0 / (archive.entries[c].chosen + 1) ** power for c in cells])
    return cells, w / w.sum()


def explore_phase(explorer, buffer, episode):
    """One exploration phase with random actions: select a cell, return to it, explore, store.

    For ``GoExploreConfig``'s defaults (random exploration, return by restore). Returns the cell.
    """
    config = explorer.config
    agent = explorer.driver()  # whose archive chooses the cell
    explorer.phases += 1
    archive = explorer.archives[agent]

    # select: rarely chosen cells first
    cells, p = selection_weights(archive, config.selection_power)
    cell = cells[explorer.rng.choice(len(cells), p=p)]
    entry = archive.entries[cell]
    entry.chosen += 1

    # return: put the game back where the cell was reached
    obs = explorer.game.restore(entry.snapshot)

    # explore: random steps (each agent repeating its previous action), every transition stored
    positions, returns, snapshots = [explorer.game.pos.copy()], [entry.returns], [entry.snapshot]
    new_actions = []
    a = explorer.rng.integers(0, N_ACTIONS, explorer.n_agents)  # the "previous" action of the first step
    for _ in range(config.explore_steps):
        a = explorer.explore_actions(obs, a, None)
        next_obs, r, _ = explorer.game.step(a)
        buffer.add(obs, a, r, next_obs)
        obs = next_obs
        new_actions.append(a)
        positions.append(explorer.game.pos.copy())
        returns.append(returns[-1] + r)
        snapshots.append(explorer.game.snapshot())

    # every agent's archive learns the cells of the phase; their way is the cell's way plus the phase
    way = np.concatenate([entry.actions, np.array(new_actions, dtype=entry.actions.dtype)])
    explorer.add_trajectory(entry.seed, way, np.array(positions), np.array(returns), snapshots, episode,
                            start=entry.length)
    return cell


# -- notebook 07: reading an experiment's committed runs -------------------------------------
def welch_p(a, b):
    """Welch's two-sided p-value: t = (mean a - mean b) / sqrt(s_a^2 / n_a + s_b^2 / n_b), with the
    Welch-Satterthwaite degrees of freedom, against Student's t distribution."""
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    t = (a.mean() - b.mean()) / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return float(2 * stats.t.sf(abs(t), df))


def iqm(values):
    """The mean of the middle half of the sorted values: drop the lowest and the highest quarter (n // 4 each)."""
    x = np.sort(np.asarray(values, dtype=float))
    q = len(x) // 4
    return float(x[q: len(x) - q].mean())
