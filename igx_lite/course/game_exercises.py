"""Checks for notebook 00's exercises: the prey's boundary penalty for many positions at once (eq. 0.3), and an
agent's masked observation built from the world's arrays (eq. 0.4). Reported as :mod:`igx_lite.course.exercises`
reports: one line when right; a :class:`CheckFailed` naming the first wrong entry (and the likely cause when the
answer matches a typical mistake); "not written yet" for a stub.

Inside a check the library's answers refuse, by every path: ``igx_lite.env.boundary_penalty`` (under any name it
was imported as: its code is swapped while the check runs) and the game's ``observe``, ``observation``,
``visibility`` and ``rewards`` (on the student's copy and through the class)."""

from __future__ import annotations

import contextlib
import copy
import math

import numpy as np

from igx_lite.course.exercise_tools import (ATOL, NOT_WRITTEN, RTOL, CheckFailed, blocked, call, code_refused, correct,
                                            on_second)
from igx_lite.env import GameConfig, TagGame, boundary_penalty
from igx_lite.rollout import random_policy

SECOND_GAME = GameConfig(n_predators=2, n_landmarks=3, view_radius=0.8)
"""The observation check's second game: other counts and another radius, so that no layout or radius written in
as a number passes."""
STATES = 40
"""World states (random play from a few resets) each check of the observation runs on."""

@contextlib.contextmanager
def penalty_refused(name: str):
    """While inside, ``igx_lite.env.boundary_penalty`` refuses, under whatever name it was imported (its code is
    replaced, :func:`igx_lite.course.exercise_tools.code_refused`; the game's ``rewards`` calls it too)."""
    with code_refused({boundary_penalty: f"{name}: it calls igx_lite.env.boundary_penalty (or the game's rewards), "
                                         "the library's own answer to this exercise: write eq. (0.3) yourself, with numpy"}):
        yield


def reference_penalties(xy: np.ndarray) -> np.ndarray:
    """Eq. (0.3) summed over both axes, one prey position per row: (N, 2) -> (N,)."""
    return np.array([boundary_penalty(abs(x)) + boundary_penalty(abs(y)) for x, y in np.asarray(xy, float)])


def penalty_positions(second: bool = False) -> np.ndarray:
    """The positions a check of ``boundary_penalties`` runs on: the prey's positions in random play (mostly inside
    the arena), or, for the second run, a spread over both signs out to 3.0 with the corners 0.9 and 1.0 of eq. (0.3)."""
    if not second:
        game, rng, rows = TagGame(GameConfig(max_steps=60)), np.random.default_rng(0), []
        policy = random_policy(game.n_agents, rng)
        for seed in range(4):
            obs = game.reset(seed=seed)
            while not game.done:
                obs, _, _ = game.step(policy(obs))
                rows.append(game.pos[game.n_predators].copy())
        return np.array(rows)
    rng = np.random.default_rng(1)
    corners = np.array([[0.9, 0.0], [-0.9, 1.0], [1.0, -1.0], [0.95, -0.95], [2.15, 0.0], [-3.0, 3.0]])
    return np.concatenate([corners, rng.uniform(-3.0, 3.0, (60, 2))])


def check_boundary_penalties(boundary_penalties) -> bool:
    """``boundary_penalties(xy) -> (N,)``: the prey's boundary penalty per step, b(|x|) + b(|y|), for N positions."""
    name = "boundary_penalties"
    if _boundary_penalties(boundary_penalties, penalty_positions()) is NOT_WRITTEN:
        return False
    on_second(name, lambda: _boundary_penalties(boundary_penalties, penalty_positions(second=True)),
              "positions on both sides out to |x| = 3")
    return correct(name, "b(|x|) + b(|y|) matches the game's boundary penalty at every position, in random play and "
                   "out to |x| = 3", boundary_penalties)


def _boundary_penalties(boundary_penalties, positions: np.ndarray):
    """One run of the check on ``positions`` (N, 2): True, NOT_WRITTEN, or a CheckFailed."""
    name = "boundary_penalties"
    with penalty_refused(name):
        got = call(name, boundary_penalties, positions.copy())
    if got is NOT_WRITTEN:
        return NOT_WRITTEN
    got = _as_array(name, got, (len(positions),), "(N,): one penalty per position")
    expected = reference_penalties(positions)
    x, y = np.abs(positions[:, 0]), np.abs(positions[:, 1])
    one = np.vectorize(boundary_penalty)
    uncapped = np.vectorize(lambda v: 0.0 if v < 0.9 else (v - 0.9) * 10 if v < 1 else math.exp(2 * v - 2))
    hints = [
        ("only the x coordinate is penalised: eq. (0.3) is applied to each axis and the two are added",
         one(x)),
        ("the absolute value is missing: a prey at x = -1.2 is as far out as one at +1.2",
         one(np.maximum(positions[:, 0], 0)) + one(np.maximum(positions[:, 1], 0))),
        ("the cap is missing: the exponential part is min(exp(2x - 2), 10)", uncapped(x) + uncapped(y)),
        ("the larger of the two axes' penalties, not their sum", np.maximum(one(x), one(y))),
        ("the ramp between 0.9 and 1 is missing: (x - 0.9) * 10 there",
         np.where((x >= 0.9) & (x < 1), 0, one(x)) + np.where((y >= 0.9) & (y < 1), 0, one(y))),
        ("the ramp's slope: (x - 0.9) * 10, which reaches 1 at the edge and meets exp(2x - 2) there",
         np.where((x >= 0.9) & (x < 1), x - 0.9, one(x)) + np.where((y >= 0.9) & (y < 1), y - 0.9, one(y))),
    ]
    _compare(name, got, expected, lambda k: f"position {k} ({positions[k][0]:+.3f}, {positions[k][1]:+.3f})",
             hints)
    return True


# -- the observation ---------------------------------------------------------------------------------------
def reference_observation(game: TagGame, i: int, mask: str = "radius", relative: str = "others minus own",
                          mask_velocities: bool = True, radius: float | None = None) -> np.ndarray:
    """Agent ``i``'s observation built from ``game.pos`` and ``game.vel`` as notebook 00 lays it out; the options
    put in a typical mistake (for the checks' hints)."""
    P, A, E, r = game.n_predators, game.n_agents, game.n_entities, radius or game.config.view_radius

    def seen(j):
        if mask == "none" or r is None:
            return True
        centre = np.zeros(2) if mask == "origin" else game.pos[i]
        return float(np.linalg.norm(game.pos[j] - centre)) <= r

    def offset(j):
        return {"others minus own": game.pos[j] - game.pos[i], "own minus others": game.pos[i] - game.pos[j],
                "absolute": game.pos[j]}[relative]

    out = [*game.vel[i], *game.pos[i]]
    for j in [*range(A, E), *(k for k in range(A) if k != i)]:  # landmarks, then the other agents
        out += list(offset(j)) if seen(j) else [0.0, 0.0]
    for k in range(P, A):  # the other prey's velocities
        if k != i:
            out += list(game.vel[k]) if seen(k) or not mask_velocities else [0.0, 0.0]
    return np.array(out, dtype=np.float32)


def observation_states(config: GameConfig, states: int = STATES) -> list:
    """Snapshots of ``states`` world states in random play of a game of ``config``."""
    game, rng, snapshots = TagGame(config), np.random.default_rng(2), []
    policy = random_policy(game.n_agents, rng)
    seed = 0
    while len(snapshots) < states:
        obs = game.reset(seed=seed)
        while not game.done and len(snapshots) < states:
            obs, _, _ = game.step(policy(obs))
            if game.t % 3 == 0:
                snapshots.append(game.snapshot())
        seed += 1
    return snapshots


def check_observe_agent(observe_agent) -> bool:
    """``observe_agent(game, i) -> (obs_dims[i],)``: agent i's masked observation from game.pos and game.vel."""
    name = "observe_agent"
    if _observe_agent(observe_agent, GameConfig()) is NOT_WRITTEN:
        return False
    on_second(name, lambda: _observe_agent(observe_agent, SECOND_GAME), f"{SECOND_GAME.n_predators} predators, "
              f"{SECOND_GAME.n_landmarks} landmarks, view radius {SECOND_GAME.view_radius}")
    return correct(name, f"every agent's observation matches the game's at {STATES} states, on the defaults and a "
                   "second game", observe_agent)


def _observe_agent(observe_agent, config: GameConfig):
    """One run of the check on a game of ``config``: True, NOT_WRITTEN, or a CheckFailed."""
    name = "observe_agent"
    game, wrong = TagGame(config), None
    for snapshot in observation_states(config):
        game.restore(snapshot)
        mine = copy.deepcopy(game)  # the student's copy, at this state, with the library's answers refused
        for method in ("observe", "observation", "visibility", "_full_observation", "joint_view"):
            blocked(mine, method, name)
        for i in range(game.n_agents):
            got = call(name, observe_agent, mine, i)
            if got is NOT_WRITTEN:
                return NOT_WRITTEN
            got = _as_array(name, got, (game.obs_dims[i],), f"(obs_dims[{i}],): agent {i}'s observation, "
                            f"unpadded ({game.obs_dims[i]} entries)")
            expected = game.observation(i)
            if not _close(got, expected) and wrong is None:
                wrong = (game.snapshot(), i, got, expected)
    if wrong is None:
        return True
    snapshot, i, got, expected = wrong
    game.restore(snapshot)
    labels = _labels(game, i)
    k = int(np.argmax(np.abs(got.astype(float) - expected)))
    message = (f"{name}: wrong value for agent {i} ({game.agent_names[i]}) at step {game.t}: entry {k} "
               f"({labels[k]}) is {got[k]:.6g}, expected {expected[k]:.6g}")
    hints = [
        ("nothing is masked: an entity farther than game.config.view_radius from agent i reads 0 "
         "(its relative position, and a prey's velocity)", dict(mask="none")),
        ("the distance that decides what is seen is from agent i, not from the origin", dict(mask="origin")),
        ("the positions are absolute: an observation holds the other entities' positions relative to agent i "
         "(theirs minus its own)", dict(relative="absolute")),
        ("the relative positions have the wrong sign: theirs minus agent i's own", dict(relative="own minus others")),
        ("a prey's velocity is left in when the prey is out of view: it reads 0 too", dict(mask_velocities=False)),
        ("the radius 0.5 is written in: read it from game.config.view_radius", dict(radius=0.5)),
    ]
    for cause, options in hints:
        if _close(got, reference_observation(game, i, **options)):
            message += f".\n  Likely cause: {cause}"
            break
    raise CheckFailed(message)


def _labels(game: TagGame, i: int) -> list[str]:
    names, P, A, E = game.scene().names, game.n_predators, game.n_agents, game.n_entities
    labels = ["own vx", "own vy", "own x", "own y"]
    for j in [*range(A, E), *(k for k in range(A) if k != i)]:
        labels += [f"{names[j]} dx", f"{names[j]} dy"]
    labels += [f"{names[k]} v{a}" for k in range(P, A) if k != i for a in "xy"]
    return labels


# -- shared --------------------------------------------------------------------------------------------------
def _as_array(name: str, got, shape: tuple, what: str) -> np.ndarray:
    """``got`` as a float array of ``shape``, or a CheckFailed saying what was expected."""
    try:
        array = np.asarray(got, dtype=float)
    except (TypeError, ValueError):
        raise CheckFailed(f"{name}: wrong type: expected an array of shape {shape} ({what}), got "
                          f"{type(got).__name__}") from None
    if array.shape != tuple(shape):
        raise CheckFailed(f"{name}: wrong shape: expected {tuple(shape)} ({what}), got {array.shape}")
    if not np.isfinite(array).all():
        raise CheckFailed(f"{name}: wrong value: it holds NaN or infinite entries")
    return array


def _close(got: np.ndarray, expected: np.ndarray) -> bool:
    got, expected = np.asarray(got, float), np.asarray(expected, float)
    return got.shape == expected.shape and bool(
        np.abs(got - expected).max(initial=0.0) <= ATOL + RTOL * np.abs(expected).max(initial=0.0))


def _compare(name: str, got: np.ndarray, expected: np.ndarray, where, hints) -> None:
    if _close(got, expected):
        return
    k = int(np.argmax(np.abs(got - expected)))
    message = f"{name}: wrong value at {where(k)}: got {got[k]:.6g}, expected {expected[k]:.6g}"
    for cause, alternative in hints:
        if _close(got, alternative):
            message += f".\n  Likely cause: {cause}"
            break
    raise CheckFailed(message)
