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

The reference solutions are in :mod:`igx_lite.solutions`.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import torch
from torch import nn

from igx_lite.env import N_ACTIONS, GameConfig, TagGame
from igx_lite.goexplore import GoExplore, GoExploreConfig
from igx_lite.icm import ICM, ICMConfig
from igx_lite.maddpg import MADDPG, MADDPGConfig
from igx_lite.replay import ReplayBuffer
from igx_lite.rollout import play_episode, random_policy

SEED = 0
"""Seeds the networks, the random play and the batch every check runs on."""
BATCH = 32
"""Transitions in a check's batch."""
EXPLORE_STEPS = 10
"""Steps of each exploration phase in the Go-Explore checks."""
PHASES = 3
"""Exploration phases the Go-Explore check runs (three drivers, round robin)."""
ATOL, RTOL = 1e-5, 1e-4
"""A value is right when |got - expected| <= ATOL + RTOL * max |expected|."""

NAMES = TagGame().agent_names  # ("adversary_0", "adversary_1", "adversary_2", "agent_0")


# -- fixtures: small, fixed, built from the real game -------------------------------------
def _random_buffer(game: TagGame, seed: int) -> ReplayBuffer:
    """One episode of uniformly random play."""
    buffer = ReplayBuffer(game.config.max_steps, game.n_agents, game.max_obs_dim)
    rng = np.random.default_rng(seed)
    o, done = game.reset(seed=seed), False
    while not done:
        a = rng.integers(0, N_ACTIONS, game.n_agents)
        o_next, r, done = game.step(a)
        buffer.add(o, a, r, o_next)
        o = o_next
    return buffer


def maddpg_fixture() -> tuple[MADDPG, tuple[torch.Tensor, ...]]:
    """A learner after two updates (so its target networks differ from the online ones) and a batch.

    The batch: obs (B, A, D), actions (B, A), rewards (B, A), next_obs (B, A, D).
    """
    game = TagGame(GameConfig())
    learner = MADDPG(game.obs_dims, N_ACTIONS, MADDPGConfig(), seed=SEED)
    buffer = _random_buffer(game, SEED)
    rng = np.random.default_rng(SEED)
    for _ in range(2):
        learner.update(*buffer.sample(BATCH, rng))
    return learner, buffer.sample(BATCH, rng)


def icm_fixture() -> tuple[ICM, tuple[torch.Tensor, ...]]:
    """An untrained curiosity module (paper's config) and a batch obs (B, A, D), actions (B, A), next_obs."""
    game = TagGame(GameConfig())
    icm = ICM(game.obs_dims, N_ACTIONS, ICMConfig(), seed=SEED)
    obs, actions, _, next_obs = _random_buffer(game, SEED).sample(BATCH, np.random.default_rng(SEED))
    return icm, (obs, actions, next_obs)


def goexplore_fixture() -> GoExplore:
    """An explorer whose archives hold one random episode, with cells chosen 0 to 8 times already."""
    game = TagGame(GameConfig())
    explorer = GoExplore(GameConfig(), game.n_agents, GoExploreConfig(explore_steps=EXPLORE_STEPS), seed=SEED)
    rng = np.random.default_rng(SEED)
    trace = play_episode(game, random_policy(game.n_agents, rng), seed=SEED)
    game.reset(seed=SEED)
    snapshots = [game.snapshot()]  # frame t: the game after actions[:t]
    for a in trace.actions:
        game.step(a)
        snapshots.append(game.snapshot())
    returns = np.vstack([np.zeros((1, game.n_agents)), np.cumsum(trace.rewards, axis=0)])
    explorer.add_trajectory(SEED, trace.actions.astype(np.int8), trace.positions, returns, snapshots, episode=0)
    for archive in explorer.archives:
        for entry in archive.entries.values():
            entry.chosen = int(rng.integers(0, 9))
    return explorer


# -- reporting ----------------------------------------------------------------------------
NOT_WRITTEN = object()
"""What :func:`_call` returns while the student's function is still the stub."""


def _call(name: str, fn, *args):
    """``fn(*args)``, or NOT_WRITTEN (and a message) while ``fn`` still raises NotImplementedError."""
    try:
        return fn(*args)
    except NotImplementedError:
        print(f"{name}: not written yet. Fill in the exercise cell above, run it, then run this cell again.")
        return NOT_WRITTEN


def _expect_tensor(name: str, got, shape: tuple, axes: str) -> None:
    if not isinstance(got, torch.Tensor):
        raise AssertionError(f"{name}: wrong type: expected a torch.Tensor of shape {shape} ({axes}), "
                             f"got {type(got).__name__}")
    if tuple(got.shape) != tuple(shape):
        hint = ""
        if tuple(got.shape) == tuple(shape)[::-1]:
            hint = " (transposed? the expected layout is " + axes + ")"
        raise AssertionError(f"{name}: wrong shape: expected {tuple(shape)} ({axes}), got {tuple(got.shape)}{hint}")
    if not torch.isfinite(got).all():
        raise AssertionError(f"{name}: wrong value: it holds NaN or infinite entries")


def _close(got: torch.Tensor, expected: torch.Tensor) -> bool:
    if got.shape != expected.shape:
        return False
    diff = (got.detach().double() - expected.detach().double()).abs()
    return bool(diff.max() <= ATOL + RTOL * expected.detach().abs().max())


def _where(index: tuple, axes: tuple[str, ...]) -> str:
    parts = []
    for axis, k in zip(axes, index):
        parts.append(f"agent {k} ({NAMES[k]})" if axis == "agent" else f"{axis} {k}")
    return ", ".join(parts)


def _compare(name: str, got: torch.Tensor, expected: torch.Tensor, axes: tuple[str, ...], hints=()) -> None:
    """Raise naming the largest difference, its place, the agents affected and the likely cause."""
    if _close(got, expected):
        return
    diff = (got.detach().double() - expected.detach().double()).abs()
    k = np.unravel_index(int(diff.argmax()), diff.shape)
    message = (f"{name}: wrong value: max |got - expected| = {diff.max():.4g} at {_where(k, axes)} "
               f"(got {got[k].item():.6g}, expected {expected[k].item():.6g})")
    if "agent" in axes:
        tol = ATOL + RTOL * expected.detach().abs().max()
        per_agent = diff.movedim(axes.index("agent"), 0).reshape(diff.shape[axes.index("agent")], -1).amax(dim=1)
        wrong = [NAMES[i] for i in range(len(per_agent)) if per_agent[i] > tol]
        message += f"; wrong for {', '.join(wrong)}" + (" only" if len(wrong) < len(per_agent) else "")
    for cause, alternative in hints:
        if _close(got, alternative):
            message += f".\n  Likely cause: {cause}"
            break
    raise AssertionError(message)


def _correct(name: str, what: str) -> bool:
    print(f"{name}: correct ({what}).")
    return True


def _with_generator(learner: MADDPG, state, fn, *args):
    """``fn(*args)`` with ``learner.generator`` rewound to ``state``: the same Gumbel draws."""
    learner.generator.set_state(state)
    return fn(*args)


# -- notebook 01: the critic ----------------------------------------------------------------
def check_critic_target(critic_target) -> bool:
    """``critic_target(learner, rewards, next_obs) -> (A, B)``: y_i = r_i + gamma * Q'_i(O', a'_1..a'_n)."""
    name = "critic_target"
    learner, (obs, actions, rewards, next_obs) = maddpg_fixture()
    state = learner.generator.get_state()
    got = _call(name, _with_generator, learner, state, critic_target, learner, rewards, next_obs)
    if got is NOT_WRITTEN:
        return False
    expected = _with_generator(learner, state, learner.critic_targets, rewards, next_obs)
    _expect_tensor(name, got, expected.shape, "(n_agents, B): one row of targets per agent")
    if got.requires_grad:
        raise AssertionError(f"{name}: it carries a gradient: the target y is a constant in the critic's loss; "
                             "compute it under torch.no_grad()")

    def variant(**changes):  # the library's target computed with a mistake put in
        wrong = copy.deepcopy(learner)
        for key, value in changes.items():
            setattr(wrong, key, value)
        return _with_generator(wrong, state, wrong.critic_targets, rewards, next_obs)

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
    _compare(name, got, expected, ("agent", "transition"), hints)
    return _correct(name, f"y matches MADDPG.critic_targets on {BATCH} transitions for all {learner.n_agents} agents")


def _grads(params) -> list:
    return [torch.zeros_like(p) if p.grad is None else p.grad.detach().clone() for p in params]


def _reach(loss: torch.Tensor, net: nn.Module, i: int) -> list[torch.Tensor]:
    """The gradient of ``loss[i]`` on every parameter of the stacked ``net``; grads zeroed first."""
    net.zero_grad(set_to_none=True)
    if loss.requires_grad:
        loss[i].backward(retain_graph=True)
    grads = _grads(net.parameters())
    net.zero_grad(set_to_none=True)
    return grads


def _agents_reached(grads: list[torch.Tensor]) -> list[int]:
    """Agents whose slice of a stacked network has a non-zero gradient."""
    n = grads[0].shape[0]
    return [j for j in range(n) if any(g[j].abs().sum() > 0 for g in grads)]


def _grad_gap(got: list[torch.Tensor], expected: list[torch.Tensor], i: int) -> float:
    return max(float((g[i] - e[i]).abs().max()) for g, e in zip(got, expected))


def _grad_scale(expected: list[torch.Tensor], i: int) -> float:
    return max(float(e[i].abs().max()) for e in expected)


def check_critic_loss(critic_loss) -> bool:
    """``critic_loss(learner, obs, actions_onehot, targets) -> (A,)``: mean_b (Q_i(O, a_1..a_n) - y_i)^2."""
    name = "critic_loss"
    learner, (obs, actions, rewards, next_obs) = maddpg_fixture()
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()  # (B, A, n)
    targets = learner.critic_targets(rewards, next_obs)  # (A, B)
    got = _call(name, critic_loss, learner, obs, onehot, targets)
    if got is NOT_WRITTEN:
        return False
    expected = learner.critic_loss(obs, onehot, targets)
    _expect_tensor(name, got, expected.shape, "(n_agents,): one loss per agent")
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
    _compare(name, got, expected, ("agent",), hints)
    for i in range(learner.n_agents):
        got_grads, expected_grads = _reach(got, learner.critics, i), _reach(expected, learner.critics, i)
        reached = _agents_reached(got_grads)
        if i not in reached:
            raise AssertionError(f"{name}: gradient missing: agent {i} ({NAMES[i]})'s loss sends no gradient into "
                                 "its critic (was Q computed under torch.no_grad(), or detached?)")
        if reached != [i]:
            others = ", ".join(NAMES[j] for j in reached if j != i)
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s loss reaches the critics of "
                                 f"{others}; each critic learns from its own agent's loss alone")
        gap = _grad_gap(got_grads, expected_grads, i)
        if gap > ATOL + RTOL * _grad_scale(expected_grads, i):
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s critic gradient differs from "
                                 f"the library's by up to {gap:.4g} (is the target y a constant?)")
    return _correct(name, "losses and every critic's gradient match MADDPG.critic_loss")


# -- notebook 01: the actor ------------------------------------------------------------------
def check_actor_loss(actor_loss) -> bool:
    """``actor_loss(learner, obs, actions_onehot) -> (A,)``: -Q_i(O, a_1..GS(mu_i(o_i))..a_n) + logit penalty."""
    name = "actor_loss"
    learner, (obs, actions, _, _) = maddpg_fixture()
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()  # (B, A, n)
    state = learner.generator.get_state()
    frozen = [p.requires_grad for p in learner.critics.parameters()]
    got = _call(name, _with_generator, learner, state, actor_loss, learner, obs, onehot)
    if got is NOT_WRITTEN:
        return False
    if [p.requires_grad for p in learner.critics.parameters()] != frozen:
        raise AssertionError(f"{name}: the function left learner.critics with requires_grad changed; "
                             "MADDPG.update freezes the critics itself around the actor step")
    expected = _with_generator(learner, state, learner.actor_loss, obs, onehot)
    _expect_tensor(name, got, expected.shape, "(n_agents,): one loss per agent")
    wrong = copy.deepcopy(learner)
    wrong.config = dataclasses.replace(learner.config, actor_logit_reg=0.0)
    no_penalty = _with_generator(wrong, state, wrong.actor_loss, obs, onehot)
    with torch.no_grad():
        logits = learner.actors(obs.transpose(0, 1))  # (A, B, n)
        penalty = learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))
    hints = [
        ("the logit penalty actor_logit_reg * mean(mu_i(o_i)^2) is missing", no_penalty),
        ("the sign: the actor *maximises* Q_i, so its loss is -Q_i (plus the penalty)", -no_penalty + penalty),
        ("the critic term is missing: -mean_b Q_i(O, a_1..a_i..a_n)", penalty),
    ]
    _compare(name, got, expected, ("agent",), hints)
    for i in range(learner.n_agents):
        got_grads, expected_grads = _reach(got, learner.actors, i), _reach(expected, learner.actors, i)
        reached = _agents_reached(got_grads)
        if i not in reached:
            raise AssertionError(f"{name}: gradient missing: agent {i} ({NAMES[i]})'s loss sends no gradient into "
                                 "its actor mu_i (was the loss computed under torch.no_grad(), or detached?)")
        if reached != [i]:
            others = ", ".join(NAMES[j] for j in reached if j != i)
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s loss reaches the actors of "
                                 f"{others}; the other agents' actions must come from the buffer (actions_onehot), "
                                 "not from their actors")
        gap = _grad_gap(got_grads, expected_grads, i)
        if gap > ATOL + RTOL * _grad_scale(expected_grads, i):
            through_penalty_only = _penalty_only_grads(learner, obs, i)
            cause = ""
            if _grad_gap(got_grads, through_penalty_only, i) <= ATOL + RTOL * _grad_scale(through_penalty_only, i):
                cause = (" Only the logit penalty reaches the actor: no gradient comes through the critic, it stops "
                         "there and never reaches the policy. Agent i's own action must be the "
                         "straight-through sample gumbel_softmax(logits_i, learner.generator): a hard one-hot "
                         "(gumbel_max_onehot, argmax) or the buffer's action blocks the gradient.")
            raise AssertionError(f"{name}: gradient wrong: agent {i} ({NAMES[i]})'s actor gradient differs from "
                                 f"the library's by up to {gap:.4g}.{cause}")
    learner.critics.zero_grad(set_to_none=True)
    return _correct(name, "losses and every actor's gradient match MADDPG.actor_loss, straight-through")


def _penalty_only_grads(learner: MADDPG, obs: torch.Tensor, i: int) -> list[torch.Tensor]:
    """The gradient on the actors of agent i's logit penalty alone."""
    logits = learner.actors(obs.transpose(0, 1))
    penalty = learner.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))  # (A,)
    return _reach(penalty, learner.actors, i)


# -- notebook 02: the intrinsic reward ---------------------------------------------------------
def check_intrinsic_reward(intrinsic_reward) -> bool:
    """``intrinsic_reward(icm, obs, actions, next_obs) -> (B, A)``: eta * 1/2 ||x'_{t+1} - x_{t+1}||^2."""
    name = "intrinsic_reward"
    icm, (obs, actions, next_obs) = icm_fixture()
    got = _call(name, intrinsic_reward, icm, obs, actions, next_obs)
    if got is NOT_WRITTEN:
        return False
    expected = icm.intrinsic_reward(obs, actions, next_obs)
    _expect_tensor(name, got, expected.shape, "(B, n_agents): one reward per transition and agent")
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
    _compare(name, got, expected, ("transition", "agent"), hints)
    return _correct(name, f"r^ir matches ICM.intrinsic_reward on {BATCH} transitions for all {icm.n_agents} agents")


# -- notebook 03: selection and the exploration phase ------------------------------------------
def check_selection_weights(selection_weights) -> bool:
    """``selection_weights(archive, power) -> (cells, p)``: p(c) proportional to 1 / (chosen(c) + 1) ** power."""
    name = "selection_weights"
    explorer = goexplore_fixture()
    archive, power = explorer.archives[-1], explorer.config.selection_power  # the prey's
    before = copy.deepcopy(archive)
    got = _call(name, selection_weights, archive, power)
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
    _expect_tensor(name, p, (len(cells),), "(n_cells,): one probability per cell")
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
    _compare(name, p, expected, ("cell",), hints)
    return _correct(name, f"probabilities match Archive.weights on the prey's {len(cells)} cells")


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
        if _call(name, explore_phase, got, buffer_g, 1 + k) is NOT_WRITTEN:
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
    return _correct(name, f"{PHASES} phases store the same transitions and make the same archive updates "
                          "as GoExplore.explore")

