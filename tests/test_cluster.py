"""Sweeps on a Ray cluster (igx_lite.cluster): a real local cluster, started here, no mock.

The runs of a cluster share no files with the driver: they travel as data and are written on the
driver. What must hold: the same files as the process pool writes, bit for bit (but the wall times and
the provenance), also when a worker is killed mid-run (Ray runs it again) and when the driver itself is
killed mid-sweep (the next call goes on where it stopped).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from conftest import kill_run, metrics_without_time, small_run

from igx_lite.cluster import pack, train_elsewhere, unpack
from igx_lite.experiment4 import PREY_MODEL, reproduce_exp4
from igx_lite.runner import RunSpec
from igx_lite.runs import train_run
from igx_lite.viewer import free_port

RAY = Path(sys.executable).with_name("ray")
SWEEP_LIMIT = 300
"""Seconds a smoke sweep of experiment 4 (10 runs) may take on the cluster: about 20 s on 2 idle cores."""


def run_folders(root: Path) -> list[Path]:
    return sorted(p.parent for p in root.glob("exp4/*/seed_*/summary.json"))


def assert_same_runs(a: Path, b: Path) -> None:
    """Every run of sweep ``a`` equals sweep ``b``'s: metrics but wall time, model bytes, summary but time and provenance."""
    runs_a, runs_b = run_folders(a), run_folders(b)
    assert [p.relative_to(a) for p in runs_a] == [p.relative_to(b) for p in runs_b] and len(runs_a) == 10
    for x, y in zip(runs_a, runs_b):
        files = [sorted(f.name for f in p.iterdir() if not f.name.startswith(".")) for p in (x, y)]  # but the lock
        assert files[0] == files[1] == ["metrics.csv", "model.pt", "summary.json"]
        assert metrics_without_time(x / "metrics.csv") == metrics_without_time(y / "metrics.csv"), x
        assert (x / "model.pt").read_bytes() == (y / "model.pt").read_bytes(), x
        sx, sy = (json.loads((p / "summary.json").read_text()) for p in (x, y))
        for s in (sx, sy):
            del s["train_seconds"], s["provenance"]
        assert sx == sy, x
    ra, rb = (json.loads((p / "exp4" / "results.json").read_text()) for p in (a, b))
    assert ra["analysis"] == rb["analysis"]


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    """Experiment 4's smoke sweep on the local process pool: what the cluster must reproduce."""
    out = tmp_path_factory.mktemp("pool")
    reproduce_exp4(out=out, seeds=2, workers=2, smoke=True, progress=False)
    return out


@pytest.fixture(scope="module")
def cluster():
    """A Ray head with 2 CPUs on this machine (``ray start --head --block``), stopped after the module."""
    port = free_port()
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths have a length limit
    head = subprocess.Popen([str(RAY), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
                             f"--temp-dir={temp}", "--include-dashboard=false", "--disable-usage-stats"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while subprocess.run([str(RAY), "status", f"--address={address}"], capture_output=True).returncode:
            assert head.poll() is None and time.monotonic() < deadline, "the Ray head did not start"
            time.sleep(1)
        yield address
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # the head and every process it started
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)  # the cluster's logs and sockets


def sweep(address: str, out: Path) -> subprocess.Popen:
    """``reproduce exp4 --smoke`` on the cluster, as a user types it, in the background."""
    return subprocess.Popen([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--executor", "ray",
                             "--address", address, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finish(process: subprocess.Popen) -> str:
    output, _ = process.communicate(timeout=SWEEP_LIMIT)
    assert process.returncode == 0, output
    return output


def running_tasks() -> list[int]:
    """Ray worker processes running a task now (Ray titles them ``ray::_call``, the kit's one task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(b"ray::_call"):
                pids.append(int(entry.name))
        except OSError:
            pass
    return pids


def test_a_sweep_on_a_ray_cluster_writes_the_process_pools_files_bit_for_bit(cluster, pool_sweep, tmp_path):
    output = finish(sweep(cluster, tmp_path))
    assert "10 to train" in output and "primary:" in output
    assert_same_runs(pool_sweep, tmp_path)
    summary = json.loads((run_folders(tmp_path)[0] / "summary.json").read_text())
    assert summary["provenance"]["machine"]["host"] == os.uname().nodename  # the machine that ran it
    assert "+dirty" in summary["provenance"]["commit"] or len(summary["provenance"]["commit"]) == 40
    assert not list(tmp_path.glob("exp4/*/seed_*/checkpoint.pt")) and not list(tmp_path.glob("exp4/*/seed_*/.*.tmp"))


def test_a_worker_killed_mid_run_and_a_driver_killed_mid_sweep_leave_the_same_results(cluster, pool_sweep, tmp_path):
    process = sweep(cluster, tmp_path)
    killed, deadline = None, time.monotonic() + SWEEP_LIMIT
    while killed is None and process.poll() is None and time.monotonic() < deadline:
        tasks = running_tasks()
        if tasks:
            killed = tasks[0]
            os.kill(killed, signal.SIGKILL)  # a worker dies mid-run: Ray runs the run again
        time.sleep(0.005)
    assert killed is not None, "no run was seen running on the cluster"
    while len(run_folders(tmp_path)) < 3 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    process.kill()  # the driver dies mid-sweep
    process.wait()
    done = len(run_folders(tmp_path))
    assert 0 < done < 10, f"the driver was to be killed mid-sweep ({done} of 10 runs finished)"
    output = finish(sweep(cluster, tmp_path))  # the same command again goes on where it stopped
    assert f"{10 - done} to train" in output
    assert_same_runs(pool_sweep, tmp_path)


def test_a_run_shipped_with_its_checkpoint_and_inputs_resumes_exactly_away_from_the_repository(tmp_path, monkeypatch):
    """No Ray here: what travels. The frozen prey's model is read from the shipped copy (the repository is
    hidden), and a checkpoint the driver holds is resumed on the worker to the uninterrupted numbers."""
    import igx_lite.train_config

    config = small_run("maddpg", seed=5, prey="frozen", prey_model=PREY_MODEL)
    train_run(config, tmp_path / "whole", progress=False)
    kill_run(config, tmp_path / "killed", monkeypatch, die_at=2)  # after the checkpoint at episode 2
    assert (tmp_path / "killed" / "checkpoint.pt").exists()
    spec = RunSpec(config, tmp_path / "killed")
    job = pack(spec)
    assert set(job["folder"]) == {"checkpoint.pt", "metrics.csv"} and set(job["inputs"]) == {PREY_MODEL}
    monkeypatch.setattr(igx_lite.train_config, "ROOT", tmp_path / "no_repository")
    result = train_elsewhere(job)
    assert set(result["files"]) == {"metrics.csv", "model.pt", "summary.json"}
    unpack(spec, result)
    assert not (tmp_path / "killed" / "checkpoint.pt").exists()
    summaries = [json.loads((tmp_path / d / "summary.json").read_text()) for d in ("whole", "killed")]
    assert summaries[1]["resumed_at_episode"] == 2 and summaries[0]["test"] == summaries[1]["test"]
    assert metrics_without_time(tmp_path / "killed" / "metrics.csv") == metrics_without_time(tmp_path / "whole" / "metrics.csv")
    assert (tmp_path / "killed" / "model.pt").read_bytes() == (tmp_path / "whole" / "model.pt").read_bytes()


@pytest.mark.parametrize("options, message", [
    (["--address", "auto"], "--address names a Ray cluster: it needs --executor ray"),
    (["--executor", "ray", "--address", f"127.0.0.1:{free_port()}"], "no Ray cluster at --address 127.0.0.1:"),
    (["--executor", "dask"], "invalid choice: 'dask'"),
])
def test_a_cluster_that_is_not_there_is_one_clear_error(options, message, tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--out", str(tmp_path), *options],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr
