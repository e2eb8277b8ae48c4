"""How close one learning step runs to this machine's floor (``python -m igx_lite bench floor``).

In the per-step regime one gradient step per environment step is nearly all the time (README,
Performance), and nearly all of a gradient step's arithmetic is matrix multiplies. So the floor is:
the time those very multiplies take alone, one after another, at the speed this machine runs them.

1. One learning step (MADDPG's update, and for ``icm`` the curiosity module's step before it) runs
   under ``torch.profiler`` with ``record_shapes``: every matrix multiply of the forward and the
   backward passes, with its operator and input shapes, and under ``torch.utils.flop_counter`` for its
   floating-point operations.
2. Each distinct multiply is timed alone on random inputs of the same shapes (best of several
   repeats); their sum, weighted by how often the step runs each, is the floor.
3. The learning step itself is timed the same way, and the ratio step / floor says how much of the
   step is something else: elementwise work, memory traffic, allocation, Python.

The floor is this machine's and this torch's: the ratio, not the milliseconds, carries to another machine.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import Counter

import torch

MATMULS = ("aten::bmm", "aten::baddbmm", "aten::mm", "aten::addmm")
"""The profiler's names of the matrix multiplies a learning step runs."""


def learning_step(method: str = "maddpg", seed: int = 0, threads: int = 1):
    """A function that runs one learning step of the per-step regime on a batch of real transitions
    (the buffer filled by the policies' own play up to the warm-up), and the trainer it belongs to."""
    from igx_lite.maddpg import PRESETS
    from igx_lite.train import Trainer, TrainConfig

    config = TrainConfig(method=method, episodes=1_000, seed=seed, maddpg=PRESETS["per-step"], threads=threads)
    trainer = Trainer(config)
    while len(trainer.buffer) < config.maddpg.warmup:
        trainer.run_episode()
        trainer.episode += 1
    batch = trainer.buffer.sample(config.maddpg.batch_size, trainer.sample_rng)

    def step():
        obs, actions, rewards, next_obs = batch
        if trainer.curiosity is not None:
            intrinsic, _ = trainer.curiosity.step(obs, actions, next_obs)
            rewards = rewards + intrinsic
        trainer.learner.update(obs, actions, rewards, next_obs)
        trainer.learner.update_targets()

    return step, trainer


def best_seconds(run, repeats: int = 7, inner: int = 20) -> float:
    """The best, over ``repeats``, of the mean time of ``inner`` calls of ``run`` (after one warm-up call)."""
    run()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            run()
        best = min(best, (time.perf_counter() - start) / inner)
    return best


@contextlib.contextmanager
def _quiet_stderr():
    """The profiler's C++ side prints a line to file descriptor 2 at every start and stop: silence it."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def matmuls_of(step, calls: int = 3) -> Counter:
    """(operator, input shapes) -> how many times one call of ``step`` runs it."""
    from torch.profiler import ProfilerActivity, profile

    with _quiet_stderr(), profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
        for _ in range(calls):
            step()
    counts = Counter()
    for event in prof.events():
        if event.name in MATMULS:
            counts[(event.name, tuple(tuple(s) for s in event.input_shapes))] += 1
    return Counter({key: n / calls for key, n in counts.items()})


def _op(name: str, shapes: tuple):
    """The multiply ``name`` on random contiguous inputs of ``shapes`` (its tensor arguments)."""
    generator = torch.Generator().manual_seed(0)
    tensors = [torch.randn(s, generator=generator) for s in shapes if len(s)]
    function = {"aten::bmm": torch.bmm, "aten::baddbmm": torch.baddbmm, "aten::mm": torch.mm,
                "aten::addmm": torch.addmm}[name]
    return lambda: function(*tensors[:3])


def flops_of(step) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        step()
    return int(counter.get_total_flops())


def bench_floor(methods=("maddpg", "icm"), seed: int = 0, threads: int = 1) -> dict:
    """Per method: the learning step's FLOPs, its multiplies' floor, the step's own time, and their ratio."""
    torch.set_num_threads(threads)
    results = {}
    for method in methods:
        step, trainer = learning_step(method, seed, threads)
        ops = matmuls_of(step)
        floor = sum(n * best_seconds(_op(name, shapes)) for (name, shapes), n in ops.items())
        seconds = best_seconds(step, repeats=5, inner=10)
        flops = flops_of(step)
        results[method] = {"flops": flops, "matmuls": int(sum(ops.values())), "distinct_shapes": len(ops),
                           "floor_ms": 1e3 * floor, "step_ms": 1e3 * seconds, "ratio": seconds / floor,
                           "gflops_at_floor": flops / floor / 1e9,
                           "batch": trainer.config.maddpg.batch_size, "agents": trainer.game.n_agents}
    return {"threads": threads, "torch": torch.__version__, "methods": results}


def format_floor(record: dict) -> str:
    from igx_lite.files import machine

    lines = [f"one learning step of the per-step regime, batch {next(iter(record['methods'].values()))['batch']}, "
             f"torch {record['torch']}, {record['threads']} thread(s), {machine()}",
             f"  {'method':8s} {'GFLOP':>6s} {'matmuls':>8s} {'floor ms':>9s} {'step ms':>8s} {'step / floor':>12s} "
             f"{'GFLOP/s at the floor':>21s}"]
    for method, r in record["methods"].items():
        lines.append(f"  {method:8s} {r['flops'] / 1e9:6.3f} {r['matmuls']:8d} {r['floor_ms']:9.2f} {r['step_ms']:8.2f} "
                     f"{r['ratio']:11.2f}x {r['gflops_at_floor']:21.1f}")
    lines.append("  floor: the step's own matrix multiplies (forward and backward), each timed alone on its shapes")
    return "\n".join(lines)

