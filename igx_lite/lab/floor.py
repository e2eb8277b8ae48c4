"""How close one learning step runs to this machine's floor (``python -m igx_lite bench floor``).

In the per-step regime the learning work of every environment step is nearly all the time (README,
Performance), and nearly all of its arithmetic is matrix multiplies. So the floor is: the time those
very multiplies take alone, one after another, at the speed this machine runs them.

1. The learning step is what training runs at each environment step of the per-step regime,
   :meth:`igx_lite.train.Trainer.learn_if_due` (its gradient_step): draw a batch, the curiosity module's step (``icm``),
   MADDPG's update, and at every 10th step the soft update of the targets. It runs under
   ``torch.profiler`` with ``record_shapes``: every matrix multiply of the forward and the backward
   passes, with its operator, input shapes and input strides (a backward pass multiplies transposed
   views); and under ``torch.utils.flop_counter`` for its floating-point operations.
2. Each distinct multiply is timed alone on random inputs of the same shapes and strides (best of
   several repeats); their sum, weighted by how often the step runs each, is the floor.
3. The step itself is timed the same way. The two are timed in alternating rounds, so that a spell in
   which the machine runs slower (a shared machine has them) slows both alike; each round gives a ratio
   step / floor, and the median and quartiles of the rounds' ratios are the result.
4. Where the rest goes: one more profile of the step splits its time into the multiplies and every
   other operator. Most other operators stream a 1 MiB activation (4 agents x 1,024 transitions x 64
   units of float32) through memory, so this machine's copy bandwidth on 1 MiB tensors that are no longer
   in cache (64 of them copied in turn) is measured beside it.

The floor is this machine's and this torch's: the ratio, not the milliseconds, carries to another machine,
and even the ratio depends on how fast the machine multiplies against how fast it moves memory.
"""

from __future__ import annotations

import contextlib
import os
import statistics
import sys
import time
from collections import Counter

import torch
from tqdm.auto import tqdm

MATMULS = {"aten::bmm": torch.bmm, "aten::baddbmm": torch.baddbmm, "aten::mm": torch.mm, "aten::addmm": torch.addmm}
"""The profiler's names of the matrix multiplies a learning step runs, and the functions that run them."""

TARGET_EVERY_CALLS = 10
"""Calls of the step that cover one full cycle of the per-step regime (targets every 10th step)."""


def learning_step(method: str = "maddpg", seed: int = 0, threads: int = 1):
    """A function that runs the learning work of one environment step of the per-step regime, on the
    buffer filled by the policies' own play up to the warm-up, and the trainer it belongs to."""
    from igx_lite.maddpg import PRESETS
    from igx_lite.train import Trainer
    from igx_lite.train_config import TrainConfig

    config = TrainConfig(method=method, episodes=1_000, seed=seed, maddpg=PRESETS["per-step"], threads=threads)
    trainer = Trainer(config)
    while len(trainer.buffer) < config.maddpg.warmup:
        trainer.run_episode()
        trainer.episode += 1

    def step():
        trainer.env_steps += 1  # as if the game had stepped: a gradient step is due at every step
        trainer.learn_if_due()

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


def _shapes(values) -> tuple:
    return tuple(tuple(v) for v in values)


def _profile(step, calls: int, record_shapes: bool = False):
    """``calls`` calls of ``step`` under ``torch.profiler`` (CPU operators), quietly."""
    from torch.profiler import ProfilerActivity, profile

    with _quiet_stderr(), profile(activities=[ProfilerActivity.CPU], record_shapes=record_shapes) as prof:
        for _ in range(calls):
            step()
    return prof


def matmuls_of(step, calls: int = TARGET_EVERY_CALLS) -> Counter:
    """(operator, input shapes, input strides) -> how many times one call of ``step`` runs it."""
    prof = _profile(step, calls, record_shapes=True)
    counts = Counter()
    for event in prof.events():
        if event.name in MATMULS:
            counts[(event.name, _shapes(event.input_shapes), _shapes(event.structured_input_strides))] += 1
    return Counter({key: n / calls for key, n in counts.items()})


def _tensor(shape: tuple, stride: tuple, generator: torch.Generator) -> torch.Tensor:
    """A random tensor of ``shape`` laid out with ``stride`` (a transposed view, a stride-0 broadcast)."""
    extent = 1 + sum((size - 1) * step for size, step in zip(shape, stride))
    return torch.randn(extent, generator=generator).as_strided(shape, stride)


def _op(name: str, shapes: tuple, strides: tuple):
    """The multiply ``name`` on random inputs of ``shapes`` (its tensor arguments), laid out with ``strides``."""
    generator = torch.Generator().manual_seed(0)
    tensors = [_tensor(tuple(s), tuple(st), generator) for s, st in zip(shapes, strides) if len(s)]
    function = MATMULS[name]
    return lambda: function(*tensors[:3])


def flops_of(step) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    counter = FlopCounterMode(display=False)
    with counter:
        step()
    return int(counter.get_total_flops())


def where_time_goes(step, calls: int = 2 * TARGET_EVERY_CALLS, top: int = 4) -> dict:
    """The profiled step's own time split: the share of its multiplies, and the ``top`` other operators'
    shares (self time, as fractions of all operators' self time)."""
    prof = _profile(step, calls)
    self_times = Counter()
    for event in prof.key_averages():
        if event.key.startswith("aten::"):
            self_times[event.key] += event.self_cpu_time_total
    total = sum(self_times.values())
    matmul = sum(t for name, t in self_times.items() if name in MATMULS)
    others = [(name.removeprefix("aten::"), t / total) for name, t in self_times.most_common() if name not in MATMULS]
    return {"matmul_share": matmul / total, "others": others[:top]}


def copy_bandwidth(megabytes: float = 1.0, buffers: int = 64) -> float:
    """GB/s of ``copy_`` from ``buffers`` distinct tensors of ``megabytes`` MiB each, in turn (read and write
    counted), best of 5: the speed of a pass over an activation that is no longer in cache."""
    n = int(megabytes * 2**20 / 4)
    sources, target = [torch.randn(n) for _ in range(buffers)], torch.empty(n)
    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        for source in sources:
            target.copy_(source)
        best = min(best, time.perf_counter() - start)
    return 2 * megabytes * 2**20 * buffers / best / 1e9


def bench_floor(methods=("maddpg", "icm"), seed: int = 0, threads: int = 1, rounds: int = 15,
                progress: bool = True) -> dict:
    """Per method: the learning step's FLOPs, its multiplies' floor, the step's own time, their ratio (median
    and quartiles over ``rounds`` alternating rounds), and where the step's time goes."""
    if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 2:
        raise ValueError(f"rounds = {rounds!r}: expected an integer >= 2 (the quartiles need two rounds)")
    torch.set_num_threads(threads)
    results = {}
    for method in methods:
        step, trainer = learning_step(method, seed, threads)
        ops = matmuls_of(step)
        multiplies = [(_op(name, shapes, strides), n) for (name, shapes, strides), n in ops.items()]
        floors, steps = [], []
        for _ in tqdm(range(rounds), desc=f"floor {method}", unit="round", disable=not progress, leave=False):
            floors.append(sum(n * best_seconds(run, repeats=3, inner=10) for run, n in multiplies))
            steps.append(best_seconds(step, repeats=3, inner=TARGET_EVERY_CALLS))
        ratios = [s / f for s, f in zip(steps, floors)]
        low, _, high = statistics.quantiles(ratios, n=4, method="inclusive")
        flops = flops_of(step)
        floor, seconds = statistics.median(floors), statistics.median(steps)
        results[method] = {"flops": flops, "matmuls": int(round(sum(ops.values()))), "distinct_shapes": len(ops),
                           "floor_ms": 1e3 * floor, "step_ms": 1e3 * seconds,
                           "ratio": statistics.median(ratios), "ratio_quartiles": [low, high], "rounds": rounds,
                           "gflops_at_floor": flops / floor / 1e9, "where": where_time_goes(step),
                           "batch": trainer.config.maddpg.batch_size, "agents": trainer.game.n_agents}
    return {"threads": threads, "torch": torch.__version__, "copy_gb_per_s": copy_bandwidth(), "methods": results}


def format_floor(record: dict) -> str:
    from igx_lite.lab.provenance import machine

    first = next(iter(record["methods"].values()))
    lines = [f"the learning work of one step of the per-step regime (a batch of {first['batch']} drawn, the "
             f"update, targets every {TARGET_EVERY_CALLS}th step), torch {record['torch']}, "
             f"{record['threads']} thread(s), {machine()}",
             f"  {first['rounds']} alternating rounds: step / floor is the median of the rounds' ratios, with their "
             "quartiles; floor and step, the medians of their own times",
             f"  {'method':8s} {'GFLOP':>6s} {'matmuls':>8s} {'floor ms':>9s} {'step ms':>8s} {'step / floor':>12s} "
             f"{'(quartiles)':>13s} {'GFLOP/s at the floor':>21s}"]
    for method, r in record["methods"].items():
        low, high = r["ratio_quartiles"]
        lines.append(f"  {method:8s} {r['flops'] / 1e9:6.3f} {r['matmuls']:8d} {r['floor_ms']:9.2f} {r['step_ms']:8.2f} "
                     f"{r['ratio']:11.2f}x {f'{low:.2f}-{high:.2f}':>13s} {r['gflops_at_floor']:21.1f}")
    lines.append("  floor: the step's own matrix multiplies (forward and backward), each timed alone on its shapes and strides")
    for method, r in record["methods"].items():
        where = r["where"]
        others = ", ".join(f"{name} {share:.0%}" for name, share in where["others"])
        lines.append(f"  {method}, profiled: multiplies {where['matmul_share']:.0%} of the step's operator time; "
                     f"then {others}")
    lines.append(f"  this machine copies 64 distinct 1 MiB tensors in turn at {record['copy_gb_per_s']:.1f} GB/s "
                 f"(read and write): {2 * 2**20 / record['copy_gb_per_s'] / 1e6:.2f} ms per pass over one activation")
    return "\n".join(lines)
