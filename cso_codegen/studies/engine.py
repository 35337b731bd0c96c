"""Where a study's closed-loop runs are evaluated: here (threads) or on Dask.

A study is a list of `RunSpec`s (a gain vector and a `Scenario`) on one `Study` (robot
name and experiment). Every one of them is plain, picklable data. `evaluate_runs` turns
runs into metrics in any process. It loads the robot by name and builds or loads the
compiled batch loop there (runtime/loop/batch.py; the library is cached by a hash of its
source, so a worker compiles once and later reuses it). Nothing else crosses the wire.

- `LocalEngine` calls `evaluate_runs` in this process. The batch is split across
  ``threads`` cores.
- `DaskEngine` sends chunks of runs to a dask.distributed cluster. That is an existing
  one at ``address``, or an in-process `LocalCluster` of ``workers`` processes. Each
  worker loads the robot and builds the batch loops of a study once, when the study's
  `WorkerPlugin` is registered (a worker that joins later, e.g. one restarted after a
  crash, runs it on joining), never in a task. A chunk is `chunk_size` runs: one
  chunk per worker thread up to `MAX_CHUNK` runs, a multiple of `GROUP` (the lanes of
  every unit), so that Dask's cost per task (about 5 ms of CPU) is small beside a
  chunk's runs (about 8 ms each). A LocalCluster it starts has quieter
  clocks (`LOCAL_CLUSTER_CONFIG`: no statistical profiler, slower monitors), which cost
  CPU every wall-clock second, busy or not. An
  address is ``tcp://HOST:PORT`` (an empty one, tls:// and ucx:// are refused), probed
  first with a deadline (`probe_scheduler`: a socket that never answers, a server that
  is not a scheduler), and a scheduler without a worker after WORKER_WAIT_S is refused:
  every failure is an `EngineError` (exit 2), none a hang. Dask
  recomputes a chunk whose worker died, and results are keyed by run id. So a run is never
  dropped: a missing id raises. It is never duplicated: each id is kept once.

A run's numbers do not depend on the engine or on how runs are chunked. Each run is
reduced on its own, from its own inputs, by the same compiled code.
"""

from __future__ import annotations

import asyncio
import hashlib
import math
import os
import pickle
import socket
import struct
import threading
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..runtime.experiment.definition import Experiment
from ..runtime.experiment.scenarios import Scenario, gravity_vector
from ..runtime.experiment.task import position_count, task_angle_mask
from ..runtime.loop.batch_inputs import runs_inputs


class EngineError(RuntimeError):
    """The engine cannot run (e.g. the scheduler is unreachable); the message says why."""


CONNECT_TIMEOUT_S = 3.0  # to connect, and for the scheduler's first bytes
WORKER_WAIT_S = 10.0  # for a first worker of a scheduler that has none
MAX_FIRST_MESSAGE = 1 << 26  # bytes a scheduler's handshake may announce


def parse_address(address: str) -> tuple[str, int]:
    """(host, port) of a ``--scheduler`` address, ``tcp://HOST:PORT`` or ``HOST:PORT``;
    `EngineError` names what is wrong (an empty address no longer runs locally)."""
    text = address.strip()
    if not text:
        raise EngineError("an empty address; give tcp://HOST:PORT (or --dask for a local "
                          "cluster)")
    scheme, _, rest = text.rpartition("://")
    if scheme not in ("", "tcp"):
        raise EngineError(f"{address!r}: the {scheme}:// protocol is not supported (only "
                          f"tcp://HOST:PORT: TLS or UCX need security settings this "
                          f"command has no options for)")
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise EngineError(f"{address!r}: expected tcp://HOST:PORT with a port in 1…65535")
    return host.strip("[]"), int(port)


def probe_scheduler(address: str, timeout: float | None = None) -> None:
    """Connect to ``address`` and read the first 8 bytes a Dask scheduler sends on every
    connection (the length of its handshake), with a deadline: a port that refuses, a
    socket that accepts and never answers, and a server that is not a scheduler (HTTP)
    are each named, and nothing waits for ever or sizes a buffer from a stranger's
    bytes."""
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            first = b""
            while len(first) < 8:
                chunk = sock.recv(8 - len(first))
                if not chunk:
                    break
                first += chunk
    except TimeoutError:
        raise EngineError(f"{address!r}: connected, but no Dask scheduler answered within "
                          f"{timeout:g} s (is it one?)") from None
    except OSError as exc:
        raise EngineError(f"cannot reach the Dask scheduler at {address!r} "
                          f"({exc.strerror or exc})") from None
    if len(first) < 8:
        raise EngineError(f"{address!r}: closed the connection without a Dask handshake "
                          f"(not a scheduler?)")
    (size,) = struct.unpack("<Q", first)
    if not 0 < size <= MAX_FIRST_MESSAGE:
        raise EngineError(f"{address!r}: answered {first!r}, not a Dask handshake (not a "
                          f"scheduler?)")


@dataclass(frozen=True)
class Study:
    """What every run of a study shares: the robot (by name) and the experiment."""

    robot: str
    experiment: Experiment


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run: an id, the gain vector (manifest layout), the scenario."""

    id: int
    gains: tuple[float, ...]
    scenario: Scenario


_ROBOTS: dict[str, object] = {}
LOADS: Counter = Counter()  # ("robot", name): robots loaded here
_BUILD = threading.Lock()  # a worker with several threads loads each robot once


def load_counts() -> dict:
    """How many times this process loaded a robot or built a batch loop, by what (tests:
    a Dask worker does each once, however many tasks and evaluate calls it serves); the
    loops are counted where they are cached, `runtime.loop.batch.batch_loop`."""
    from ..runtime.loop.batch import BUILT

    return dict(LOADS) | {("loop",) + key: count for key, count in BUILT.items()}


def _robot(name: str):
    from ..runtime.load.loader import load_robot

    with _BUILD:
        if name not in _ROBOTS:
            _ROBOTS[name] = load_robot(name, backend="compiled")
            LOADS["robot", name] += 1
        return _ROBOTS[name]


def _loop(robot, experiment: Experiment, T: float, payload: bool):
    """The batch loop of a structure (`batch_loop` builds it once per process)."""
    from ..runtime.loop.batch import batch_loop

    return batch_loop(robot, T, experiment.substeps, experiment.quantize, payload)


def _structures(study: Study, specs: Sequence[RunSpec]) -> dict[tuple[float, bool], list[int]]:
    """Indices of the runs by batch loop: (sample period, payload terms or not)."""
    groups: dict[tuple[float, bool], list[int]] = {}
    for index, spec in enumerate(specs):
        T = spec.scenario.sample_period or study.experiment.sample_period
        groups.setdefault((T, spec.scenario.payload > 0), []).append(index)
    return groups


def prepare(study: Study, structures: Sequence[tuple[float, bool]]) -> None:
    """Load the robot and build the batch loops of ``structures`` in this process, once."""
    robot = _robot(study.robot)
    for T, payload in structures:
        _loop(robot, study.experiment, T, payload)


def evaluate_runs(study: Study, specs: Sequence[RunSpec], threads: int = 1
                  ) -> list[tuple[int, dict]]:
    """(id, metrics) of every run, in the order given; a failed run has ``ok`` False
    and a ``reason``."""
    robot = _robot(study.robot)
    experiment = study.experiment
    mask = task_angle_mask(robot.manifest)
    # One loop per sample period, with the payload terms only where a run has a payload.
    groups = _structures(study, specs)
    gravity = gravity_vector(robot) if any(payload for _, payload in groups) else None
    results: list[tuple[int, dict] | None] = [None] * len(specs)
    zeros = None if gravity is not None else np.zeros(position_count(robot.manifest))

    def inputs(loop, members, shared):
        return runs_inputs(loop, experiment, robot,
                           [np.asarray(specs[i].gains) for i in members],
                           [specs[i].scenario for i in members],
                           gravity if gravity is not None else zeros, shared)

    def keep(loop, members, out, times):
        duration = times[-1] - times[0]
        for i, row in zip(members, out):
            results[i] = (specs[i].id, loop.unpack(row, duration, times.size, mask))

    if threads <= 1:
        for (T, payload), members in groups.items():
            loop = _loop(robot, experiment, T, payload)
            X0, P, S, times = inputs(loop, members, {})
            keep(loop, members, loop.run(X0, times, P, S), times)
        return results  # type: ignore[return-value]
    # Threads: the inputs of each group of GROUP runs are built while the threads run the
    # groups before it (ctypes releases the GIL in the batch call), so no core waits for
    # the Python that sets a batch up.
    from ..runtime.loop.batch import GROUP

    with ThreadPoolExecutor(threads) as pool:
        pending = []
        for (T, payload), members in groups.items():
            loop, shared = _loop(robot, experiment, T, payload), {}
            for lo in range(0, len(members), GROUP):
                part = members[lo:lo + GROUP]
                X0, P, S, times = inputs(loop, part, shared)
                pending.append((loop, part, times, pool.submit(loop.run, X0, times, P, S)))
        for loop, part, times, future in pending:
            keep(loop, part, future.result(), times)
    return results  # type: ignore[return-value]


def evaluate_chunk(study: Study, specs: Sequence[RunSpec]) -> tuple[list[tuple[int, dict]],
                                                                   float]:
    """A Dask task: `evaluate_runs` on one thread, and the CPU seconds that thread spent."""
    start = time.thread_time()
    results = evaluate_runs(study, specs, 1)
    return results, time.thread_time() - start


MAX_CHUNK = 64  # runs per Dask task at most: about 0.5 CPU-s, so progress is reported


def chunk_size(runs: int, slots: int, lanes: int | None = None,
               largest: int = MAX_CHUNK) -> int:
    """Runs per Dask task: the runs shared over the ``slots`` worker threads, one task
    each, but at most ``largest`` runs, rounded up to a multiple of ``lanes`` (`GROUP`: a
    lane group is never split), and never below one group. A task costs about 5 ms of
    CPU in Dask itself (measured, 2 local workers: 2 ms on the worker, 3 in the client and
    scheduler), 1 % of a 64-run task, 7 % of an 8-run one."""
    if lanes is None:
        from ..runtime.loop.batch import GROUP as lanes
    size = min(math.ceil(max(runs, 1) / max(1, slots)), max(largest, lanes))
    return max(lanes, math.ceil(size / lanes) * lanes)


def split(specs: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    """``specs`` in consecutive chunks of ``size`` (the last may be shorter)."""
    size = max(1, int(size))
    return [list(specs[i:i + size]) for i in range(0, len(specs), size)]


def _study_key(study: Study, structures) -> str:
    return hashlib.sha256(pickle.dumps((study, sorted(structures)))).hexdigest()[:16]


_PLUGIN_CLASS = None


def _plugin(study: Study, structures) -> object:
    """A `WorkerPlugin` that runs `prepare` on every worker, now and on joining, off the
    worker's event loop (a first build compiles C)."""
    global _PLUGIN_CLASS
    if _PLUGIN_CLASS is None:
        from distributed.diagnostics.plugin import WorkerPlugin

        class StudyPlugin(WorkerPlugin):
            def __init__(self, study, structures):
                self.study, self.structures = study, tuple(structures)
                self.name = f"cso-study-{_study_key(study, structures)}"

            async def setup(self, worker):
                await asyncio.get_running_loop().run_in_executor(
                    None, prepare, self.study, self.structures)

        _PLUGIN_CLASS = StudyPlugin
    return _PLUGIN_CLASS(study, structures)


# The clocks of a LocalCluster this engine starts: each costs CPU every wall-clock second,
# busy or not (measured idle, 2 workers, a loaded 2-core machine: 35-50 ms/s in this
# process and 30-45 ms/s per worker with distributed's defaults, 9 and 4 with these).
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,  # a stack sample every 10 ms
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.gil.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
}


class LocalEngine:
    """Runs in this process, the batch split across ``threads`` (default: every core)."""

    name = "local"

    def __init__(self, threads: int | None = None):
        self.threads = threads or os.cpu_count() or 1

    def evaluate(self, study: Study, specs: Sequence[RunSpec]) -> dict[int, dict]:
        """Metrics by run id, on this process's threads."""
        return dict(evaluate_runs(study, specs, self.threads))

    def close(self) -> None:
        """Nothing to release: the threads end with each call."""


class DaskEngine:
    """Runs on dask.distributed: the cluster at ``address``, else a LocalCluster.

    ``chunk``: runs per task (a task is one batch call on one worker thread); None:
    `chunk_size` of the runs and the cluster's worker threads at each call.
    ``task_cpu_s``: CPU seconds the tasks' threads spent, summed over every call.
    """

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2,
                 chunk: int | None = None, timeout: float = 3.0):
        import dask
        from distributed import Client, LocalCluster

        self.chunk = None if chunk is None else max(1, int(chunk))
        self.cluster = None
        self.task_cpu_s = 0.0
        self._prepared: dict[str, str] = {}  # study key: its plugin's name
        if address is None:
            with dask.config.set(LOCAL_CLUSTER_CONFIG):
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            probe_scheduler(address, timeout)
            try:
                self.client = Client(address, timeout=timeout)
            except Exception as exc:  # noqa: BLE001 - any failure to connect is named
                raise EngineError(f"cannot reach the Dask scheduler at {address!r} "
                                  f"({type(exc).__name__}: {exc})") from None
            try:
                self.client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except Exception:  # noqa: BLE001 - distributed raises TimeoutError here
                self.client.close()
                raise EngineError(f"the Dask scheduler at {address!r} has no workers (none "
                                  f"joined within {WORKER_WAIT_S:g} s; start one with "
                                  f"`dask worker {address}`)") from None
        self.address = address or self.cluster.scheduler_address

    def evaluate(self, study: Study, specs: Sequence[RunSpec], on_chunk=None
                 ) -> dict[int, dict]:
        """Metrics by run id; ``on_chunk(engine, done)`` is called after each chunk."""
        from distributed import as_completed

        self.prepare(study, specs)
        size = self.chunk or chunk_size(len(specs), self.slots())
        futures = [self.client.submit(evaluate_chunk, study, chunk, pure=False)
                   for chunk in split(specs, size)]
        results: dict[int, dict] = {}
        for future in as_completed(futures):
            chunk_results, cpu = future.result()
            self.task_cpu_s += cpu
            for run_id, metrics in chunk_results:
                results.setdefault(run_id, metrics)
            if on_chunk is not None:
                on_chunk(self, len(results))
        missing = [s.id for s in specs if s.id not in results]
        if missing:
            raise EngineError(f"runs lost on the cluster: {missing[:10]}")
        return results

    def slots(self) -> int:
        """Worker threads of the cluster now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def prepare(self, study: Study, specs: Sequence[RunSpec]) -> None:
        """Have every worker load the robot and build the loops of these runs, once per
        study and structure (a `WorkerPlugin`: workers that join later run it too)."""
        structures = sorted(_structures(study, specs))
        key = _study_key(study, structures)
        if key not in self._prepared:
            plugin = _plugin(study, structures)
            self.client.register_plugin(plugin)
            self._prepared[key] = plugin.name

    def close(self) -> None:
        """Close the client, and the local cluster if this engine started it. The study
        plugins are taken off a cluster that outlives this engine (so its later workers
        do not load this engine's robots)."""
        if self.cluster is None:
            for name in self._prepared.values():
                try:
                    self.client.unregister_worker_plugin(name)
                except Exception:  # noqa: BLE001, S110 - a cluster already gone is fine
                    pass
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_engine(scheduler: str | None = None, dask: bool = False, threads: int | None = None,
                workers: int = 2):
    """`DaskEngine` at ``scheduler`` (or a LocalCluster if ``dask``), else `LocalEngine`."""
    if scheduler is not None:
        parse_address(scheduler)
        return DaskEngine(scheduler)
    if dask:
        return DaskEngine(None, workers=workers)
    return LocalEngine(threads)
