"""How fast the closed loop runs: `run()` for `python -m cso_codegen bench`.

The paper's 16 s experiment (16,001 samples; the shipped plant: RK4 sub-steps, exact
stick-slip Coulomb friction, encoder quantisation), timed two ways:

- ``compiled``: the whole loop as one generated function iterated by a C loop
  (runtime/loop/closed_loop.py), one ctypes call. The one-time build (graph, C generation,
  gcc, load) is timed apart, into an empty cache. ``end_to_end_ms`` is `run_closed_loop`:
  setup, the call, the series and the metrics;
- ``python``: the plain loop over `ControlObserver.step` and `Plant.step` (both on
  their compiled backends through ctypes), as a user with their own plant or hardware
  writes it. ``end_to_end_ms`` is `run_experiment`: the same loop plus recording every
  series, and the metrics.

Times are medians of ``repeats`` runs in this process. ``ratio`` is python / compiled.
``by_substeps`` repeats the two loops with other plant sub-step counts. The plant's
arithmetic (5 forward-dynamics evaluations, 4 of them RK4 stages, and a stick-slip solve
per sub-step) is most of the compiled loop; the plant.py docstring shows that the
experiment needs one sub-step (``python -m cso_codegen.bench.plant_convergence``).

Prints nothing; returns a dict.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from dataclasses import replace

import numpy as np

from ..runtime.experiment.definition import Experiment, initial_joints, paper_experiment
from ..runtime.load.compiled import ENV_CACHE, compiler
from ..runtime.load.loader import load_robot
from ..runtime.loop.closed_loop import ClosedLoop, prepare_closed_loop, run_closed_loop
from ..runtime.loop.control_observer import ControlObserver
from ..runtime.loop.plant import Plant
from ..runtime.loop.run import experiment_plant, run_experiment

TARGETS_MS = {"compiled": 10.0, "python": 100.0}  # the goals for the 16 s run
SUBSTEPS = (1, 2, 5, 10)  # with the experiment's own


def _median_ms(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(samples)


def _python_loop(experiment: Experiment, robot, plant: Plant):
    """The user's loop: measure, ControlObserver.step, Plant.step, nothing recorded."""
    T = experiment.sample_period
    count = experiment.samples + 1
    times = np.arange(count) * T
    x_d, xd_dot, xd_ddot = experiment.trajectory.sample(times)
    references = list(zip(x_d, xd_dot, xd_ddot))
    t = times.tolist()
    controller = ControlObserver(robot, experiment.gains(), T, experiment.observer_start)
    q0 = initial_joints(robot, experiment.initial_pose, experiment.joint_guess)

    def loop():
        plant.reset(q0)
        controller.reset(plant.measure(), references[0])
        for k in range(count):
            plant.step(controller.step(t[k], plant.measure(), references[k]))

    return loop


def _engines(experiment: Experiment, robot, repeats: int) -> dict:
    count = experiment.samples + 1
    run = prepare_closed_loop(experiment, robot=robot, backend="compiled")
    compiled_ms = _median_ms(lambda: run.loop(run.X0, run.t, run.P), repeats)
    plant = experiment_plant(experiment, robot)
    python_ms = _median_ms(_python_loop(experiment, robot, plant), repeats)
    return {
        "substeps": experiment.substeps,
        "compiled_ms": compiled_ms,
        "python_ms": python_ms,
        "ratio": python_ms / compiled_ms,
        "compiled_us_per_sample": 1e3 * compiled_ms / count,
        "python_us_per_sample": 1e3 * python_ms / count,
    }


def _cold_build_s(experiment: Experiment, robot) -> float:
    """Seconds to build the loop (graph, C, gcc, load) with an empty compile cache."""
    saved = os.environ.get(ENV_CACHE)
    try:
        with tempfile.TemporaryDirectory() as cache:
            os.environ[ENV_CACHE] = cache
            t0 = time.perf_counter()
            ClosedLoop(robot, experiment_plant(experiment, robot, backend="vm"),
                       backend="compiled")
            return time.perf_counter() - t0
    finally:
        if saved is None:
            os.environ.pop(ENV_CACHE, None)
        else:
            os.environ[ENV_CACHE] = saved


def run(repeats: int = 5) -> dict:
    if compiler() is None:
        return {"skipped": "no C compiler"}
    experiment = paper_experiment()
    robot = load_robot(experiment.robot, backend="compiled")
    count = experiment.samples + 1
    build_s = _cold_build_s(experiment, robot)
    main = _engines(experiment, robot, repeats)
    plant = experiment_plant(experiment, robot)
    end_to_end = {
        "compiled_ms": _median_ms(lambda: run_closed_loop(experiment, robot=robot), repeats),
        "python_ms": _median_ms(lambda: run_experiment(experiment, robot=robot, plant=plant),
                                repeats),
    }
    end_to_end["ratio"] = end_to_end["python_ms"] / end_to_end["compiled_ms"]
    by_substeps = sorted([_engines(replace(experiment, substeps=s), robot, repeats)
                          for s in SUBSTEPS if s != experiment.substeps] + [main],
                         key=lambda row: row["substeps"])
    # The compiled loop's cost per plant sub-step (per sample), from the fewest and most.
    fewest, most = by_substeps[0], by_substeps[-1]
    per_substep_ns = (1e6 * (most["compiled_ms"] - fewest["compiled_ms"]) / count
                      / (most["substeps"] - fewest["substeps"]))
    return {
        "experiment": {"duration_s": experiment.duration, "samples": count,
                       "substeps": experiment.substeps, "coulomb": experiment.coulomb,
                       "quantize": experiment.quantize},
        "repeats": repeats,
        **main,
        "compiled_build_s": build_s,
        "end_to_end": end_to_end,
        "targets_ms": TARGETS_MS,
        "meets_targets": {"compiled": main["compiled_ms"] < TARGETS_MS["compiled"],
                          "python": main["python_ms"] < TARGETS_MS["python"]},
        "compiled_ns_per_plant_substep": per_substep_ns,
        "by_substeps": by_substeps,
    }
