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
- ``dask_2_workers``: the same runs on an in-process 2-worker LocalCluster, 8 runs per
  task. The cluster is started and warmed first, and that is not counted.

``batch_runs_per_cpu_second`` is the 1-core batch rate per CPU-second of this process,
not per wall-clock second. It is what one core does when nobody else uses it.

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
    from ..studies.engine import DaskEngine, LocalEngine, Study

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
    engine = DaskEngine(None, workers=2, chunk=8)
    try:
        engine.evaluate(study, specs[:16])  # workers load the loop from the cache
        dask = _rate(lambda: engine.evaluate(study, specs), runs, repeats)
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
