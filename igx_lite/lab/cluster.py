"""Sweeps on a Ray cluster: ``--executor ray --address auto|HOST:PORT|local``.

The runner (:func:`igx_lite.lab.sweep.run_all`) hands runs to any ``concurrent.futures.Executor``. The
local process pool shares this machine's disk with its workers: a worker trains straight into the
run's folder. A cluster's machines share nothing but the network, so a run goes out as data and
comes back as data:

1. The driver (the machine that runs ``reproduce``) packs a run: its config, the files of its folder
   that let it resume (a checkpoint left by an earlier stop) and the files its config reads (the
   frozen prey's ``model.pt``): :func:`pack`.
2. A Ray worker unpacks it into a temporary folder of its own and trains it there exactly as
   :func:`igx_lite.lab.run_folder.train_run` always does: :func:`train_elsewhere`. It streams back every
   checkpoint the run writes, as it writes it, and at the end the folder's files as bytes. Its
   summary's provenance names the worker's machine (``host``).
3. The driver writes each checkpoint into the run's folder as it comes (:func:`keep_checkpoint`), and
   the finished run's files under the folder's lock, each file atomically and ``summary.json`` last,
   exactly where a local run would have left them: :func:`unpack`.

Runs are deterministic, so nothing depends on where a run stopped and went on. A run whose worker process
or machine died is sent again (``RETRIES``), packed with the latest checkpoint that came back; a sweep
stopped on the driver goes on where it stopped: finished runs are on the driver's disk, and the runs that
were in flight resume from their latest checkpoint there.

The kit's code reaches the workers through Ray itself (the ``igx_lite`` package is shipped as a
runtime-environment module), so a worker needs only the pinned environment (``environment.txt``),
not a copy of the repository.
"""

from __future__ import annotations

import concurrent.futures
import logging
import os
import platform
import shutil
import socket
import sys
import tempfile
import threading
from concurrent.futures import Executor, Future
from pathlib import Path

from igx_lite.checkpoint import atomic_write_bytes
from igx_lite.lab.files import INPUTS_VARIABLE, PACKAGE, folder_lock, input_path, remove_temporaries
from igx_lite.lab.provenance import COMMIT_VARIABLE, git_commit

RETRIES = 3
"""How often a run is sent again whose worker process or machine died under it."""
STREAM_POLL_SECONDS = 1.0
"""How often a worker looks for a new checkpoint of the run it trains, to send it back."""
KEPT_OUT = ("checkpoint.pt", ".lock")
"""Files of a finished run's folder that do not travel back: no resume is left to do, no lock to hold."""
EXECUTORS = ("process", "ray")
"""``--executor`` choices: a pool of processes on this machine (the default), or a Ray cluster."""


class ClusterError(RuntimeError):
    """Ray could not be reached or started: the message says what to do."""


def read_folder(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    """Every plain file directly in ``folder`` (none if it does not exist), name -> bytes, but ``skip``."""
    if not folder.is_dir():
        return {}
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if p.is_file() and p.name not in skip and not p.name.startswith(".")}


def pack(spec) -> dict:
    """What a worker needs to train ``spec`` (a :class:`igx_lite.lab.sweep.RunSpec`) away from this disk."""
    inputs = {}
    for name in spec.config.input_files():
        if Path(name).is_absolute():
            raise ClusterError(f"{name} is an absolute path: a run on a cluster reads the files its config "
                               "names relative to the repository (they are shipped to the worker)")
        inputs[name] = input_path(name).read_bytes()
    return {"config": spec.config, "command": spec.command, "out": str(spec.out),  # the run's folder here, for messages
            "folder": read_folder(spec.out, skip=(".lock",)),
            "inputs": inputs}


def pack_batch(specs: list) -> dict:
    """What a worker needs to train ``specs`` (runs of one configuration, seeds apart) as one seed batch."""
    return {"runs": [pack(spec) for spec in specs]}


def train_elsewhere(job: dict):
    """On a worker: train the packed run in a temporary folder. A generator: ``{"checkpoint": bytes}`` each
    time the run writes a checkpoint, then ``{"files": name -> bytes, "host": machine}`` once it finished.
    A packed batch (:func:`pack_batch`) trains as one seed batch (:func:`igx_lite.lab.run_folder.train_batch`):
    its items name their run (``"run": k``) and its files are one dict per run."""
    runs = job.get("runs") or [job]
    for item in _train_in_temporary_folders(runs):
        if "runs" in job:
            yield item
        elif "checkpoint" in item:
            yield {"checkpoint": item["checkpoint"]}
        else:
            yield {"files": item["files"][0], "host": item["host"]}


def _train_in_temporary_folders(runs: list[dict]):
    from igx_lite.lab.run_folder import CHECKPOINT, train_batch, train_run

    root = Path(tempfile.mkdtemp(prefix="igx_run_"))
    previous = os.environ.get(INPUTS_VARIABLE)
    try:
        outs = []
        for k, run in enumerate(runs):
            for name, data in run["inputs"].items():
                (root / "inputs" / name).parent.mkdir(parents=True, exist_ok=True)
                (root / "inputs" / name).write_bytes(data)
            out = root / f"run_{k}"
            out.mkdir()
            for name, data in run["folder"].items():
                (out / name).write_bytes(data)
            outs.append(out)
        os.environ[INPUTS_VARIABLE] = str(root / "inputs")
        failed = []

        def train() -> None:
            try:
                if len(runs) == 1:
                    train_run(runs[0]["config"], outs[0], resume=(outs[0] / CHECKPOINT).exists(), progress=False,
                              command=runs[0]["command"])
                else:
                    train_batch([r["config"] for r in runs], outs, progress=False, commands=[r["command"] for r in runs])
            except BaseException as err:  # raised below, in the generator's own thread
                failed.append(err)

        sent = [_identity(out / CHECKPOINT) for out in outs]  # the ones they came with need no sending back
        training = threading.Thread(target=train, name="train_run")
        training.start()
        while training.is_alive():
            training.join(STREAM_POLL_SECONDS)
            for k, out in enumerate(outs):
                latest = _identity(out / CHECKPOINT)
                if latest is not None and latest != sent[k] and training.is_alive():
                    try:
                        data = (out / CHECKPOINT).read_bytes()  # written atomically: the old file or the new one
                    except FileNotFoundError:  # the run finished and deleted it meanwhile
                        continue
                    sent[k] = latest
                    yield {"checkpoint": data, "run": k}
        if failed:
            err = failed[0]
            for out, run in zip(outs, runs):
                err = _named_for_driver(err, out, run["out"])
            raise err
        yield {"files": [read_folder(out, skip=KEPT_OUT) for out in outs], "host": platform.node()}
    finally:
        if previous is None:
            os.environ.pop(INPUTS_VARIABLE, None)
        else:
            os.environ[INPUTS_VARIABLE] = previous
        shutil.rmtree(root, ignore_errors=True)


def _named_for_driver(err: BaseException, here: Path, there: str) -> BaseException:
    """The run's error, its message naming the driver's run folder ``there`` instead of this worker's temporary
    ``here`` (the kit's errors take one message; any other error is left as it is)."""
    message = str(err)
    if len(err.args) != 1 or str(here) not in message:
        return err
    try:
        return type(err)(message.replace(str(here), there))
    except Exception:  # an error type that is not built from its message alone
        return err


def _identity(path: Path):
    """What tells one version of a file from the next (an atomic write makes a new inode), or None."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        return None
    return stat.st_ino, stat.st_mtime_ns, stat.st_size


def keep_checkpoint(spec, data: bytes) -> None:
    """On the driver: a checkpoint that came back from the run's worker, written into the run's folder
    (alone: the metrics so far are inside it, and metrics.csv comes with the finished run's files)."""
    from igx_lite.lab.run_folder import CHECKPOINT, SUMMARY

    with folder_lock(spec.out, "run"):
        if not (spec.out / SUMMARY).exists():  # a run finished meanwhile (another driver) needs none
            atomic_write_bytes(spec.out / CHECKPOINT, data)


def unpack(spec, result: dict) -> None:
    """On the driver: write a run that came back into its folder, as a local run would have left it."""
    from igx_lite.lab.run_folder import CHECKPOINT, SUMMARY

    files = result["files"]
    if SUMMARY not in files:
        raise ClusterError(f"the run for {spec.out} came back from {result.get('host')} without its {SUMMARY}")
    with folder_lock(spec.out, "run"):
        remove_temporaries(spec.out)
        for name in sorted(files, key=lambda n: n == SUMMARY):  # summary.json last: it marks the run finished
            atomic_write_bytes(spec.out / name, files[name])
        (spec.out / CHECKPOINT).unlink(missing_ok=True)


def check_reachable(address: str, seconds: float = 5.0) -> None:
    """Refuse at once a HOST:PORT nothing listens on (Ray itself would retry for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto", or an address form Ray reads itself (ray://...)
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=seconds).close()
    except OSError as err:
        raise ConnectionError(f"nothing answers at {address}: {err.strerror or err}") from None


TOKEN_FILE = Path("~/.ray/auth_token")
"""Where ``ray get-auth-token --generate`` writes a machine's token, and where Ray looks last."""


def token_source() -> str:
    """Where Ray takes this machine's cluster token from, in Ray's own order: the variable ``RAY_AUTH_TOKEN``
    (the token itself), the file ``RAY_AUTH_TOKEN_PATH`` names, or ``~/.ray/auth_token`` (which a local
    cluster creates when it is missing)."""
    if os.environ.get("RAY_AUTH_TOKEN"):
        return "the variable RAY_AUTH_TOKEN"
    if os.environ.get("RAY_AUTH_TOKEN_PATH"):
        return os.environ["RAY_AUTH_TOKEN_PATH"] + " (RAY_AUTH_TOKEN_PATH)"
    return str(TOKEN_FILE.expanduser())


def has_token() -> bool:
    """Whether this machine holds a token where Ray looks for one (:func:`token_source`)."""
    if os.environ.get("RAY_AUTH_TOKEN"):
        return True
    path = Path(os.environ.get("RAY_AUTH_TOKEN_PATH") or TOKEN_FILE.expanduser())
    return path.is_file() and path.stat().st_size > 0


def refused(address: str) -> str:
    """What to do when the cluster at ``address`` refused this machine's token, or its lack of one."""
    what = (f"its token ({token_source()}) is not the cluster's" if has_token()
            else f"it has no token ({token_source()} is missing)")
    return (f"the Ray cluster at --address {address} refused this machine: {what}. Copy the head's token "
            f"(`ray get-auth-token` on the head prints it) to {TOKEN_FILE} here, or to a file that "
            "RAY_AUTH_TOKEN_PATH names")


def _call(fn, *args, **kwargs):
    """A Ray task: call ``fn`` on a worker (Ray names the worker process ``ray::_call`` meanwhile)."""
    return fn(*args, **kwargs)


def _stream(fn, *args, **kwargs):
    """A Ray task whose results stream back as the generator ``fn`` yields them (``ray::_stream``)."""
    yield from fn(*args, **kwargs)


class RayExecutor(Executor):
    """A ``concurrent.futures.Executor`` whose calls run as Ray tasks, one CPU each.

    ``address``: ``"auto"`` (the cluster ``ray start --head`` started on this machine), ``"HOST:PORT"``
    (a cluster's head), or ``"local"`` (a cluster of ``workers`` CPUs started in this process, ended
    with it). The executor shares no files with its workers (``shares_files``): the runner packs runs.
    """

    shares_files = False

    def __init__(self, address: str = "auto", workers: int | None = None, retries: int = RETRIES) -> None:
        import ray

        self._ray = ray
        self._own = not ray.is_initialized()
        if self._own:
            package = str(PACKAGE)  # the whole package, every room of it
            options = dict(runtime_env={"py_modules": [package], "env_vars": {COMMIT_VARIABLE: git_commit()}},
                           include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
            try:
                if address == "local":
                    print(f"a local Ray cluster; its token: {token_source()}", file=sys.stderr)
                    ray.init(num_cpus=workers, **options)
                else:
                    check_reachable(address)
                    ray.init(address=address, **options)
            except ray.exceptions.AuthenticationError:
                raise ClusterError(refused(address)) from None
            except (ConnectionError, ValueError, RuntimeError) as err:
                raise ClusterError(f"no Ray cluster at --address {address} ({type(err).__name__}: {err}). Start one "
                                   "with `ray start --head` (then --address auto), name its head as HOST:PORT, or "
                                   "pass --address local to start one in this process") from None
        self._task = ray.remote(num_cpus=1, max_retries=retries)(_call)
        self._stream = ray.remote(num_cpus=1, max_retries=0)(_stream)  # submit_run sends a run again itself
        self.retries = retries
        self._refs: list = []  # every task sent, to cancel at shutdown
        self._futures: list[Future] = []
        self._closing = False

    @property
    def cpus(self) -> int:
        """The CPUs of the cluster: how many runs go at once."""
        return int(self._ray.cluster_resources().get("CPU", 0))

    def submit(self, fn, /, *args, **kwargs) -> Future:
        ref = self._task.remote(fn, *args, **kwargs)
        self._refs.append(ref)
        return ref.future()

    def submit_run(self, spec) -> Future:
        """Train ``spec`` (a :class:`igx_lite.lab.sweep.RunSpec`) on the cluster into ``spec.out`` here: its
        checkpoints as they come back, its files once it finished (:func:`unpack`); the Future ends then,
        with the machine that ran it. A run whose worker or machine died is sent again from its latest
        checkpoint, ``retries`` times."""
        return self._submit([spec], one=True)

    def submit_batch(self, specs: list) -> Future:
        """Train ``specs`` (runs of one configuration, seeds apart) as one seed batch in one task, as
        :meth:`submit_run` trains one run; the Future ends with the machine that ran it, once per run."""
        return self._submit(list(specs), one=False)

    def _submit(self, specs: list, one: bool) -> Future:
        pack_batch(specs)  # a run that cannot travel is refused here, at once
        future = Future()
        future.set_running_or_notify_cancel()
        self._futures.append(future)
        threading.Thread(target=self._follow, args=(specs, one, future), daemon=True, name=f"run {specs[0].out}").start()
        return future

    def _follow(self, specs: list, one: bool, future: Future) -> None:
        """In a thread of the driver: follow the task to its end; whatever happens, its future ends too."""
        try:
            hosts = self._train(specs)
            future.set_result(hosts[0] if one else hosts)
        except BaseException as err:
            future.set_exception(err)

    def _train(self, specs: list) -> list[str]:
        errors = self._ray.exceptions
        died = (errors.WorkerCrashedError, errors.NodeDiedError, errors.LocalRayletDiedError, errors.ObjectLostError,
                errors.OutOfMemoryError)  # the worker process or its machine went away under the task
        what = f"the run for {specs[0].out}" if len(specs) == 1 else f"the batch for {specs[0].out}"
        for attempt in range(self.retries + 1):
            if self._closing:
                raise ClusterError(f"{what} was not sent: the executor is shut down")
            job = pack_batch(specs)  # with the latest checkpoints that came back
            stream = self._stream.remote(train_elsewhere, job)
            self._refs.append(stream)
            try:
                for ref in stream:
                    item = self._ray.get(ref)
                    if "files" in item:
                        for spec, files in zip(specs, item["files"]):
                            unpack(spec, {"files": files, "host": item["host"]})
                        return [item["host"]] * len(specs)
                    keep_checkpoint(specs[item["run"]], item["checkpoint"])
                raise ClusterError(f"{what} ended on the cluster without sending its files")
            except errors.RayTaskError as err:  # the run itself failed: its own error, as a local run raises it
                raise err.cause from None
            except died:
                if attempt == self.retries:
                    raise
            except BaseException:  # e.g. another process holds the folder's lock: the run stops too
                self._ray.cancel(stream, force=True)
                raise
        raise AssertionError("unreachable: the last attempt returns or raises")

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Stop sending runs; ``cancel_futures``: stop the runs in flight too, else (``wait``) let them finish."""
        self._closing = True
        if cancel_futures:
            for ref in self._refs:
                self._ray.cancel(ref, force=True)
        elif wait:
            concurrent.futures.wait(self._futures)
        self._refs.clear()
        if self._own and self._ray.is_initialized():
            self._ray.shutdown()


def make_executor(name: str, address: str | None, workers: int) -> Executor | None:
    """The executor ``--executor NAME --address ADDRESS`` asks for; ``None`` for the runner's own process pool."""
    if name not in EXECUTORS:
        raise ClusterError(f"--executor {name!r} is not allowed: expected one of {', '.join(EXECUTORS)}")
    if name == "process":
        if address is not None:
            raise ClusterError("--address names a Ray cluster: it needs --executor ray")
        return None
    return RayExecutor(address or "auto", workers=workers)
