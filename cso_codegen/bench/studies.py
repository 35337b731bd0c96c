"""Throughput of the studies: `run()` for `python -m cso_codegen bench`.

Closed-loop runs per second of the paper's 16 s experiment (16,001 samples, the shipped
plant). Every run has other gains (K_p from ×0.6 to ×1.6) and another plant (Coulomb
and viscous friction ×0.5…×2; a payload would add its terms to the loop, about 25 %
more work per sample). Timed four ways:

- ``python_api``: one `run_closed_loop` per run (setup, the compiled loop, every series,
  the metrics), as a user's own script does it;
- ``batch_1_core`` / ``batch_2_cores``: the batch path (runtime/loop/batch.py) through the
  local engine, 1 and 2 threads. It includes the per-run setup (q(0), controller
  reset, P) and the metrics. The sample function runs as vector C, eight runs at a time
  with AVX-512, four with AVX2, two without (``batch_unit``: "avx512", "avx2",
  "generic", or "scalar" where the vector C could not be written);
- ``dask_2_workers``: the same runs on an in-process 2-worker LocalCluster, the
  engine's own chunks (`chunk_size`: 32 runs per task for 64 runs on 2 workers). The
  cluster is started and the study prepared on it first (robot loaded, loops built), and
  that is not counted.

``batch_runs_per_cpu_second`` is the 1-core batch rate per CPU-second of this process,
not per wall-clock second. It is what one core does when nobody else uses it.

``runs_per_cpu_second`` compares the local 2-thread path and Dask by CPU, not wall
clock (a shared machine stretches the wall clock, not the CPU seconds much). Measured
in turn, local then Dask, ``cpu_repeats`` times (at least 5), medians:

- ``batch_2_cores``: the CPU seconds of this process (every thread) over one
  `LocalEngine(2).evaluate`;
- ``dask_2_workers``: the CPU seconds, over one `DaskEngine.evaluate`, of both worker
  processes (every thread: the task, the worker's event loop, its heartbeats) plus
  this process's (the client, and the scheduler and the nannies, which a LocalCluster
  runs in this process's event loop). Everything the cluster spent on the call;
- ``dask_tasks_only``: the CPU seconds of the tasks' own threads (`evaluate_chunk`),
  i.e. without anything Dask does around them.

``dask_cpu_ratio`` is ``dask_2_workers`` over ``batch_2_cores``; the goal is
``dask_cpu_goal`` (0.85). ``dask_cpu_s`` splits the Dask CPU seconds (medians).

Medians of ``repeats``. Since the machine may be shared, ``load_average`` is recorded
beside the numbers. ``python -m cso_codegen.bench.studies [--json FILE]`` runs this section alone.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from ..runtime.load.compiled import compiler

GOAL_RUNS_PER_S = 200.0
DASK_CPU_GOAL = 0.85  # Dask runs per CPU-second over the local 2-thread path's


def _process_cpu() -> float:
    """CPU seconds (user + system, every thread) of the process that calls it."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def cpu_rates(study, specs, engine, repeats: int) -> dict:
    """Runs per CPU-second of `LocalEngine(2)` and of ``engine`` (a `DaskEngine` on a
    LocalCluster), measured in turn (module docstring); the CPU seconds of Dask split."""
    from ..studies.engine import LocalEngine

    local, dask, tasks, workers, here = [], [], [], [], []
    for _ in range(repeats):
        t0 = _process_cpu()
        LocalEngine(2).evaluate(study, specs)
        local.append(_process_cpu() - t0)
        before = engine.client.run(_process_cpu)
        task0, t0 = getattr(engine, "task_cpu_s", 0.0), _process_cpu()
        engine.evaluate(study, specs)
        here.append(_process_cpu() - t0)
        tasks.append(getattr(engine, "task_cpu_s", 0.0) - task0)
        after = engine.client.run(_process_cpu)
        workers.append(sum(after[w] - before[w] for w in after if w in before))
        dask.append(workers[-1] + here[-1])
    runs = len(specs)
    rates = {"batch_2_cores": runs / statistics.median(local),
             "dask_2_workers": runs / statistics.median(dask),
             "dask_tasks_only": (runs / statistics.median(tasks)
                                 if statistics.median(tasks) > 0 else None)}
    return {"runs_per_cpu_second": rates,
            "dask_cpu_s": {"worker_processes": statistics.median(workers),
                           "of_which_tasks": statistics.median(tasks),
                           "client_scheduler_nannies": statistics.median(here),
                           "local_2_threads": statistics.median(local)},
            "dask_cpu_ratio": rates["dask_2_workers"] / rates["batch_2_cores"],
            "dask_cpu_goal": DASK_CPU_GOAL}


def _specs(count: int):
    from ..runtime.experiment.gains import paper_gains
    from ..runtime.experiment.scenarios import Scenario
    from ..runtime.load.artifacts import find_artifacts
    from ..studies.engine import RunSpec

    base = paper_gains().vector(3, find_artifacts("a465_planar").manifest["controller"]
                                ["gain_layout"])
    specs = []
    for i in range(count):
        vector = base.copy()
        vector[:3] *= 0.6 + i / max(count - 1, 1)
        specs.append(RunSpec(i, tuple(vector), Scenario(
            f"run{i}", coulomb_scale=0.5 + 1.5 * (i % 7) / 6,
            viscous_scale=0.5 + 1.5 * (i % 5) / 4)))
    return specs


def _rate(fn, count: int, repeats: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return count / statistics.median(times)


def run(repeats: int = 3, runs: int = 64) -> dict:
    if compiler() is None:
        return {"skipped": "no C compiler"}
    from ..runtime.experiment.definition import paper_experiment
    from ..runtime.load.loader import load_robot
    from ..runtime.loop.batch import batch_loop
    from ..runtime.loop.closed_loop import run_closed_loop
    from ..studies.engine import DaskEngine, LocalEngine, Study, chunk_size

    experiment = paper_experiment()
    study = Study(experiment.robot, experiment)
    specs = _specs(runs)
    robot = load_robot(experiment.robot, backend="compiled")
    LocalEngine(1).evaluate(study, specs[:2])  # build the batch loop once
    gains = experiment.gains()
    few = 8
    python_api = _rate(lambda: [run_closed_loop(experiment, robot=robot,
                                                gains=replace(gains, Kp=8.0 + i))
                                for i in range(few)], few, repeats)
    one = _rate(lambda: LocalEngine(1).evaluate(study, specs), runs, repeats)
    two = _rate(lambda: LocalEngine(2).evaluate(study, specs), runs, repeats)
    # Runs per CPU-second of this process: what one core does when it is not shared.
    cpu = _rate(lambda: LocalEngine(1).evaluate(study, specs), runs, repeats,
                time.process_time)
    engine = DaskEngine(None, workers=2)
    try:
        engine.prepare(study, specs)  # workers load the robot and the loop, once
        engine.evaluate(study, specs[:16])
        dask = _rate(lambda: engine.evaluate(study, specs), runs, repeats)
        by_cpu = cpu_rates(study, specs, engine, max(repeats, 5))
        dask_chunk = engine.chunk or chunk_size(runs, engine.slots())
    finally:
        engine.close()
    rates = {"python_api": python_api, "batch_1_core": one, "batch_2_cores": two,
             "dask_2_workers": dask}
    return {
        "experiment": {"duration_s": experiment.duration, "samples": experiment.samples + 1},
        "runs": runs, "repeats": repeats, "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "runs_per_s": rates,
        "ms_per_run": {k: 1e3 / v for k, v in rates.items()},
        "batch_runs_per_cpu_second": cpu,
        **by_cpu,
        "cpu_repeats": max(repeats, 5),
        "meets_dask_cpu_goal": by_cpu["dask_cpu_ratio"] >= DASK_CPU_GOAL,
        "dask_runs_per_task": dask_chunk,
        "batch_unit": batch_loop(robot, experiment.sample_period, experiment.substeps,
                                 experiment.quantize, payload=False).unit,
        "goal_runs_per_s": GOAL_RUNS_PER_S,
        "meets_goal": two >= GOAL_RUNS_PER_S,
        "speedup_batch_2_cores_over_python_api": two / python_api,
    }


def table(r: dict) -> list[str]:
    e = r["experiment"]
    lines = [f"studies: runs/s of the paper's experiment ({e['duration_s']:g} s, "
             f"{e['samples']} samples), {r['runs']} runs with other gains and plants, "
             f"median of {r['repeats']}; load average {r['load_average'][0]:.1f} on "
             f"{r['cpus']} cores",
             f"  {'path':<16s} {'runs/s':>8s} {'ms/run':>8s}"]
    for name, rate in r["runs_per_s"].items():
        lines.append(f"  {name:<16s} {rate:8.1f} {r['ms_per_run'][name]:8.2f}")
    lines.append(f"  batch path per CPU-second of one core: {r['batch_runs_per_cpu_second']:.1f} "
                 f"runs, {r.get('batch_unit', '?')} unit (wall-clock rates above are of a "
                 f"shared machine)")
    lines.append(f"  goal >= {r['goal_runs_per_s']:g} runs/s on 2 cores: "
                 f"{'met' if r['meets_goal'] else 'NOT met'}")
    if "runs_per_cpu_second" in r:
        cpu, split = r["runs_per_cpu_second"], r["dask_cpu_s"]
        lines.append(f"  runs per CPU-second (every thread of the processes involved, "
                     f"median of {r.get('cpu_repeats', r['repeats'])}, local and Dask in "
                     f"turn):")
        for name, rate in cpu.items():
            lines.append(f"  {name:<16s} {rate:8.1f}" if rate is not None
                         else f"  {name:<16s}        -")
        lines.append(f"  Dask CPU per call: workers {split['worker_processes']:.3f} s "
                     f"(tasks {split['of_which_tasks']:.3f} s) + client, scheduler and "
                     f"nannies {split['client_scheduler_nannies']:.3f} s; "
                     f"{r.get('dask_runs_per_task', '?')} runs per task")
        lines.append(f"  Dask / local runs per CPU-second: {r['dask_cpu_ratio']:.2f}, goal >= "
                     f"{r['dask_cpu_goal']:g}: "
                     f"{'met' if r['meets_dask_cpu_goal'] else 'NOT met'}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """`python -m cso_codegen.bench.studies [--json FILE]`: this section alone."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m cso_codegen.bench.studies",
                                     description="Closed-loop runs per second of the "
                                                 "studies (one section of the bench).")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the results")
    args = parser.parse_args(argv)
    result = run()
    print("\n".join(table(result)) if "skipped" not in result else result)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
