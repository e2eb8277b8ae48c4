"""Shared fixtures: mpe2's simple_tag_v3, the reference the game is checked against."""

import numpy as np
import pytest
import torch
from mpe2 import simple_tag_v3

# One torch thread, as the kit's training uses: with two, small ops crawl on a busy 2-core machine.
torch.set_num_threads(1)


def mpe2_world_arrays(ref):
    """Positions (E, 2) and agent velocities (A, 2) of an mpe2 simple_tag env."""
    world = ref.unwrapped.world
    pos = np.array([e.state.p_pos for e in world.entities])
    vel = np.array([a.state.p_vel for a in world.agents])
    return pos, vel


@pytest.fixture
def make_mpe2():
    """Build mpe2 parallel envs that are closed after the test."""
    envs = []

    def make(**kwargs):
        env = simple_tag_v3.parallel_env(**kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()
