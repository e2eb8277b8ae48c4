"""A preallocated replay buffer of joint transitions (notebook 01_maddpg).

One row per environment step: every agent's observation, action, reward and
next observation. Arrays are allocated once; the oldest rows are overwritten
when it is full. Sampling is uniform, from a generator the caller owns.
"""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    def __init__(self, capacity: int, n_agents: int, obs_dim: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity = {capacity!r} is not allowed: expected an integer >= 1")
        self.capacity = capacity
        self.obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, n_agents), dtype=np.int64)
        self.rewards = np.zeros((capacity, n_agents), dtype=np.float32)
        self.size = 0  # rows filled
        self.cursor = 0  # next row to write

    def __len__(self) -> int:
        return self.size

    def add(self, obs: np.ndarray, actions: np.ndarray, rewards: np.ndarray, next_obs: np.ndarray) -> None:
        """Store one joint transition: (A, D), (A,), (A,), (A, D)."""
        i = self.cursor
        self.obs[i] = obs
        self.actions[i] = actions
        self.rewards[i] = rewards
        self.next_obs[i] = next_obs
        self.cursor = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        """A uniform batch, with replacement: obs (B, A, D), actions (B, A), rewards (B, A), next_obs."""
        if self.size == 0:
            raise RuntimeError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, batch_size)
        return (
            torch.from_numpy(self.obs[idx]),
            torch.from_numpy(self.actions[idx]),
            torch.from_numpy(self.rewards[idx]),
            torch.from_numpy(self.next_obs[idx]),
        )

    def state_dict(self) -> dict:
        """The filled rows as tensors (checkpoints load with ``weights_only=True``)."""
        n = self.size
        return {
            "capacity": self.capacity,
            "size": n,
            "cursor": self.cursor,
            "obs": torch.from_numpy(self.obs[:n].copy()),
            "next_obs": torch.from_numpy(self.next_obs[:n].copy()),
            "actions": torch.from_numpy(self.actions[:n].copy()),
            "rewards": torch.from_numpy(self.rewards[:n].copy()),
        }

    def load_state_dict(self, state: dict) -> None:
        if state["capacity"] != self.capacity or state["obs"].shape[1:] != self.obs.shape[1:]:
            raise ValueError(
                f"replay buffer shape mismatch: checkpoint {state['capacity']} x {tuple(state['obs'].shape[1:])}, "
                f"this run {self.capacity} x {self.obs.shape[1:]}"
            )
        n = state["size"]
        self.size, self.cursor = n, state["cursor"]
        for name in ("obs", "next_obs", "actions", "rewards"):
            getattr(self, name)[:n] = state[name].numpy()
