"""bench sweep: seed-runs per core-hour of the single-run trainer and of seed batches, and the gradient steps'
share of each (tiny runs: the figures themselves are measured by the command, not here)."""

import pytest

from igx_lite.experiments.exp4 import ARMS, arm_config
from igx_lite.experiments.sweeps import smoke_config
from igx_lite.lab.bench import bench_sweep, format_sweep_result, time_calls


def test_time_calls_counts_one_objects_calls_and_returns_what_they_return():
    class Clock:
        def tick(self, x):
            return x + 1

    timed, other = Clock(), Clock()
    spent = time_calls(timed, "tick")
    assert timed.tick(1) == 2 and spent[0] > 0
    assert "tick" not in vars(other)  # the class is untouched


def test_bench_sweep_times_every_engine_and_its_gradient_steps():
    config = smoke_config(arm_config(ARMS[0], 0))  # experiment 4's MADDPG arm, a few short episodes
    record = bench_sweep(config, batch_sizes=(1, 2), progress=False)
    rows = record["engines"]
    assert [(r["engine"], r["seeds"]) for r in rows] == [("single-run trainer", 1), ("batch of 1", 1), ("batch of 2", 2)]
    assert len({r["updates_per_run"] for r in rows}) == 1 and rows[0]["updates_per_run"] > 0  # the same runs
    for r in rows:
        assert 0 < r["learn_seconds_per_run"] < r["seconds_per_run"]
        assert r["runs_per_core_hour"] == pytest.approx(3600 / r["seconds_per_run"])
        assert r["floor_seconds"] == pytest.approx(r["updates_per_run"] * record["floor_ms_per_update"] / 1e3)
    text = format_sweep_result(record, name="experiment 4's MADDPG arm")
    assert text.count("\n") == 6 and "batch of 2" in text
    fastest = min(rows, key=lambda r: r["seconds_per_run"])
    assert f"{3600 / fastest['learn_seconds_per_run']:.0f} seed-runs per core-hour" in text


def test_bench_sweep_refuses_a_batch_of_no_seeds():
    with pytest.raises(ValueError, match="batch_sizes"):
        bench_sweep(smoke_config(arm_config(ARMS[0], 0)), batch_sizes=(0,), progress=False)
