"""bench floor: the learning step's own matrix multiplies, found, counted and timed."""

import math

import pytest
import torch

from igx_lite.lab.floor import (_op, _tensor, bench_floor, best_seconds, flops_of, format_floor, learning_step,
                                matmuls_of)


def matmul_flops(name, shapes):
    """2 * batch * n * k * m for the multiply's (batch, n, k) @ (batch, k, m) (or 2-d) operands."""
    a, b = (shapes[1], shapes[2]) if name in ("aten::baddbmm", "aten::addmm") else (shapes[0], shapes[1])
    return 2 * math.prod(a) * b[-1]


def test_one_multiply_is_found_counted_and_timed_with_its_own_strides():
    x, w = torch.randn(4, 256, 32), torch.randn(4, 16, 32).transpose(1, 2)  # w: a transposed view
    step = lambda: torch.bmm(x, w)  # noqa: E731
    ops = matmuls_of(step, calls=3)
    assert ops == {("aten::bmm", ((4, 256, 32), (4, 32, 16)), ((256 * 32, 32, 1), (16 * 32, 1, 32))): 1}
    assert flops_of(step) == 2 * 4 * 256 * 32 * 16
    (name, shapes, strides), = ops
    assert _op(name, shapes, strides)().shape == (4, 256, 16)
    # the timed multiply reads inputs laid out as the step's: the transposed view, and a stride-0 broadcast
    assert best_seconds(_op(name, shapes, strides), repeats=2, inner=3) > 0
    broadcast = matmuls_of(lambda: torch.bmm(torch.randn(1, 8, 3).expand(4, -1, -1), torch.randn(4, 3, 2)), calls=1)
    (_, shapes, strides), = broadcast
    assert strides[0] == (0, 3, 1)
    generator = torch.Generator().manual_seed(0)
    for shape, stride in [*zip(shapes, strides), ((4, 32, 16), (16 * 32, 1, 32))]:
        assert _tensor(shape, stride, generator).stride() == stride  # laid out as in the step


def test_the_floor_covers_every_multiply_of_a_learning_step():
    """The profiler's multiplies of one MADDPG + ICM step account for every FLOP the counter sees: the floor
    leaves none out; and the step takes longer than its multiplies alone."""
    step, trainer = learning_step("icm")
    updates = trainer.updates
    ops = matmuls_of(step, calls=1)
    assert trainer.updates == updates + 1  # one call of the step is one gradient step, as in training
    assert sum(n * matmul_flops(name, shapes) for (name, shapes, _), n in ops.items()) == flops_of(step)
    record = bench_floor(methods=("maddpg",), rounds=2, progress=False)
    r = record["methods"]["maddpg"]
    assert 0.55e9 < r["flops"] < 0.65e9  # about 0.59 GFLOP for 4 agents at batch 1,024, as counted by hand before
    assert r["floor_ms"] > 0 and r["ratio"] > 1
    low, high = r["ratio_quartiles"]
    assert low <= r["ratio"] <= high
    assert 0.2 < r["where"]["matmul_share"] < 1 and record["copy_gb_per_s"] > 0
    text = format_floor(record)
    assert "maddpg" in text and f"{r['ratio']:.2f}x" in text


def test_the_step_soft_updates_the_targets_every_tenth_call_as_training_does():
    step, trainer = learning_step("maddpg")
    target = next(trainer.learner.target_critics.parameters())
    changes = []
    for _ in range(20):
        before = target.detach().clone()
        step()
        changes.append(not torch.equal(before, target))
    assert changes.count(True) == 2


@pytest.mark.parametrize("rounds", [1, 0, 2.5, True])
def test_rounds_must_be_two_or_more(rounds):
    with pytest.raises(ValueError, match="rounds"):
        bench_floor(methods=("maddpg",), rounds=rounds, progress=False)
