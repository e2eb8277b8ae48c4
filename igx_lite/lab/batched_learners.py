"""MADDPG and the curiosity module for S seeds at once, stacked over seeds x agents.

The reference, :class:`igx_lite.maddpg.MADDPG` and :class:`igx_lite.icm.ICM`, already stacks its agents'
networks into one batched multiply per layer. Here the stack holds every agent of every seed: weight
tensors of shape (S * A, fan_in, fan_out), seed-major (rows s * A .. s * A + A - 1 are seed s's agents).
Each seed keeps what makes its run its own: its torch generator (the Gumbel noise of its updates), its
batch and its fixed agents' rules.

How they are kept equal to the reference, bit for bit (``tests/test_batched.py``):

- they are *built from* S reference objects: their weights are the references' initial weights, concatenated;
- every operation is the reference's, on tensors with one more leading dimension. Elementwise operations and
  the reductions over one network's own rows do not depend on how many networks the stack holds, and a
  batched matrix multiply gives each matrix the same result whether the batch holds 4 matrices or 120 (on
  the CPUs this was checked on; :mod:`igx_lite.lab.recheck` says where a machine departs);
- each seed's random numbers are drawn from its own generator, in the reference's order and shapes.

The references stay whole: their parameters become views of their rows of the stacks, and each keeps its
own optimisers, which step its rows (so a seed's Adam state and step count are its own, and a seed whose
update falls elsewhere, as when seeds reach the warm-up apart, is updated by its reference alone). A seed's
checkpoint is its reference's ``state_dict``, cloned (:func:`igx_lite.lab.batched.detached`).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from igx_lite.icm import ICM

from igx_lite.errors import NonFiniteError
from igx_lite.maddpg import MADDPG, StackedMLP, clip_grad_norm_per_agent, soft_update


def stack_modules(modules: list[StackedMLP]) -> StackedMLP:
    """One StackedMLP holding every network of ``modules`` (each n networks), in order; each module's
    parameters are then pointed at its rows of the stack, so that the references see (and change) the
    stack's weights."""
    stacked = copy.deepcopy(modules[0])
    n = modules[0].weights[0].shape[0]
    with torch.no_grad():
        for name, p in stacked.named_parameters():
            p.data = torch.cat([dict(m.named_parameters())[name].detach() for m in modules]).contiguous()
    stacked.layers = tuple(zip(stacked.weights, stacked.biases))
    stacked.__dict__.pop("_views", None)
    for s, module in enumerate(modules):
        for p_ref, p in zip(module.parameters(), stacked.parameters()):
            p_ref.data = p.data[s * n:(s + 1) * n]
        module.__dict__.pop("_views", None)  # numpy views of the old tensors
    return stacked


def share_grads(stacked: list[torch.nn.Parameter], references: list[list[torch.nn.Parameter]]) -> None:
    """Point every reference's gradients at its rows of the stack's (before the references' optimisers step)."""
    for s, params in enumerate(references):
        for p_ref, p in zip(params, stacked):
            n = p_ref.shape[0]
            p_ref.grad = p.grad[s * n:(s + 1) * n]


def seed_noise(generators: list[torch.Generator], shape: tuple[int, ...]) -> torch.Tensor:
    """Uniform numbers, ``shape`` per seed from its own generator, concatenated along dim 0 (clamped as
    :func:`igx_lite.maddpg.gumbel_noise` clamps them), turned into Gumbel noise in one go."""
    u = torch.cat([torch.rand(shape, generator=g) for g in generators]).clamp_(min=1e-20)
    return -torch.log(-torch.log(u))


class BatchedMADDPG:
    """S seeds' MADDPG learners (same config, same game) as one stack of S x A networks."""

    def __init__(self, learners: list[MADDPG], rules: list[dict] | None = None) -> None:
        """``rules``: each seed's fixed agents, agent -> rule (:class:`igx_lite.evader.FixedAgents`), whose next
        actions the critics' targets take from the rule; none by default."""
        first = learners[0]
        self.config, self.obs_dims, self.n_actions = first.config, first.obs_dims, first.n_actions
        self.n_seeds, self.n_agents, self.max_obs_dim = len(learners), first.n_agents, first.max_obs_dim
        # Each seed's MADDPG (or the FixedAgents around it), its parameters views of its rows of the stacks.
        self.references = learners
        self.generators = [learner.generator for learner in learners]  # shared with the references
        self.rules = rules or [{} for _ in learners]
        self.actors = stack_modules([learner.actors for learner in learners])
        self.critics = stack_modules([learner.critics for learner in learners])
        self.target_actors = stack_modules([learner.target_actors for learner in learners])
        self.target_critics = stack_modules([learner.target_critics for learner in learners])
        self.joint_index = first.joint_index
        A = self.n_agents
        self.is_own = torch.eye(A, dtype=torch.bool).view(1, A, 1, A, 1)

    # -- acting -------------------------------------------------------------
    def logits(self, obs: np.ndarray) -> np.ndarray:
        """(S, A, D) observations -> (S, A, n_actions) logits, the reference's numpy forward per network."""
        S, A = self.n_seeds, self.n_agents
        return self.actors.numpy_forward(obs.reshape(S * A, -1)).reshape(S, A, -1)

    # -- learning -----------------------------------------------------------
    def joint_view(self, obs: torch.Tensor) -> torch.Tensor:
        """(S, B, A, D) -> (S, B, sum(obs_dims))."""
        return obs.flatten(2).index_select(2, self.joint_index)

    def _spread(self, x: torch.Tensor) -> torch.Tensor:
        """(S, B, F) -> (S * A, B, F): every agent of a seed gets its seed's rows."""
        S, B, F = x.shape
        return x.unsqueeze(1).expand(S, self.n_agents, B, F).reshape(S * self.n_agents, B, F)

    def critic_targets(self, rewards: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
        S, B, A, D = next_obs.shape
        n = self.n_actions
        with torch.no_grad():
            logits = self.target_actors(next_obs.transpose(1, 2).reshape(S * A, B, D))
            z = logits + seed_noise(self.generators, (A, B, n))
            next_actions = (z == z.amax(dim=-1, keepdim=True)).to(logits.dtype).view(S, A, B, n)
            for s, fixed in enumerate(self.rules):  # as FixedAgents.target_actions, seed by seed
                for i, rule in fixed.items():
                    chosen = torch.from_numpy(np.asarray(rule(next_obs[s, :, i].numpy()), dtype=np.int64))
                    next_actions[s, i] = nn.functional.one_hot(chosen, n).to(next_actions.dtype)
            joint = torch.cat([self.joint_view(next_obs), next_actions.transpose(1, 2).flatten(2)], dim=2)
            q_next = self.target_critics(self._spread(joint)).view(S, A, B)
            return rewards.transpose(1, 2) + self.config.gamma * q_next  # (S, A, B)

    def critic_loss(self, obs, actions_onehot, targets) -> torch.Tensor:
        S, B = obs.shape[:2]
        joint = torch.cat([self.joint_view(obs), actions_onehot.flatten(2)], dim=2)
        q = self.critics(self._spread(joint)).squeeze(-1)  # (S * A, B)
        return (q - targets.reshape(S * self.n_agents, B)).pow(2).mean(dim=1)

    def actor_loss(self, obs, actions_onehot) -> torch.Tensor:
        S, B, A, D = obs.shape
        n = self.n_actions
        logits = self.actors(obs.transpose(1, 2).reshape(S * A, B, D))  # (S * A, B, n)
        z = logits + seed_noise(self.generators, (A, B, n))  # gumbel_softmax at temperature 1
        e = (z - z.amax(dim=-1, keepdim=True).detach()).exp()
        soft = e / e.sum(dim=-1, keepdim=True)
        hard = (soft == soft.amax(dim=-1, keepdim=True)).to(soft.dtype)
        own = hard - soft.detach() + soft
        joint_actions = torch.where(self.is_own, own.view(S, A, B, 1, n), actions_onehot.unsqueeze(1))
        O = self.joint_view(obs).unsqueeze(1).expand(S, A, B, -1)
        x = torch.cat([O, joint_actions.flatten(3)], dim=3).reshape(S * A, B, -1)
        q = self.critics(x).squeeze(-1)
        return -q.mean(dim=1) + self.config.actor_logit_reg * logits.pow(2).mean(dim=(1, 2))

    def update(self, obs, actions, rewards, next_obs) -> dict[str, np.ndarray]:
        """One gradient step of every seed's critics, then actors: obs (S, B, A, D), actions (S, B, A),
        rewards (S, B, A). Returns (S, A) arrays of each seed's losses and gradient norms."""
        S, A = self.n_seeds, self.n_agents
        actions_onehot = nn.functional.one_hot(actions, self.n_actions).float()  # (S, B, A, n)
        y = self.critic_targets(rewards, next_obs)
        critic_loss = self.critic_loss(obs, actions_onehot, y)
        self.critics.zero_grad(set_to_none=False)
        critic_loss.sum().backward()
        critic_norm = clip_grad_norm_per_agent(list(self.critics.parameters()), self.config.grad_clip)
        self._step("critics", "critic_optim")
        self.critics.requires_grad_(False)
        try:
            actor_loss = self.actor_loss(obs, actions_onehot)
            self.actors.zero_grad(set_to_none=False)
            actor_loss.sum().backward()
        finally:
            self.critics.requires_grad_(True)
        actor_norm = clip_grad_norm_per_agent(list(self.actors.parameters()), self.config.grad_clip)
        self._step("actors", "actor_optim")
        return {
            "critic_loss": critic_loss.detach().numpy().reshape(S, A),
            "actor_loss": actor_loss.detach().numpy().reshape(S, A),
            "critic_grad_norm": critic_norm.numpy().reshape(S, A),
            "actor_grad_norm": actor_norm.numpy().reshape(S, A),
        }

    def _step(self, module: str, optimiser: str) -> None:
        """Each seed's own Adam steps its rows (each seed keeps its optimiser and its step count)."""
        refs = [list(getattr(r, module).parameters()) for r in self.references]
        share_grads(list(getattr(self, module).parameters()), refs)
        for r in self.references:
            getattr(r, optimiser).step()


    def update_targets(self) -> None:
        soft_update(self.target_actors, self.actors, self.config.tau)
        soft_update(self.target_critics, self.critics, self.config.tau)


class BatchedICM:
    """S seeds' curiosity modules (same config) as one stack of S x A modules; as :class:`BatchedMADDPG`,
    each seed's :class:`~igx_lite.icm.ICM` keeps its optimiser and running statistics, and its parameters
    become views of its rows."""

    def __init__(self, modules: list[ICM]) -> None:
        first = modules[0]
        self.config, self.n_actions, self.references = first.config, first.n_actions, modules
        self.n_seeds, self.n_agents = len(modules), first.n_agents
        self.encoder = stack_modules([m.encoder for m in modules])
        self.forward_model = stack_modules([m.forward_model for m in modules])
        self.inverse_model = stack_modules([m.inverse_model for m in modules])
        self.params = [*self.encoder.parameters(), *self.forward_model.parameters(), *self.inverse_model.parameters()]
        self._row_offset = (torch.arange(self.n_seeds * self.n_agents) * self.n_actions).unsqueeze(1)
        self.mask = first.mask.repeat(self.n_seeds, 1, 1)

    # The reference's own functions, on the stack (they read only the attributes set above).
    encode, predict_next, predict_action = ICM.encode, ICM.predict_next, ICM.predict_action

    def step(self, obs, actions, next_obs) -> tuple[torch.Tensor, dict[str, np.ndarray]]:
        """``ICM.step`` for every seed: obs (S, B, A, D), actions (S, B, A) -> rewards (S, B, A) and (S, A)
        statistics. The rewards of seed s are the reference's (B, A) tensor, laid out as it is."""
        S, B, A, D = obs.shape
        o = obs.transpose(1, 2).reshape(S * A, B, D)
        o_next = next_obs.transpose(1, 2).reshape(S * A, B, D)
        a = actions.transpose(1, 2).reshape(S * A, B)
        phi, phi_next = self.encode(o), self.encode(o_next)
        predicted = self.predict_next(phi, a)
        if self.config.target == "observation":
            error = (predicted - o_next) * self.mask
        else:
            error = predicted - phi_next
        forward_error = 0.5 * error.pow(2).sum(dim=2)  # (S * A, B)
        logits = self.predict_action(phi, phi_next)
        rewards = [ref._reward(forward_error[s * A:(s + 1) * A], learn=True) for s, ref in enumerate(self.references)]
        forward_loss = forward_error.mean(dim=1)
        log_probs = logits - logits.logsumexp(dim=2, keepdim=True)
        picked = log_probs.gather(2, a.unsqueeze(2)).squeeze(2)
        inverse_loss = -picked.mean(dim=1)
        loss = (1 - self.config.beta) * inverse_loss + self.config.beta * forward_loss
        if not torch.isfinite(loss).all():
            raise NonFiniteError("the curiosity module's loss is not finite; lower ICMConfig.lr")
        for p in self.params:
            if p.grad is not None:
                p.grad.zero_()
        loss.sum().backward()
        clip_grad_norm_per_agent(self.params, self.config.grad_clip)
        share_grads(self.params, [ref.params for ref in self.references])
        for ref in self.references:
            ref.optim.step()
        with torch.no_grad():
            accuracy = (picked >= log_probs.amax(dim=2)).float().mean(dim=1)
        return rewards, {
            "icm_forward_loss": forward_loss.detach().numpy().reshape(S, A),
            "icm_inverse_loss": inverse_loss.detach().numpy().reshape(S, A),
            "icm_inverse_accuracy": accuracy.numpy().reshape(S, A),
        }
