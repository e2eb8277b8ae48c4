"""MADDPG with discrete actions through Gumbel-softmax (notebook 01_maddpg).

Lowe et al. 2017, as the paper uses it ("Methodology / MADDPG"): one actor
``mu_i(o_i)`` per agent on its own (masked) observation, one centralised critic
``Q_i(O, a_1..a_n)`` per agent on the joint view ``O`` (all agents' observations)
and every agent's action. With ``y_i = r_i + gamma * Q'_i(O', a'_1..a'_n)``,
``a'_j ~ mu'_j(o'_j)`` (target actors):

    critic:  L(theta_i) = E[(Q_i(O, a_1..a_n) - y_i)^2]
    actor:   grad J(theta_i) = E[grad_{a_i} Q_i(O, a_1..a_i..a_n) grad mu_i(o_i)],
             a_i = mu_i(o_i), the other agents' actions from the replay buffer.

Discrete actions: ``mu_i`` outputs logits; the action is a Gumbel-softmax sample,
used *straight-through*: the forward pass is the one-hot of the sampled action
(what the game executes and the buffer stores), the backward pass the gradient of
the soft sample. So the critic only ever sees one-hot actions.

The agents' networks are stacked: weight tensors of shape (n_agents, fan_in,
fan_out), one batched matmul per layer (:class:`StackedMLP`). Each agent's
slice is an independent network with its own gradients; nothing is shared.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from igx_lite.errors import ConfigError


@dataclass(frozen=True)
class MADDPGConfig:
    """MADDPG's hyperparameters. Defaults: the paper, else Lowe et al. 2017 (openai/maddpg)."""

    hidden: int = 64
    """Units in each of the two hidden ReLU layers (paper: "two-layer ReLU MLPs with 64 cells")."""
    lr_actor: float = 1e-2
    """Adam learning rate of the actors (openai/maddpg ``--lr 1e-2``, used for both networks)."""
    lr_critic: float = 1e-2
    """Adam learning rate of the critics (openai/maddpg; the paper says only "slightly higher")."""
    gamma: float = 0.95
    """Discount factor (openai/maddpg ``--gamma 0.95``)."""
    batch_size: int = 1024
    """Transitions per gradient step (openai/maddpg ``--batch-size 1024``)."""
    buffer_size: int = 1_000_000
    """Replay capacity in transitions (openai/maddpg ``1e6``); storage is sized to the run."""
    tau: float = 0.01
    """Soft target update: target <- (1 - tau) target + tau online (openai/maddpg polyak 1 - 1e-2).
    ``tau = 1`` makes it a hard copy."""
    grad_clip: float = 0.5
    """Largest gradient norm, over all of one agent's network (openai/maddpg 0.5; it clips per
    tensor, PyTorch ports clip the whole network's norm, as here)."""
    actor_logit_reg: float = 1e-3
    """Weight of the mean squared logits added to the actor loss (openai/maddpg ``p_reg * 1e-3``)."""
    update_every: int = 100
    """Environment steps between gradient steps (openai/maddpg: one per 100 steps). The paper's
    timing suggests 1 (preset ``per-step``); see interpretation 01.2."""
    target_update_every: int = 10
    """Environment steps between soft target updates (paper: "the target network is updated every
    10 steps"; openai/maddpg: after every gradient step). Interpretation 01.1."""
    warmup: int = 1024
    """Transitions in the buffer before learning starts. openai/maddpg waits for
    batch_size * max_episode_len (25,600 with its 25-step episodes; 102,400 with the paper's
    100-step episodes, more than a 500-episode run holds); here: one batch. Interpretation 01.3."""

    def __post_init__(self) -> None:
        for name in ("hidden", "batch_size", "buffer_size", "update_every", "target_update_every", "warmup"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"{name} = {value!r} is not allowed: expected an integer >= 1")
        for name in ("lr_actor", "lr_critic", "grad_clip", "actor_logit_reg", "gamma", "tau"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"{name} = {getattr(self, name)!r} is not allowed: expected a finite number")
        for name, largest in RANGES.items():  # legal floats, but ones no run can learn with, are refused here
            if not 0 < getattr(self, name) <= largest:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is not allowed: expected 0 < {name} <= {largest:g}")
        for name in ("gamma", "tau"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is not allowed: expected 0 < {name} <= 1")
        if not 0 <= self.actor_logit_reg <= MAX_LOGIT_REG:
            raise ConfigError(f"actor_logit_reg = {self.actor_logit_reg!r} is not allowed: "
                              f"expected 0 <= actor_logit_reg <= {MAX_LOGIT_REG:g}")


RANGES = {"lr_actor": 1.0, "lr_critic": 1.0, "grad_clip": 1e6}
"""The largest value each of these may take (each must be > 0): a learning rate above 1, or a clip that
clips nothing, is a typo (``1e30``) long before it is an experiment, and would stop a run only once its
numbers were no longer finite."""
MAX_LOGIT_REG = 1e3
"""The largest ``actor_logit_reg``: a thousand times the logits' own loss scale."""

PRESETS = {
    "default": MADDPGConfig(),
    "per-step": MADDPGConfig(update_every=1),
}
"""``default``: the paper's text (Lowe's cadence). ``per-step``: one gradient step per
environment step, what the paper's reported training time (360 ms per step) implies."""


class StackedMLP(nn.Module):
    """``n`` independent MLPs with the same layer sizes, run as one batched matmul per layer.

    Input (n, batch, sizes[0]) -> output (n, batch, sizes[-1]); ReLU between layers.
    Each network is initialised like ``nn.Linear`` (uniform in +-1/sqrt(fan_in)).
    """

    def __init__(self, n: int, sizes: list[int], generator: torch.Generator) -> None:
        super().__init__()
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:]):
            bound = 1 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(torch.empty(n, fan_in, fan_out).uniform_(-bound, bound, generator=generator)))
            self.biases.append(nn.Parameter(torch.empty(n, 1, fan_out).uniform_(-bound, bound, generator=generator)))

        self.layers = tuple(zip(self.weights, self.biases))  # plain tuple: fast to iterate

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        w, b = self.layers[0]
        return self.after_first(torch.baddbmm(b, x, w))  # b + x @ w, for every agent at once

    def after_first(self, x: torch.Tensor) -> torch.Tensor:
        """The rest of the network, from the first layer's output ``x`` (before its ReLU).

        For callers that compute the first layer their own way (``igx_lite.icm``).
        """
        for w, b in self.layers[1:]:
            x = torch.baddbmm(b, torch.relu_(x), w)  # in place: x is this network's own intermediate
        return x

    # -- a fast path for acting, not part of the method ----------------------------------------------------
    # Acting runs the actors on one observation at a time, where torch's per-call overhead costs more than the
    # arithmetic. These two methods compute ``forward`` in numpy instead, on views of the same parameters;
    # tests/test_maddpg.py::test_stacked_mlp_is_one_independent_mlp_per_agent holds them equal to ``forward``.
    def numpy_forward(self, x: np.ndarray) -> np.ndarray:
        """The same function on one input row per network, in numpy: (n, fan_in) -> (n, out).

        For acting, one step at a time, where torch's per-call overhead dominates. It reads
        numpy views that share memory with the parameters, so it always sees the latest
        weights (optimisers and load_state_dict update parameters in place).
        """
        views = self.numpy_views()
        for k, (w, b) in enumerate(views):
            x = np.matmul(x[:, None, :], w)[:, 0] + b
            if k < len(views) - 1:
                x = np.maximum(x, 0.0)
        return x

    def numpy_views(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each layer's weights (n, fan_in, fan_out) and biases (n, fan_out) as numpy arrays sharing memory with
        the parameters (made once, kept)."""
        if not hasattr(self, "_views"):
            self._views = [(w.detach().numpy(), b.detach().numpy()[:, 0]) for w, b in self.layers]
        return self._views

    def __getstate__(self):
        # The numpy views share memory with this module's parameters only; a copy rebuilds its own.
        state = self.__dict__.copy()
        state.pop("_views", None)
        return state


def gumbel_noise(shape: torch.Size, generator: torch.Generator) -> torch.Tensor:
    """Standard Gumbel noise, ``-log(-log(U))`` with ``U ~ Uniform(0, 1)``."""
    u = torch.rand(shape, generator=generator).clamp_(min=1e-20)  # rand can return exactly 0
    return -torch.log(-torch.log(u))


def gumbel_noise_numpy(shape: tuple, rng: np.random.Generator) -> np.ndarray:
    """The same Gumbel(0, 1) noise for acting, drawn from numpy's generator (the acting loop runs in numpy, one
    step at a time, where a torch call per step costs more than the step): ``-log(E)`` with ``E ~ Exp(1)``, and
    ``E = -log(U)``, so this is :func:`gumbel_noise`'s ``-log(-log(U))``."""
    return -np.log(rng.exponential(size=shape))


def gumbel_softmax(logits: torch.Tensor, generator: torch.Generator, temperature: float = 1.0) -> torch.Tensor:
    """Straight-through Gumbel-softmax sample of shape ``logits.shape``.

    Forward: one-hot of ``argmax(logits + g)``, ``g ~ Gumbel(0, 1)`` (an exact sample of the
    softmax policy). Backward: the gradient of ``softmax((logits + g) / temperature)``.
    """
    z = (logits + gumbel_noise(logits.shape, generator)) / temperature
    # softmax by hand: torch's CPU softmax over a last dimension of 5 is several times slower.
    e = (z - z.amax(dim=-1, keepdim=True).detach()).exp()
    soft = e / e.sum(dim=-1, keepdim=True)
    hard = (soft == soft.amax(dim=-1, keepdim=True)).to(soft.dtype)  # one-hot of the argmax
    return hard - soft.detach() + soft  # value: hard; gradient: soft's


def gumbel_max_onehot(logits: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """The forward value of :func:`gumbel_softmax` alone (no gradient needed)."""
    z = logits + gumbel_noise(logits.shape, generator)
    return (z == z.amax(dim=-1, keepdim=True)).to(logits.dtype)


def clip_grad_norm_per_agent(params: list[nn.Parameter], max_norm: float) -> torch.Tensor:
    """Scale each agent's gradients so that their norm over its whole network is <= ``max_norm``.

    ``params`` are stacked (agent first); returns the norms before clipping, (n_agents,).
    Per agent it is ``torch.nn.utils.clip_grad_norm_`` on that agent's network.
    """
    sq = sum(p.grad.pow(2).flatten(1).sum(dim=1) for p in params)
    norms = sq.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)  # the same epsilon as torch's
    for p in params:
        p.grad.mul_(scale.view(-1, *([1] * (p.dim() - 1))))
    return norms


def soft_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """target <- (1 - tau) * target + tau * online, parameter by parameter."""
    with torch.no_grad():
        for t, p in zip(target.parameters(), online.parameters()):
            t.mul_(1 - tau).add_(p, alpha=tau)


class MADDPG:
    """Actors, critics, their targets and optimisers for ``len(obs_dims)`` agents.

    Observations come padded to ``max(obs_dims)`` (as :class:`igx_lite.env.TagGame` gives
    them); the padding is zero, so a padded input row acts like the shorter one.
    """

    def __init__(self, obs_dims: tuple[int, ...], n_actions: int, config: MADDPGConfig, seed: int) -> None:
        self.config, self.obs_dims, self.n_actions = config, tuple(obs_dims), n_actions
        A, D, h = len(obs_dims), max(obs_dims), config.hidden
        self.n_agents, self.max_obs_dim = A, D
        self.generator = torch.Generator().manual_seed(seed)  # init and Gumbel noise in updates
        critic_in = sum(obs_dims) + A * n_actions  # the joint view O and every agent's action
        self.actors = StackedMLP(A, [D, h, h, n_actions], self.generator)
        self.critics = StackedMLP(A, [critic_in, h, h, 1], self.generator)
        self.target_actors = copy.deepcopy(self.actors)
        self.target_critics = copy.deepcopy(self.critics)
        self.actor_optim = torch.optim.Adam(self.actors.parameters(), lr=config.lr_actor)
        self.critic_optim = torch.optim.Adam(self.critics.parameters(), lr=config.lr_critic)
        # Columns of a flattened (A * D) padded observation that make the joint view O.
        self.joint_index = torch.tensor([i * D + c for i, d in enumerate(obs_dims) for c in range(d)])

    # -- acting -------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: np.ndarray, rng: np.random.Generator | None = None,
            logits: np.ndarray | None = None) -> np.ndarray:
        """Joint action (n_agents,) for observations (n_agents, max_obs_dim).

        With ``rng``: a sample of each agent's softmax policy (Gumbel-max, the forward pass
        of the Gumbel-softmax), for exploration. Without: the greedy action, argmax of logits.
        ``logits`` (n_agents, n_actions): the actors' for ``obs``, where they are computed already
        (the seed-batched engine computes every seed's at once).
        """
        if logits is None:
            logits = self.actors.numpy_forward(obs)  # (A, n_actions)
        if rng is not None:
            logits = logits + gumbel_noise_numpy(logits.shape, rng)
        return logits.argmax(axis=1)

    # -- learning -----------------------------------------------------------
    def joint_view(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, A, D) padded observations -> (B, sum(obs_dims)): the paper's O."""
        return obs.flatten(1).index_select(1, self.joint_index)

    @torch.no_grad()
    def target_actions(self, next_obs: torch.Tensor) -> torch.Tensor:
        """a'_j ~ mu'_j(o'_j): every agent's next action, a Gumbel-max sample of its target actor, one-hot
        (A, B, n) for next observations (B, A, D)."""
        return gumbel_max_onehot(self.target_actors(next_obs.transpose(0, 1)), self.generator)

    def critic_targets(self, rewards: torch.Tensor, next_obs: torch.Tensor,
                       next_actions: torch.Tensor | None = None) -> torch.Tensor:
        """y_i = r_i + gamma * Q'_i(O', a'_1..a'_n), a'_j sampled from target actor j; (A, B).

        Episodes end only by the time limit, which is not a terminal state: always bootstrap.
        ``next_actions`` (A, B, n) one-hot: the a' to assume instead (:class:`igx_lite.evader.FixedAgents`
        hands in its rules' for the agents that follow one); by default :meth:`target_actions`.
        """
        with torch.no_grad():
            if next_actions is None:
                next_actions = self.target_actions(next_obs)  # (A, B, n)
            joint = torch.cat([self.joint_view(next_obs), next_actions.transpose(0, 1).flatten(1)], dim=1)
            q_next = self.target_critics(joint.expand(self.n_agents, -1, -1)).squeeze(-1)  # (A, B)
            return rewards.T + self.config.gamma * q_next

    def critic_loss(self, obs, actions_onehot, targets) -> torch.Tensor:
        """(A,) mean squared TD error of each agent's critic on the buffer's joint actions."""
        joint = torch.cat([self.joint_view(obs), actions_onehot.flatten(1)], dim=1)  # (B, in)
        q = self.critics(joint.expand(self.n_agents, -1, -1)).squeeze(-1)  # (A, B)
        return (q - targets).pow(2).mean(dim=1)

    def actor_loss(self, obs, actions_onehot) -> torch.Tensor:
        """(A,) -Q_i(O, a_1..mu_i(o_i)..a_n) + logit regulariser; others' actions from the buffer."""
        A = self.n_agents
        logits = self.actors(obs.transpose(0, 1))  # (A, B, n)
        own = gumbel_softmax(logits, self.generator)  # (A, B, n), straight-through
        # Critic i's input: the buffer's joint action with agent i's own slot replaced by `own`.
        is_own = torch.eye(A, dtype=torch.bool).view(A, 1, A, 1)
        joint_actions = torch.where(is_own, own.unsqueeze(2), actions_onehot.unsqueeze(0))  # (A, B, A, n)
        O = self.joint_view(obs).expand(A, -1, -1)
        q = self.critics(torch.cat([O, joint_actions.flatten(2)], dim=2)).squeeze(-1)  # (A, B)
        return -q.mean(dim=1) + self.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))

    def update(self, obs, actions, rewards, next_obs, next_actions=None) -> dict[str, np.ndarray]:
        """One gradient step of every critic, then every actor, on a batch.

        obs, next_obs: (B, A, D) float32; actions: (B, A) int64; rewards: (B, A) float32; next_actions:
        as :meth:`critic_targets` takes them (by default the target actors' samples).
        Returns each agent's losses and gradient norms (before clipping), as (A,) arrays.
        """
        actions_onehot = nn.functional.one_hot(actions, self.n_actions).float()  # (B, A, n)
        y = self.critic_targets(rewards, next_obs, next_actions)
        critic_loss = self.critic_loss(obs, actions_onehot, y)
        self.critic_optim.zero_grad(set_to_none=False)
        critic_loss.sum().backward()  # agents' parameters are disjoint: sum = each its own loss
        critic_norm = clip_grad_norm_per_agent(list(self.critics.parameters()), self.config.grad_clip)
        self.critic_optim.step()

        self.critics.requires_grad_(False)  # the actor step must not move the critics
        try:
            actor_loss = self.actor_loss(obs, actions_onehot)
            self.actor_optim.zero_grad(set_to_none=False)
            actor_loss.sum().backward()
        finally:
            self.critics.requires_grad_(True)
        actor_norm = clip_grad_norm_per_agent(list(self.actors.parameters()), self.config.grad_clip)
        self.actor_optim.step()
        return {
            "critic_loss": critic_loss.detach().numpy(),
            "actor_loss": actor_loss.detach().numpy(),
            "critic_grad_norm": critic_norm.numpy(),
            "actor_grad_norm": actor_norm.numpy(),
        }

    def update_targets(self) -> None:
        soft_update(self.target_actors, self.actors, self.config.tau)
        soft_update(self.target_critics, self.critics, self.config.tau)

    # -- checkpoints --------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "actors": self.actors.state_dict(),
            "critics": self.critics.state_dict(),
            "target_actors": self.target_actors.state_dict(),
            "target_critics": self.target_critics.state_dict(),
            "actor_optim": self.actor_optim.state_dict(),
            "critic_optim": self.critic_optim.state_dict(),
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.actors.load_state_dict(state["actors"])
        self.critics.load_state_dict(state["critics"])
        self.target_actors.load_state_dict(state["target_actors"])
        self.target_critics.load_state_dict(state["target_critics"])
        self.actor_optim.load_state_dict(state["actor_optim"])
        self.critic_optim.load_state_dict(state["critic_optim"])
        self.generator.set_state(state["generator"])
