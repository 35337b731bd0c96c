"""Where a study's closed-loop runs are evaluated: here (threads) or on Dask.

A study is a list of `RunSpec`s (a gain vector and a `Scenario`) on one `Study` (robot
name and experiment). Every one of them is plain, picklable data. `evaluate_runs` turns
runs into metrics in any process. It loads the robot by name and builds or loads the
compiled batch loop there (runtime/batch.py; the library is cached by a hash of its
source, so a worker compiles once and later reuses it). Nothing else crosses the wire.

- `LocalEngine` calls `evaluate_runs` in this process. The batch is split across
  ``threads`` cores.
- `DaskEngine` sends chunks of runs to a dask.distributed cluster. That is an existing
  one at ``address``, or an in-process `LocalCluster` of ``workers`` processes. Dask
  recomputes a chunk whose worker died, and results are keyed by run id. So a run is never
  dropped: a missing id raises. It is never duplicated: each id is kept once.

A run's numbers do not depend on the engine or on how runs are chunked. Each run is
reduced on its own, from its own inputs, by the same compiled code.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..runtime.experiment import Experiment, task_angle_mask
from ..runtime.scenarios import Scenario, gravity_vector, run_inputs


class EngineError(RuntimeError):
    """The engine cannot run (e.g. the scheduler is unreachable); the message says why."""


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


def _robot(name: str):
    from ..runtime.loader import load_robot

    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name, backend="compiled")
    return _ROBOTS[name]


def evaluate_runs(study: Study, specs: Sequence[RunSpec], threads: int = 1
                  ) -> list[tuple[int, dict]]:
    """(id, metrics) of every run, in the order given; a failed run has ``ok`` False
    and a ``reason``."""
    from ..runtime.batch import batch_loop

    robot = _robot(study.robot)
    experiment = study.experiment
    mask = task_angle_mask(robot.manifest)
    gravity = None
    # One loop per sample period, with the payload terms only where a run has a payload.
    groups: dict[tuple[float, bool], list[int]] = {}
    for index, spec in enumerate(specs):
        T = spec.scenario.sample_period or experiment.sample_period
        groups.setdefault((T, spec.scenario.payload > 0), []).append(index)
        if spec.scenario.payload > 0 and gravity is None:
            gravity = gravity_vector(robot)
    results: list[tuple[int, dict] | None] = [None] * len(specs)
    for (T, payload), members in groups.items():
        loop = batch_loop(robot, T, experiment.substeps, experiment.quantize, payload)
        inputs = [run_inputs(loop, experiment, robot, np.asarray(specs[i].gains),
                             specs[i].scenario,
                             gravity if gravity is not None else np.zeros(loop.layout.k))
                  for i in members]
        times = inputs[0].times
        out = loop.run(np.array([r.X0 for r in inputs]), times,
                       np.array([r.P for r in inputs]), np.array([r.S for r in inputs]),
                       threads=threads)
        duration = times[-1] - times[0]
        for i, row in zip(members, out):
            results[i] = (specs[i].id, loop.unpack(row, duration, times.size, mask))
    return results  # type: ignore[return-value]


class LocalEngine:
    """Runs in this process, the batch split across ``threads`` (default: every core)."""

    name = "local"

    def __init__(self, threads: int | None = None):
        self.threads = threads or os.cpu_count() or 1

    def evaluate(self, study: Study, specs: Sequence[RunSpec]) -> dict[int, dict]:
        return dict(evaluate_runs(study, specs, self.threads))

    def close(self) -> None:
        pass


class DaskEngine:
    """Runs on dask.distributed: the cluster at ``address``, else a LocalCluster.

    ``chunk``: runs per task (a task is one batch call on one worker thread).
    """

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2, chunk: int = 8,
                 timeout: float = 3.0):
        from distributed import Client, LocalCluster

        self.chunk = max(1, int(chunk))
        self.cluster = None
        if address is None:
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=timeout)
            except (OSError, TimeoutError, ValueError) as exc:
                raise EngineError(f"cannot reach the Dask scheduler at {address!r} "
                                  f"({type(exc).__name__}: {exc})") from None
        self.address = address or self.cluster.scheduler_address

    def evaluate(self, study: Study, specs: Sequence[RunSpec], on_chunk=None
                 ) -> dict[int, dict]:
        """Metrics by run id; ``on_chunk(engine, done)`` is called after each chunk."""
        from distributed import as_completed

        chunks = [list(specs[i:i + self.chunk]) for i in range(0, len(specs), self.chunk)]
        futures = [self.client.submit(evaluate_runs, study, chunk, 1, pure=False)
                   for chunk in chunks]
        results: dict[int, dict] = {}
        for future in as_completed(futures):
            for run_id, metrics in future.result():
                results.setdefault(run_id, metrics)
            if on_chunk is not None:
                on_chunk(self, len(results))
        missing = [s.id for s in specs if s.id not in results]
        if missing:
            raise EngineError(f"runs lost on the cluster: {missing[:10]}")
        return results

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_engine(scheduler: str | None = None, dask: bool = False, threads: int | None = None,
                workers: int = 2):
    """`DaskEngine` at ``scheduler`` (or a LocalCluster if ``dask``), else `LocalEngine`."""
    if scheduler:
        return DaskEngine(scheduler)
    if dask:
        return DaskEngine(None, workers=workers)
    return LocalEngine(threads)
