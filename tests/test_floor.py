"""bench floor: the learning step's own matrix multiplies, found, counted and timed."""

import math

import torch

from igx_lite.floor import _op, bench_floor, best_seconds, flops_of, learning_step, matmuls_of


def matmul_flops(name, shapes):
    """2 * batch * n * k * m for the multiply's (batch, n, k) @ (batch, k, m) (or 2-d) operands."""
    a, b = (shapes[1], shapes[2]) if name in ("aten::baddbmm", "aten::addmm") else (shapes[0], shapes[1])
    return 2 * math.prod(a) * b[-1]


def test_one_multiply_is_found_counted_and_timed():
    x, w = torch.randn(4, 256, 32), torch.randn(4, 32, 16)
    step = lambda: torch.bmm(x, w)  # noqa: E731
    ops = matmuls_of(step)
    assert ops == {("aten::bmm", ((4, 256, 32), (4, 32, 16))): 1}
    assert flops_of(step) == 2 * 4 * 256 * 32 * 16
    assert _op("aten::bmm", ((4, 256, 32), (4, 32, 16)))().shape == (4, 256, 16)
    assert best_seconds(step, repeats=2, inner=3) > 0


def test_the_floor_covers_every_multiply_of_a_learning_step():
    """The profiler's multiplies of one MADDPG + ICM step account for every FLOP the counter sees: the floor
    leaves none out; and the step takes longer than its multiplies alone."""
    step, trainer = learning_step("icm")
    ops = matmuls_of(step, calls=1)
    assert sum(n * matmul_flops(name, shapes) for (name, shapes), n in ops.items()) == flops_of(step)
    record = bench_floor(methods=("maddpg",))
    r = record["methods"]["maddpg"]
    assert 0.55e9 < r["flops"] < 0.65e9  # about 0.59 GFLOP for 4 agents at batch 1,024, as counted by hand before
    assert r["floor_ms"] > 0 and r["ratio"] > 1
