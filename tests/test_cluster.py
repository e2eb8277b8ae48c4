"""Sweeps on a Ray cluster (igx_lite.lab.cluster): a real local cluster, started here, no mock.

The runs of a cluster share no files with the driver: they travel as data and are written on the
driver. What must hold: the same files as the process pool writes, bit for bit (but the wall times and
the provenance), also when a worker is killed mid-run (the run is sent again) and when the driver itself
is killed mid-sweep (the next call goes on where it stopped); and a run's checkpoints come back as it
trains, so that either death loses only the time since the latest one.
"""

import dataclasses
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

from igx_lite.experiments.exp4 import PREY_MODEL, reproduce_exp4
from igx_lite.lab.cluster import pack, pack_batch, train_elsewhere, unpack
from igx_lite.lab.recheck import compare_runs, reproduced
from igx_lite.lab.run_folder import train_run
from igx_lite.lab.sweep import RunSpec
from igx_lite.viz.viewer import free_port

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


@dataclasses.dataclass
class Cluster:
    """A running cluster: its head's address, the environment of a driver on the head (its home holds the
    token), and each node's Ray folder (logs, sockets)."""

    address: str
    env: dict
    temps: list


def start_node(args: list[str], env: dict, temp: str) -> subprocess.Popen:
    """``ray start ... --block`` with its own Ray folder, its output kept there to show if it fails."""
    log = open(Path(temp) / "start.log", "w")
    return subprocess.Popen([str(RAY), "start", "--block", f"--temp-dir={temp}", "--num-cpus=1", "--disable-usage-stats",
                             *args], stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)


def last_lines(temp: str, n: int = 15) -> str:
    return "\n".join((Path(temp) / "start.log").read_text(errors="replace").splitlines()[-n:])


def alive_nodes(address: str, env: dict) -> int:
    done = subprocess.run([str(RAY), "status", f"--address={address}"], capture_output=True, text=True, env=env)
    if done.returncode:
        return 0
    active = done.stdout.split("Active:", 1)[-1].split("Pending:", 1)[0]
    return active.count("node_")


def machine_env(home: Path, **extra: str) -> dict:
    """This process's environment as on another machine: a new, empty home, and no token but ``extra``'s."""
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH_TOKEN")}
    return {**env, "HOME": str(home), **extra}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The README's cluster steps on this machine, with nothing taken from this machine's home: a head and one
    more node of 1 CPU each, each a "machine" of its own (its own home and Ray folder).

    1. The head makes the cluster's token: ``ray get-auth-token --generate`` writes ``~/.ray/auth_token`` in
       the head's (new, empty) home.
    2. The token is copied to the other node, into a file that ``RAY_AUTH_TOKEN_PATH`` names there.
    3. ``ray start --head``, then ``ray start --address HEAD``.
    4. Drivers run on the head, with the head's home (:func:`sweep`, :func:`drive`).
    5. Both nodes are stopped after the module, and their homes, tokens and Ray folders removed.
    """
    root = tmp_path_factory.mktemp("machines")
    head_env = machine_env(root / "head")
    node_env = machine_env(root / "node", RAY_AUTH_TOKEN_PATH=str(root / "node" / "cluster_token"))
    subprocess.run([str(RAY), "get-auth-token", "--generate"], env=head_env, check=True, capture_output=True)
    shutil.copy(root / "head" / ".ray" / "auth_token", root / "node" / "cluster_token")
    port = free_port()
    address = f"127.0.0.1:{port}"
    temps = [tempfile.mkdtemp(prefix="ray", dir="/tmp") for _ in range(2)]  # short: Ray's socket paths have a limit
    nodes = [start_node(["--head", f"--port={port}", "--include-dashboard=false"], head_env, temps[0])]
    try:
        for wanted, env, temp in ((1, head_env, temps[0]), (2, node_env, temps[1])):
            if wanted == 2:
                nodes.append(start_node([f"--address={address}"], node_env, temp))
            deadline = time.monotonic() + 120
            while alive_nodes(address, head_env) < wanted:
                assert nodes[-1].poll() is None and time.monotonic() < deadline, \
                    f"Ray node {wanted} did not start; its last lines:\n{last_lines(temp)}"
                time.sleep(1)
        yield Cluster(address, head_env, temps)
    finally:
        for node in reversed(nodes):
            os.killpg(node.pid, signal.SIGTERM)  # the node and every process it started
            try:
                node.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(node.pid, signal.SIGKILL)
        for temp in temps:
            shutil.rmtree(temp, ignore_errors=True)  # the cluster's logs and sockets
        shutil.rmtree(root, ignore_errors=True)  # the homes and the token


def ran_runs(temp: str) -> bool:
    """Whether the node whose Ray folder is ``temp`` ran a run (a worker log names the task ``_stream``)."""
    return any("_stream" in log.read_text(errors="replace") for log in Path(temp).glob("session_latest/logs/worker-*"))


def sweep(cluster: Cluster, out: Path) -> subprocess.Popen:
    """``reproduce exp4 --smoke`` on the cluster, as a user types it on the head, in the background."""
    return subprocess.Popen([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--executor", "ray",
                             "--address", cluster.address, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=cluster.env)


def finish(process: subprocess.Popen) -> str:
    output, _ = process.communicate(timeout=SWEEP_LIMIT)
    assert process.returncode == 0, output
    return output


def running_tasks() -> list[int]:
    """Ray worker processes running a run now (Ray titles them ``ray::_stream``, the task that trains one)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(b"ray::_stream"):
                pids.append(int(entry.name))
        except OSError:
            pass
    return pids


def test_a_sweep_on_a_ray_cluster_writes_the_process_pools_files_bit_for_bit(cluster, pool_sweep, tmp_path):
    output = finish(sweep(cluster, tmp_path))
    assert "10 to train" in output and "primary:" in output
    assert all(ran_runs(temp) for temp in cluster.temps), "a sweep on two nodes ran runs on only one"
    assert_same_runs(pool_sweep, tmp_path)
    summary = json.loads((run_folders(tmp_path)[0] / "summary.json").read_text())
    assert summary["provenance"]["machine"]["cores"] == os.cpu_count()  # the machine that ran it, by its CPU
    assert "host" not in summary["provenance"]["machine"] and os.uname().nodename not in json.dumps(summary)
    assert "+dirty" in summary["provenance"]["commit"] or len(summary["provenance"]["commit"]) == 40
    assert not list(tmp_path.glob("exp4/*/seed_*/checkpoint.pt")) and not list(tmp_path.glob("exp4/*/seed_*/.*.tmp"))


def test_seed_batches_on_a_ray_cluster_write_the_process_pools_files_bit_for_bit(cluster, pool_sweep, tmp_path):
    process = subprocess.Popen([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--executor", "ray",
                                "--address", cluster.address, "--out", str(tmp_path), "--batch-seeds", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=cluster.env)
    finish(process)
    assert_same_runs(pool_sweep, tmp_path)
    summaries = [json.loads((f / "summary.json").read_text()) for f in run_folders(tmp_path)]
    assert all(s["provenance"]["batch_seeds"] == [0, 1] for s in summaries), "each task trained a batch of 2 seeds"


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


DRIVER = """
import json, sys
from pathlib import Path
from igx_lite.lab.cluster import RayExecutor
from igx_lite.lab.sweep import RunSpec, run_all
from igx_lite.train_config import TrainConfig

executor = RayExecutor(sys.argv[2])
try:
    run_all([RunSpec(TrainConfig.from_dict(json.loads(sys.argv[1])), Path(sys.argv[3]))], executor=executor, progress=False)
finally:
    executor.shutdown(cancel_futures=True)
"""


def drive(cluster: Cluster, config, out: Path) -> subprocess.Popen:
    """A driver on the head that trains the one run ``config`` into ``out`` on the cluster, in the background."""
    return subprocess.Popen([sys.executable, "-c", DRIVER, json.dumps(config.to_dict()), cluster.address, str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=cluster.env)


def wait_for(condition, process: subprocess.Popen, what: str) -> None:
    deadline = time.monotonic() + SWEEP_LIMIT
    while not condition():
        assert process.poll() is None, f"the driver ended before {what}: {process.communicate()[0]}"
        assert time.monotonic() < deadline, f"no {what} within {SWEEP_LIMIT} s"
        time.sleep(0.02)


def test_checkpoints_come_back_as_a_run_trains_so_it_goes_on_from_the_latest_when_its_worker_or_the_driver_dies(
        cluster, tmp_path):
    # 60 episodes with a checkpoint every 4: about 10 s of training, long enough to die in the middle of
    config = dataclasses.replace(small_run("maddpg", seed=1, maddpg={"hidden": 64, "batch_size": 256, "update_every": 1}),
                                 episodes=60, checkpoint_every=4, eval_every=4)
    train_run(config, tmp_path / "whole", progress=False)

    out = tmp_path / "worker_killed"  # the run is sent again, from the checkpoint that came back, in the same sweep
    process = drive(cluster, config, out)
    tasks = []

    def back_and_running() -> bool:  # a checkpoint is on the driver's disk, and the run still trains
        tasks[:] = running_tasks()
        return (out / "checkpoint.pt").exists() and bool(tasks)

    wait_for(back_and_running, process, "a checkpoint on the driver's disk")
    os.kill(tasks[0], signal.SIGKILL)
    finish(process)

    out = tmp_path / "driver_killed"  # the next call resumes from the checkpoint that came back
    process = drive(cluster, config, out)
    wait_for(lambda: (out / "checkpoint.pt").exists(), process, "a checkpoint on the driver's disk")
    process.kill()
    process.wait()
    assert (out / "checkpoint.pt").exists() and not (out / "summary.json").exists()
    finish(drive(cluster, config, out))

    for out in (tmp_path / "worker_killed", tmp_path / "driver_killed"):
        summary = json.loads((out / "summary.json").read_text())
        assert summary["resumed_at_episode"] and summary["resumed_at_episode"] % 4 == 0, out  # from a checkpoint
        assert reproduced(compare_runs(tmp_path / "whole", out)), out
        assert not (out / "checkpoint.pt").exists()


def test_a_run_that_fails_on_its_worker_raises_its_own_error_and_one_that_cannot_travel_is_refused(cluster, tmp_path):
    """Neither hangs the sweep: the run's own error (here a corrupt checkpoint, found on the worker) comes back as
    itself, naming the driver's folder, not as a dead worker to retry; a config naming an absolute input file
    stops before anything is sent."""
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")
    process = drive(cluster, small_run("maddpg"), broken)
    output, _ = process.communicate(timeout=120)
    assert process.returncode != 0 and f"CheckpointError: {broken / 'checkpoint.pt'} is not a readable" in output, output
    absolute = small_run("maddpg", prey="frozen", prey_model=str(Path(PREY_MODEL).resolve()))
    process = drive(cluster, absolute, tmp_path / "absolute")
    output, _ = process.communicate(timeout=120)
    assert process.returncode != 0 and "is an absolute path" in output, output
    assert not (tmp_path / "absolute").exists() or not any((tmp_path / "absolute").iterdir())


def test_a_run_shipped_with_its_checkpoint_and_inputs_resumes_exactly_away_from_the_repository(tmp_path, monkeypatch):
    """No Ray here: what travels. The frozen prey's model is read from the shipped copy (the repository is
    hidden), a checkpoint the driver holds is resumed on the worker to the uninterrupted numbers, and the
    worker's new checkpoints come back before its files."""
    import igx_lite.lab.cluster
    import igx_lite.lab.files

    config = small_run("maddpg", seed=5, prey="frozen", prey_model=PREY_MODEL)
    train_run(config, tmp_path / "whole", progress=False)
    kill_run(config, tmp_path / "killed", monkeypatch, die_at=2)  # after the checkpoint at episode 2
    assert (tmp_path / "killed" / "checkpoint.pt").exists()
    spec = RunSpec(config, tmp_path / "killed")
    job = pack(spec)
    assert set(job["folder"]) == {"checkpoint.pt", "metrics.csv"} and set(job["inputs"]) == {PREY_MODEL}
    monkeypatch.setattr(igx_lite.lab.files, "ROOT", tmp_path / "no_repository")
    monkeypatch.setattr(igx_lite.lab.cluster, "STREAM_POLL_SECONDS", 0.001)
    *checkpoints, result = train_elsewhere(job)
    assert checkpoints and all(set(c) == {"checkpoint"} for c in checkpoints)  # streamed back as they were written
    assert set(result["files"]) == {"metrics.csv", "model.pt", "summary.json"}
    unpack(spec, result)
    assert not (tmp_path / "killed" / "checkpoint.pt").exists()
    summaries = [json.loads((tmp_path / d / "summary.json").read_text()) for d in ("whole", "killed")]
    assert summaries[1]["resumed_at_episode"] == 2 and summaries[0]["test"] == summaries[1]["test"]
    assert metrics_without_time(tmp_path / "killed" / "metrics.csv") == metrics_without_time(tmp_path / "whole" / "metrics.csv")
    assert (tmp_path / "killed" / "model.pt").read_bytes() == (tmp_path / "whole" / "model.pt").read_bytes()


def test_a_batch_shipped_with_a_checkpoint_trains_away_from_the_repository_as_single_runs(tmp_path, monkeypatch):
    """No Ray here: a packed seed batch, its runs resuming together from the checkpoints they travelled with."""
    import igx_lite.lab.cluster
    import igx_lite.lab.files

    configs = [small_run("maddpg", seed=s, prey="frozen", prey_model=PREY_MODEL) for s in (5, 6)]
    for c in configs:
        train_run(c, tmp_path / "whole" / str(c.seed), progress=False)
    for c in configs:
        kill_run(c, tmp_path / "batch" / str(c.seed), monkeypatch, die_at=2)
    specs = [RunSpec(c, tmp_path / "batch" / str(c.seed)) for c in configs]
    job = pack_batch(specs)
    monkeypatch.setattr(igx_lite.lab.files, "ROOT", tmp_path / "no_repository")
    monkeypatch.setattr(igx_lite.lab.cluster, "STREAM_POLL_SECONDS", 0.001)
    *checkpoints, result = train_elsewhere(job)
    assert all(set(c) == {"checkpoint", "run"} for c in checkpoints)
    for spec, files in zip(specs, result["files"]):
        unpack(spec, {"files": files, "host": result["host"]})
    for c in configs:
        summary = json.loads((tmp_path / "batch" / str(c.seed) / "summary.json").read_text())
        assert summary["resumed_at_episode"] == 2 and summary["provenance"]["batch_seeds"] == [5, 6]
        assert metrics_without_time(tmp_path / "batch" / str(c.seed) / "metrics.csv") == \
            metrics_without_time(tmp_path / "whole" / str(c.seed) / "metrics.csv")
        assert (tmp_path / "batch" / str(c.seed) / "model.pt").read_bytes() == \
            (tmp_path / "whole" / str(c.seed) / "model.pt").read_bytes()


@pytest.mark.parametrize("options, message", [
    (["--address", "auto"], "--address names a Ray cluster: it needs --executor ray"),
    (["--executor", "ray", "--address", f"127.0.0.1:{free_port()}"], "no Ray cluster at --address 127.0.0.1:"),
    (["--executor", "dask"], "invalid choice: 'dask'"),
])
def test_a_cluster_that_is_not_there_is_one_clear_error(options, message, tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--out", str(tmp_path), *options],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr and "Traceback" not in done.stderr


def test_a_driver_without_the_clusters_token_is_told_where_it_goes(cluster, tmp_path):
    """A machine with no token, and one with a wrong token: one line naming the fix, no traceback."""
    wrong = tmp_path / "wrong_token"
    wrong.write_text("0" * 64)
    for env, what in ((machine_env(tmp_path / "none"), "it has no token"),
                      (machine_env(tmp_path / "other", RAY_AUTH_TOKEN_PATH=str(wrong)), "is not the cluster's")):
        done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp4", "--smoke", "--executor", "ray",
                               "--address", cluster.address, "--out", str(tmp_path / "out")],
                              capture_output=True, text=True, timeout=120, env=env)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        message = [line for line in done.stderr.splitlines() if "igx_lite: error" in line]
        assert len(message) == 1 and what in message[0] and "RAY_AUTH_TOKEN_PATH" in message[0], done.stderr
        assert not (tmp_path / "out" / "exp4").exists()
