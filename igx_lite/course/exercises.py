"""Checks for the write-it-yourself exercises of notebooks 01-03.

Each ``check_*`` takes the function a student wrote, runs it on a small fixed batch
built from the real game and networks, and compares it with the library's own
computation (:mod:`igx_lite.maddpg`, :mod:`igx_lite.icm`, :mod:`igx_lite.goexplore`).
It prints one line when the function is right, and raises an ``AssertionError`` that
says what is wrong when it is not: the shape (expected against got), the value (the
largest difference and where it is, with the likely cause when the answer matches a
typical mistake), or the gradient (which network it reaches, which it misses). A
function that still raises ``NotImplementedError`` is reported as not written yet,
and the check returns False instead of failing, so a notebook runs top to bottom.

The reference solutions are in :mod:`igx_lite.course.solutions`; the fixed batches and the reports
in :mod:`igx_lite.course.exercise_tools`.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import torch
from torch import nn

from igx_lite.course.exercise_tools import (ATOL, BATCH, EXPLORE_STEPS, NAMES, NOT_WRITTEN, PHASES, RTOL,
                                            agents_reached, call, compare, correct, expect_tensor, goexplore_fixture,
                                            grad_gap, grad_scale, icm_fixture, maddpg_fixture, reach, with_generator)
from igx_lite.env import N_ACTIONS
from igx_lite.goexplore import GoExplore
from igx_lite.maddpg import MADDPG
from igx_lite.replay import ReplayBuffer


# -- notebook 01: the critic ----------------------------------------------------------------
def check_critic_target(critic_target) -> bool:
    """``critic_target(learner, rewards, next_obs) -> (A, B)``: y_i = r_i + gamma * Q'_i(O', a'_1..a'_n)."""
    name = "critic_target"
    learner, (obs, actions, rewards, next_obs) = maddpg_fixture()
    state = learner.generator.get_state()
    mine = copy.deepcopy(learner)  # the student's copy: whatever it does, the library's answer stays its own
    got = call(name, with_generator, mine, state, critic_target, mine, rewards, next_obs)
    if got is NOT_WRITTEN:
        return False
    expected = with_generator(learner, state, learner.critic_targets, rewards, next_obs)
    expect_tensor(name, got, expected.shape, "(n_agents, B): one row of targets per agent")
    if got.requires_grad:
        raise AssertionError(f"{name}: it carries a gradient: the target y is a constant in the critic's loss; "
                             "compute it under torch.no_grad()")

    def variant(**changes):  # the library's target computed with a mistake put in
        wrong = copy.deepcopy(learner)
        for key, value in changes.items():
            setattr(wrong, key, value)
        return with_generator(wrong, state, wrong.critic_targets, rewards, next_obs)

    q_next = (expected - rewards.T) / learner.config.gamma
    hints = [
        ("the discount is missing: y_i = r_i + gamma * Q'_i(...)", rewards.T + q_next),
        ("the bootstrap term gamma * Q'_i(O', a') is missing", rewards.T),
        ("Q' must be the *target* critics (learner.target_critics), not the online ones",
         variant(target_critics=learner.critics)),
        ("the next actions a'_j must come from the *target* actors (learner.target_actors)",
         variant(target_actors=learner.actors)),
        ("every agent's target must use its own reward r_i (rewards[:, i])",
         rewards.T[:1].expand_as(expected) + learner.config.gamma * q_next),
    ]
    compare(name, got, expected, ("agent", "transition"), hints)
    return correct(name, f"y matches MADDPG.critic_targets on {BATCH} transitions for all {learner.n_agents} agents")


def check_critic_loss(critic_loss) -> bool:
    """``critic_loss(learner, obs, actions_onehot, targets) -> (A,)``: mean_b (Q_i(O, a_1..a_n) - y_i)^2."""
    name = "critic_loss"
    learner, (obs, actions, rewards, next_obs) = maddpg_fixture()
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()  # (B, A, n)
    targets = learner.critic_targets(rewards, next_obs)  # (A, B)
    mine = copy.deepcopy(learner)  # the student's copy
    got = call(name, critic_loss, mine, obs, onehot, targets)
    if got is NOT_WRITTEN:
        return False
    expected = learner.critic_loss(obs, onehot, targets)
    expect_tensor(name, got, expected.shape, "(n_agents,): one loss per agent")
    joint = torch.cat([learner.joint_view(obs), onehot.flatten(1)], dim=1)
    with torch.no_grad():
        q = learner.critics(joint.expand(learner.n_agents, -1, -1)).squeeze(-1)  # (A, B)
        q_target = learner.target_critics(joint.expand(learner.n_agents, -1, -1)).squeeze(-1)
    hints = [
        ("the squared errors must be averaged over the batch, not summed", (q - targets).pow(2).sum(dim=1)),
        ("the error must be squared: mean (Q_i - y_i)^2", (q - targets).mean(dim=1)),
        ("the error must be squared, not its absolute value taken", (q - targets).abs().mean(dim=1)),
        ("the loss has no factor 1/2 here: mean (Q_i - y_i)^2", 0.5 * (q - targets).pow(2).mean(dim=1)),
        ("Q_i must be the online critics (learner.critics), the ones being trained, not the target critics",
         (q_target - targets).pow(2).mean(dim=1)),
    ]
    compare(name, got, expected, ("agent",), hints)
    for i in range(learner.n_agents):
        got_grads, expected_grads = reach(got, mine.critics, i), reach(expected, learner.critics, i)
        check_reaches_its_own(name, i, got_grads, "critic", "was Q computed under torch.no_grad(), or detached?",
                              "each critic learns from its own agent's loss alone")
        gap = grad_gap(got_grads, expected_grads, i)
        if gap > ATOL + RTOL * grad_scale(expected_grads, i):
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s critic gradient differs from "
                                 f"the library's by up to {gap:.4g} (is the target y a constant?)")
    return correct(name, "losses and every critic's gradient match MADDPG.critic_loss")


def check_reaches_its_own(name: str, i: int, grads, network: str, if_missing: str, if_others: str) -> None:
    """Agent i's loss must send gradient into agent i's ``network`` ("critic" or "actor") and no other agent's."""
    reached = agents_reached(grads)
    if i not in reached:
        raise AssertionError(f"{name}: gradient missing: agent {i} ({NAMES[i]})'s loss sends no gradient into "
                             f"its {network} ({if_missing})")
    if reached != [i]:
        others = ", ".join(NAMES[j] for j in reached if j != i)
        raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s loss reaches the {network}s of "
                             f"{others}; {if_others}")


# -- notebook 01: the actor ------------------------------------------------------------------
def check_actor_loss(actor_loss) -> bool:
    """``actor_loss(learner, obs, actions_onehot) -> (A,)``: -Q_i(O, a_1..GS(mu_i(o_i))..a_n) + logit penalty."""
    name = "actor_loss"
    learner, (obs, actions, _, _) = maddpg_fixture()
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()  # (B, A, n)
    state = learner.generator.get_state()
    mine = copy.deepcopy(learner)  # the student's copy
    frozen = [p.requires_grad for p in mine.critics.parameters()]
    got = call(name, with_generator, mine, state, actor_loss, mine, obs, onehot)
    if got is NOT_WRITTEN:
        return False
    if [p.requires_grad for p in mine.critics.parameters()] != frozen:
        raise AssertionError(f"{name}: the function left learner.critics with requires_grad changed; "
                             "MADDPG.update freezes the critics itself around the actor step")
    expected = with_generator(learner, state, learner.actor_loss, obs, onehot)
    expect_tensor(name, got, expected.shape, "(n_agents,): one loss per agent")
    wrong = copy.deepcopy(learner)
    wrong.config = dataclasses.replace(learner.config, actor_logit_reg=0.0)
    no_penalty = with_generator(wrong, state, wrong.actor_loss, obs, onehot)
    with torch.no_grad():
        logits = learner.actors(obs.transpose(0, 1))  # (A, B, n)
        penalty = learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
    hints = [
        ("the logit penalty actor_logit_reg * mean(mu_i(o_i)^2) is missing", no_penalty),
        ("the sign: the actor *maximises* Q_i, so its loss is -Q_i (plus the penalty)", -no_penalty + penalty),
        ("the critic term is missing: -mean_b Q_i(O, a_1..a_i..a_n)", penalty),
    ]
    got_grads = [reach(got, mine.actors, i) for i in range(learner.n_agents)]  # loss i -> every actor
    for i in range(learner.n_agents):  # where each loss goes first: it explains a wrong value best
        check_reaches_its_own(name, i, got_grads[i], "actor", "was the loss computed under torch.no_grad(), or detached?",
                              "the other agents' actions must come from the buffer (actions_onehot), not from their actors")
    compare(name, got, expected, ("agent",), hints)
    for i in range(learner.n_agents):
        expected_grads = reach(expected, learner.actors, i)
        gap = grad_gap(got_grads[i], expected_grads, i)
        if gap > ATOL + RTOL * grad_scale(expected_grads, i):
            through_penalty_only = _penalty_only_grads(learner, obs, i)
            cause = ""
            if grad_gap(got_grads[i], through_penalty_only, i) <= ATOL + RTOL * grad_scale(through_penalty_only, i):
                cause = (" Only the logit penalty reaches the actor: no gradient comes through the critic, it stops "
                         "there and never reaches the policy. Agent i's own action must be the "
                         "straight-through sample gumbel_softmax(logits_i, learner.generator): a hard one-hot "
                         "(gumbel_max_onehot, argmax) or the buffer's action blocks the gradient.")
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s actor gradient differs from "
                                 f"the library's by up to {gap:.4g}.{cause}")
    return correct(name, "losses and every actor's gradient match MADDPG.actor_loss, straight-through")


def _penalty_only_grads(learner: MADDPG, obs: torch.Tensor, i: int) -> list[torch.Tensor]:
    """The gradient on the actors of agent i's logit penalty alone."""
    logits = learner.actors(obs.transpose(0, 1))
    penalty = learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))  # (A,)
    return reach(penalty, learner.actors, i)


# -- notebook 02: the intrinsic reward ---------------------------------------------------------
def check_intrinsic_reward(intrinsic_reward) -> bool:
    """``intrinsic_reward(icm, obs, actions, next_obs) -> (B, A)``: eta * 1/2 ||x'_{t+1} - x_{t+1}||^2."""
    name = "intrinsic_reward"
    icm, (obs, actions, next_obs) = icm_fixture()
    got = call(name, intrinsic_reward, copy.deepcopy(icm), obs, actions, next_obs)
    if got is NOT_WRITTEN:
        return False
    expected = icm.intrinsic_reward(obs, actions, next_obs)
    expect_tensor(name, got, expected.shape, "(B, n_agents): one reward per transition and agent")
    if got.requires_grad:
        raise AssertionError(f"{name}: it carries a gradient: a reward is a constant for the learner; "
                             "compute it under torch.no_grad()")
    eta = icm.config.eta
    with torch.no_grad():
        o, o_next = obs.transpose(0, 1), next_obs.transpose(0, 1)  # (A, B, D)
        predicted = icm.predict_next(icm.encode(o), actions.T)  # (A, B, D)
        unmasked = 0.5 * (predicted - o_next).pow(2).sum(dim=2).T  # (B, A), the padding included
        masked = 0.5 * ((predicted - o_next) * icm.mask).pow(2).sum(dim=2).T
        entries = icm.mask.sum(dim=2).T  # (1, A): real entries per agent
    hints = [
        ("the error includes the padding: the prey's observation is shorter, and its last "
         f"{max(icm.obs_dims) - min(icm.obs_dims)} entries are padding the module does not predict "
         "(use only agent i's first obs_dims[i] entries, or multiply by icm.mask)", eta * unmasked),
        ("the factor eta (icm.config.eta) is missing", masked),
        ("the factor 1/2 is missing: eta * 1/2 ||x' - x||^2", 2 * eta * masked),
        ("sum the squared errors over the observation entries, not average them", eta * masked / entries),
        ("the norm must be squared: eta * 1/2 ||x' - x||^2", eta * 0.5 * (2 * masked).sqrt()),
    ]
    compare(name, got, expected, ("transition", "agent"), hints)
    return correct(name, f"r^ir matches ICM.intrinsic_reward on {BATCH} transitions for all {icm.n_agents} agents")


# -- notebook 03: selection and the exploration phase ------------------------------------------
def check_selection_weights(selection_weights) -> bool:
    """``selection_weights(archive, power) -> (cells, p)``: p(c) proportional to 1 / (chosen(c) + 1) ** power."""
    name = "selection_weights"
    explorer = goexplore_fixture()
    archive, power = explorer.archives[-1], explorer.config.selection_power  # the prey's
    before = copy.deepcopy(archive)
    got = call(name, selection_weights, archive, power)
    if got is NOT_WRITTEN:
        return False
    cells, expected = archive.weights(power)
    if {c: e.chosen for c, e in archive.entries.items()} != {c: e.chosen for c, e in before.entries.items()}:
        raise AssertionError(f"{name}: it changed the archive's chosen counts; weights only read them "
                             "(selecting a cell is what counts a choice)")
    if not (isinstance(got, tuple) and len(got) == 2):
        raise AssertionError(f"{name}: wrong type: expected a pair (cells, probabilities), got {type(got).__name__}")
    got_cells, p = got
    if list(got_cells) != cells:
        raise AssertionError(f"{name}: wrong cells: expected the archive's {len(cells)} cells in its own order, "
                             "list(archive.entries)")
    p = torch.as_tensor(np.asarray(p, dtype=np.float64))
    expect_tensor(name, p, (len(cells),), "(n_cells,): one probability per cell")
    chosen = torch.tensor([float(archive.entries[c].chosen) for c in cells], dtype=torch.float64)
    expected = torch.as_tensor(expected)

    def normalised(w):
        return w / w.sum()

    hints = [
        ("the square root is missing: the weight is 1 / sqrt(chosen + 1), power 0.5", normalised(1 / (chosen + 1))),
        ("the weights are not normalised: divide by their sum so they are probabilities",
         1 / (chosen + 1) ** power),
        ("the weight grows with the count: it is 1 / (chosen + 1) ** power, rarely chosen cells first",
         normalised((chosen + 1) ** power)),
        ("every cell has the same weight: it must fall with the times chosen", normalised(torch.ones_like(chosen))),
    ]
    if not torch.isfinite(p).all():
        raise AssertionError(f"{name}: wrong value: infinite or NaN probabilities (a cell never chosen has "
                             "chosen = 0: the weight is 1 / (chosen + 1) ** power)")
    compare(name, p, expected, ("cell",), hints)
    return correct(name, f"probabilities match Archive.weights on the prey's {len(cells)} cells")


def _buffer_rows(buffer: ReplayBuffer) -> dict:
    n = len(buffer)
    return {"obs": buffer.obs[:n], "actions": buffer.actions[:n], "rewards": buffer.rewards[:n],
            "next_obs": buffer.next_obs[:n]}


def _compare_selection(name: str, got: GoExplore, expected: GoExplore) -> None:
    """The chosen counts of the cells both explorers know: they say which cell a phase selected."""
    for i, (g, e) in enumerate(zip(got.archives, expected.archives)):
        moved = [(c, x.chosen, g.entries[c].chosen) for c, x in e.entries.items()
                 if c in g.entries and g.entries[c].chosen != x.chosen]
        if moved:
            detail = "; ".join(f"cell {c} chosen {n_g} times, expected {n_e}" for c, n_e, n_g in moved[:3])
            raise AssertionError(f"{name}: wrong selection in agent {i} ({NAMES[i]})'s archive: {detail}. Draw "
                                 "the cell with explorer.rng.choice(len(cells), p=p), p from the weights "
                                 "1 / sqrt(chosen + 1), and count the choice (entry.chosen += 1)")


def _compare_archives(name: str, got: GoExplore, expected: GoExplore) -> None:
    for i, (g, e) in enumerate(zip(got.archives, expected.archives)):
        owner = f"agent {i} ({NAMES[i]})'s archive"
        missing, extra = set(e.entries) - set(g.entries), set(g.entries) - set(e.entries)
        if missing or extra:
            raise AssertionError(f"{name}: wrong archive update in {owner}: {len(missing)} cells missing, "
                                 f"{len(extra)} not expected (e.g. {sorted(missing or extra)[0]}); every frame of "
                                 "the phase must go to every agent's archive (explorer.add_trajectory, "
                                 "start=entry.length)")
        for c, x in e.entries.items():
            y = g.entries[c]
            for field in ("seed", "length", "seen", "found"):
                if getattr(y, field) != getattr(x, field):
                    raise AssertionError(f"{name}: wrong archive update in {owner}: cell {c} has {field} "
                                         f"{getattr(y, field)}, expected {getattr(x, field)} (the way to a new "
                                         "cell is the chosen cell's way plus the phase's actions)")
            if not np.array_equal(y.actions, x.actions) or not np.allclose(y.returns, x.returns):
                raise AssertionError(f"{name}: wrong archive update in {owner}: cell {c} stores another way "
                                     "(actions from the reset, or returns along it)")


def check_explore_phase(explore_phase) -> bool:
    """``explore_phase(explorer, buffer, episode)``: one phase, as ``GoExplore.explore`` (random actions).

    Runs ``PHASES`` phases of each on copies of one explorer and compares the buffers
    (transition by transition), the drivers, and every archive's counts, cells and ways.
    """
    name = "explore_phase"
    start = goexplore_fixture()
    expected, got = copy.deepcopy(start), copy.deepcopy(start)
    capacity = PHASES * EXPLORE_STEPS
    buffer_e = ReplayBuffer(capacity, start.n_agents, expected.game.max_obs_dim)
    buffer_g = ReplayBuffer(capacity, start.n_agents, got.game.max_obs_dim)
    for k in range(PHASES):
        expected.explore(buffer_e, episode=1 + k)
        if call(name, explore_phase, got, buffer_g, 1 + k) is NOT_WRITTEN:
            return False
        if got.phases != expected.phases:
            raise AssertionError(f"{name}: phase {k}: explorer.phases is {got.phases}, expected {expected.phases}: "
                                 "count each phase (explorer.phases += 1) right after choosing its driver")
        try:
            _compare_selection(name, got, expected)
        except AssertionError as error:
            raise AssertionError(f"{name}: phase {k}: " + str(error)[len(name) + 2:]) from None
        if len(buffer_g) != len(buffer_e):
            raise AssertionError(f"{name}: phase {k}: the buffer holds {len(buffer_g)} transitions, expected "
                                 f"{len(buffer_e)} ({EXPLORE_STEPS} per phase: buffer.add every step)")
        rows_g, rows_e = _buffer_rows(buffer_g), _buffer_rows(buffer_e)
        for field in ("obs", "actions", "rewards", "next_obs"):
            bad = np.flatnonzero(~np.all(np.isclose(rows_g[field], rows_e[field]).reshape(len(buffer_e), -1), axis=1))
            if len(bad):
                t = int(bad[0])
                step = t - k * EXPLORE_STEPS
                cause = {
                    "obs": "the phase must start from the chosen cell: restore its snapshot "
                           "(explorer.game.restore(entry.snapshot)), whose observation is the first obs",
                    "actions": "draw the first previous action with explorer.rng.integers(0, N_ACTIONS, n_agents), "
                               "then each step's with explorer.explore_actions(obs, previous, None)",
                }.get(field, "store (obs, a, r, next_obs) of each step, in order")
                raise AssertionError(f"{name}: phase {k}, step {step}: the stored {field} differ from the "
                                     f"library's. Likely cause: {cause}")
        _compare_archives(name, got, expected)
    if got.rng.bit_generator.state != expected.rng.bit_generator.state:
        raise AssertionError(f"{name}: the explorer's rng drew a different number of values than the library's "
                             "(one choice of the cell, one first previous action, then explore_actions each step)")
    return correct(name, f"{PHASES} phases store the same transitions and make the same archive updates "
                          "as GoExplore.explore")

