"""An intrinsic curiosity module per agent (notebook 02_curiosity).

Pathak et al. 2017, as the paper uses it ("Intrinsic Curiosity Module"): for
agent i, an encoder ``phi_i(o)``, a forward model ``f_i`` that predicts what
comes next from ``phi_i(o_t)`` and the action ``a_t``, and an inverse model
``g_i`` that predicts ``a_t`` from ``phi_i(o_t)`` and ``phi_i(o_{t+1})``:

    forward:    x'_{t+1} = f_i(phi_i(o_t), a_t),  L_F = 1/2 ||x'_{t+1} - x_{t+1}||^2
    inverse:    a'_t = g_i(phi_i(o_t), phi_i(o_{t+1})),  L_I = cross-entropy(a'_t, a_t)
    loss:       (1 - beta) L_I + beta L_F
    reward:     r^ir_t = eta * 1/2 ||x'_{t+1} - x_{t+1}||^2,   r_t = r^ir_t + r^er_t

What the forward model predicts, ``x``, is a switch (interpretation 02.1):
the paper's equations predict the next observation itself (``x = o``, the default);
Pathak's ICM predicts the next encoding (``x = phi(o)``).

Networks are stacked over agents like MADDPG's (one batched matmul per layer);
nothing is shared between agents.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from gymnasium.wrappers.utils import RunningMeanStd

from igx_lite.errors import ConfigError, NonFiniteError
from igx_lite.maddpg import StackedMLP, clip_grad_norm_per_agent

TARGETS = ("observation", "encoding")
FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest reward_clip the module's float32 rewards can be clipped to."""


@dataclass(frozen=True)
class ICMConfig:
    """The curiosity module's hyperparameters. Defaults: the paper, else Pathak et al. 2017."""

    hidden: int = 64
    """Units per layer: the encoder has two 64-unit ReLU layers, the forward and inverse
    models one 64-unit hidden layer each (paper, "Experimental Results")."""
    target: str = "observation"
    """What the forward model predicts: "observation" (the paper's equations: o'_{t+1}) or
    "encoding" (Pathak et al.: phi(o_{t+1})). Interpretation 02.1."""
    beta: float = 0.2
    """Weight of the forward loss against the inverse loss, (1 - beta) L_I + beta L_F
    (Pathak et al. 2017, noreward-rl FORWARD_LOSS_WT = 0.2)."""
    eta: float = 0.01
    """Scale of the intrinsic reward, eta * 1/2 ||prediction error||^2 (Pathak et al. 2017,
    noreward-rl PREDICTION_BETA = 0.01). Public multi-agent ports use 0.01 to 5."""
    lr: float = 1e-3
    """Adam learning rate of the module (Pathak et al. 2017, noreward-rl LEARNING_RATE = 1e-3)."""
    grad_clip: float = 40.0
    """Largest gradient norm per agent's module (noreward-rl GRAD_NORM_CLIP = 40)."""
    reward_clip: float | None = None
    """Clip each intrinsic reward to [0, reward_clip]; None: no clipping (the paper mentions none)."""
    normalise: bool = False
    """Divide each agent's forward error by the running standard deviation of all the forward errors
    its module has made so far, before eta scales it (Burda et al. 2019, RND, normalise intrinsic
    rewards by a running std; they use the intrinsic returns', we the per-transition errors'). The
    reward is then eta times a number of order 1 for every agent, whatever its observation's scale,
    and keeps that scale as the module learns (the live preset). False: the paper's raw error."""

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ConfigError(f"target = {self.target!r} is not allowed: expected one of {', '.join(TARGETS)}")
        if isinstance(self.hidden, bool) or not isinstance(self.hidden, int) or self.hidden < 1:
            raise ConfigError(f"hidden = {self.hidden!r} is not allowed: expected an integer >= 1")
        if not 0 <= self.beta <= 1:
            raise ConfigError(f"beta = {self.beta!r} is not allowed: expected 0 <= beta <= 1")
        for name in ("beta", "eta", "lr", "grad_clip"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"{name} = {getattr(self, name)!r} is not allowed: expected a finite number")
        for name, largest in RANGES.items():  # legal floats, but ones no run can learn with, are refused here
            if not 0 < getattr(self, name) <= largest:
                raise ConfigError(f"{name} = {getattr(self, name)!r} is not allowed: expected 0 < {name} <= {largest:g}")
        if self.reward_clip is not None and not 0 < self.reward_clip <= FLOAT32_MAX:
            raise ConfigError(f"reward_clip = {self.reward_clip!r} is not allowed: "
                              f"expected 0 < reward_clip <= {FLOAT32_MAX:.4g}, or None")


RANGES = {"eta": 1e3, "lr": 1.0, "grad_clip": 1e6}
"""The largest value each of these may take (each must be > 0). ``eta`` up to 1,000: intrinsic rewards a
thousand times the prediction error (the kit's presets use 0.01 and 0.3; public ports 0.01 to 5); beyond
that, and for a learning rate above 1, a value is a typo (``1e30``) that would stop a run only once its
numbers were no longer finite."""


class ICM:
    """One curiosity module per agent; observations padded to ``max(obs_dims)``, as MADDPG's."""

    def __init__(self, obs_dims: tuple[int, ...], n_actions: int, config: ICMConfig, seed: int) -> None:
        self.config, self.obs_dims, self.n_actions = config, tuple(obs_dims), n_actions
        A, D, h = len(obs_dims), max(obs_dims), config.hidden
        self.n_agents = A
        generator = torch.Generator().manual_seed(seed)
        out = D if config.target == "observation" else h
        self.encoder = StackedMLP(A, [D, h, h], generator)  # phi, with a ReLU after its last layer
        self.forward_model = StackedMLP(A, [h + n_actions, h, out], generator)
        self.inverse_model = StackedMLP(A, [2 * h, h, n_actions], generator)
        self.params = [*self.encoder.parameters(), *self.forward_model.parameters(),
                           *self.inverse_model.parameters()]
        self.optim = torch.optim.Adam(self.params, lr=config.lr, fused=True)  # fused: one kernel per tensor
        self._row_offset = (torch.arange(A) * n_actions).unsqueeze(1)  # agent i's rows of the flattened action rows
        # 1 on each agent's real observation entries, 0 on the padding: (A, 1, D).
        self.mask = torch.tensor([[c < d for c in range(D)] for d in obs_dims], dtype=torch.float32).unsqueeze(1)
        # Running mean and variance of each agent's forward errors (normalise), gymnasium's parallel update.
        self.error_stats = RunningMeanStd(shape=(A,))

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """phi(o): (A, B, D) -> (A, B, hidden)."""
        return torch.relu_(self.encoder(obs))  # in place: the encoder's output is a fresh tensor

    def predict_next(self, phi: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """f(phi(o_t), a_t) = ``forward_model([phi, one_hot(a)])``: (A, B, hidden), (A, B) -> (A, B, out).

        The first layer without building the concatenation: ``[phi, one_hot(a)] @ W`` is
        ``phi @ W[:hidden] + W[hidden + a]``, since a one-hot vector times a matrix picks a row.
        """
        w, b = self.forward_model.layers[0]
        h = phi.shape[2]
        rows = (w[:, h:] + b).flatten(0, 1)[actions + self._row_offset]  # (A, B, hidden): W[h + a] + b
        return self.forward_model.after_first(rows.baddbmm_(phi, w[:, :h]))  # in place: rows += phi @ W[:h]

    def predict_action(self, phi: torch.Tensor, phi_next: torch.Tensor) -> torch.Tensor:
        """g(phi(o_t), phi(o_{t+1})) = ``inverse_model([phi, phi_next])``: logits (A, B, n_actions).

        The first layer without building the concatenation: ``[phi, phi'] @ W = phi @ W[:h] + phi' @ W[h:]``.
        """
        w, b = self.inverse_model.layers[0]
        h = phi.shape[2]
        return self.inverse_model.after_first(torch.baddbmm(b, phi, w[:, :h]).baddbmm_(phi_next, w[:, h:]))

    def _errors(self, obs, actions, next_obs):
        """Per-transition forward errors 1/2 ||x' - x||^2 (A, B) and inverse logits (A, B, n)."""
        o, o_next = obs.transpose(0, 1), next_obs.transpose(0, 1)  # (A, B, D)
        phi, phi_next = self.encode(o), self.encode(o_next)  # (A, B, hidden) each
        predicted = self.predict_next(phi, actions.T)
        if self.config.target == "observation":
            error = (predicted - o_next) * self.mask  # the padding is not predicted
        else:
            error = predicted - phi_next
        forward_error = 0.5 * error.pow(2).sum(dim=2)  # (A, B)
        return forward_error, self.predict_action(phi, phi_next)

    def _reward(self, forward_error: torch.Tensor, learn: bool = False) -> torch.Tensor:
        """(A, B) forward errors -> (B, A) intrinsic rewards, checked; ``learn``: a training batch, whose
        errors join the running statistics first (views such as curiosity maps leave them alone)."""
        error = forward_error.detach()
        if self.config.normalise:
            if learn:
                self.error_stats.update(error.T.double().numpy())  # (B, A) samples
            std = torch.from_numpy(np.sqrt(self.error_stats.var)).to(error.dtype).clamp(min=1e-8)  # (A,)
            error = error / std[:, None]
        reward = self.config.eta * error.T
        if self.config.reward_clip is not None:
            reward = reward.clamp(max=self.config.reward_clip)
        if not torch.isfinite(reward).all():
            raise NonFiniteError(
                "the curiosity module produced a non-finite intrinsic reward; lower ICMConfig.lr or eta, "
                "or set reward_clip"
            )
        return reward

    @torch.no_grad()
    def intrinsic_reward(self, obs, actions, next_obs) -> torch.Tensor:
        """r^ir = eta * 1/2 ||x' - x||^2 for a batch: obs (B, A, D), actions (B, A) -> (B, A)."""
        return self._reward(self._errors(obs, actions, next_obs)[0])

    def _losses(self, forward_error: torch.Tensor, logits: torch.Tensor, actions: torch.Tensor):
        """Per agent (A,): the loss (1 - beta) L_I + beta L_F, L_F, L_I; and log p(a_t) (A, B), log p (A, B, n)."""
        forward_loss = forward_error.mean(dim=1)  # (A,): L_F, the batch's mean of 1/2 ||x' - x||^2
        # Cross-entropy by hand (torch's is twice as slow over 5 classes): -log softmax(logits)[a].
        log_probs = logits - logits.logsumexp(dim=2, keepdim=True)  # (A, B, n)
        picked = log_probs.gather(2, actions.T.unsqueeze(2)).squeeze(2)  # (A, B): log p(a_t)
        inverse_loss = -picked.mean(dim=1)  # (A,): L_I
        loss = (1 - self.config.beta) * inverse_loss + self.config.beta * forward_loss
        return loss, forward_loss, inverse_loss, picked, log_probs

    def loss(self, obs, actions, next_obs) -> torch.Tensor:
        """Each agent's module loss on a batch, (1 - beta) L_I + beta L_F: obs (B, A, D), actions (B, A) -> (A,),
        with its gradient (what :meth:`step` descends)."""
        forward_error, logits = self._errors(obs, actions, next_obs)
        return self._losses(forward_error, logits, actions)[0]

    def step(self, obs, actions, next_obs) -> tuple[torch.Tensor, dict[str, np.ndarray]]:
        """The batch's intrinsic rewards (B, A) before learning, then one gradient step of every module.

        One forward pass serves both: the reward is the forward error the module makes now.
        Returns the rewards and per-agent losses and inverse-model accuracy.
        """
        forward_error, logits = self._errors(obs, actions, next_obs)
        reward = self._reward(forward_error, learn=True)
        loss, forward_loss, inverse_loss, picked, log_probs = self._losses(forward_error, logits, actions)
        if not torch.isfinite(loss).all():
            raise NonFiniteError("the curiosity module's loss is not finite; lower ICMConfig.lr")
        self.optim.zero_grad(set_to_none=False)
        loss.sum().backward()
        clip_grad_norm_per_agent(self.params, self.config.grad_clip)
        self.optim.step()
        with torch.no_grad():  # the action taken has the largest logit (faster than argmax over 5)
            accuracy = (picked >= log_probs.amax(dim=2)).float().mean(dim=1)
        return reward, {
            "icm_forward_loss": forward_loss.detach().numpy(),
            "icm_inverse_loss": inverse_loss.detach().numpy(),
            "icm_inverse_accuracy": accuracy.numpy(),
        }

    def state_dict(self, optimiser: bool = True) -> dict:
        """Everything to resume exactly; ``optimiser=False``: the networks and statistics alone (model.pt)."""
        return {
            "encoder": self.encoder.state_dict(),
            "forward_model": self.forward_model.state_dict(),
            "inverse_model": self.inverse_model.state_dict(),
            **({"optim": self.optim.state_dict()} if optimiser else {}),
            "error_stats": {"mean": torch.from_numpy(self.error_stats.mean.copy()),
                            "var": torch.from_numpy(self.error_stats.var.copy()),
                            "count": torch.tensor(float(self.error_stats.count), dtype=torch.float64)},
        }

    def load_state_dict(self, state: dict) -> None:
        self.encoder.load_state_dict(state["encoder"])
        self.forward_model.load_state_dict(state["forward_model"])
        self.inverse_model.load_state_dict(state["inverse_model"])
        if "optim" in state:  # a model.pt keeps no optimiser state
            self.optim.load_state_dict(state["optim"])
        if "error_stats" in state:  # modules saved before normalisation existed have none
            stats = state["error_stats"]
            self.error_stats.mean, self.error_stats.var = stats["mean"].numpy().copy(), stats["var"].numpy().copy()
            self.error_stats.count = float(stats["count"])
