"""The plant sub-step study behind plant.py: `python -m cso_codegen.bench.plant_convergence`.

Two tables, printed, and the same numbers as JSON (``--json FILE``):

- **one sample**: the closed loop is run once at ``--reference`` sub-steps (default 40),
  then every one of its 16,001 samples is restarted from that run's state and input
  and taken with fewer sub-steps. The result is compared with the same sample at
  ``--fine`` sub-steps (default 640): the largest |Δq| in encoder counts, the largest
  |Δq̇|, and in how many samples the encoder reading differs. This is the plant's own
  error, free of the loop's amplification.
- **metrics**: the whole experiment at each sub-step count, with its metrics (max error
  after 2 s, RMS, share in band, input total variation) next to the reference's.
  The closed loop amplifies tiny differences (a flipped encoder count, a joint that
  sticks one sample later), so these move by loop noise, not by plant error.

Slow on purpose (CasADi's virtual machine for the batched samples): about a minute.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

import numpy as np

from ..runtime.experiment.definition import paper_experiment
from ..runtime.load.loader import load_robot
from ..runtime.loop.closed_loop import prepare_closed_loop, run_closed_loop
from ..runtime.loop.plant import Plant

COUNTS = (1, 2, 5, 10, 20)


def _batched_samples(plant: Plant, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """x⁺ of every row of X = [q, q̇] under the row of U, one sample each."""
    mapped = plant.graph.map(X.shape[0])
    x_next, _ = mapped(X.T, U.T, np.tile(plant.parameters, (X.shape[0], 1)).T)
    return np.asarray(x_next).T


def one_sample(robot, experiment, reference: int, fine: int, counts=COUNTS) -> list[dict]:
    n = robot.dof
    run = prepare_closed_loop(replace(experiment, substeps=reference), robot=robot)
    out = run.loop(run.X0, run.t, run.P)
    X, U = out[:, :2 * n], out[:, 3 * n:4 * n]

    def plant(substeps):
        p = Plant(robot, coulomb=experiment.coulomb, substeps=substeps,
                  dt=experiment.sample_period, quantize=experiment.quantize, backend="vm")
        p.reset(X[0, :n])
        return p

    best = _batched_samples(plant(fine), X, U)
    resolution = plant(1).resolution
    rows = []
    for s in counts:
        got = _batched_samples(plant(s), X, U)
        counts_off = np.abs(got[:, :n] - best[:, :n]) / resolution
        off = np.rint(got[:, :n] / resolution) != np.rint(best[:, :n] / resolution)
        rows.append({"substeps": s, "max_dq_counts": counts_off.max(axis=0).tolist(),
                     "max_dqd": np.abs(got[:, n:] - best[:, n:]).max(axis=0).tolist(),
                     "readings_off": int(off.any(axis=1).sum())})
    return rows


def _summary(metrics: dict, angle_mask) -> dict:
    scale = np.where(angle_mask, np.degrees(1.0), 1e3)  # mm and degrees
    e = metrics["tracking_error"]
    return {"max_after_settle": (np.array(e["max_abs_after_settle"]) * scale).tolist(),
            "rms": (np.array(e["rms"]) * scale).tolist(),
            "share_in_band": e["share_all_inside_band"],
            "tv_per_second": metrics["input"]["total_variation_per_second"]}


def metrics(robot, experiment, reference: int, counts=COUNTS) -> list[dict]:
    from ..runtime.experiment.task import task_angle_mask

    mask = task_angle_mask(robot.manifest)
    rows = []
    for s in (*counts, reference):
        result = run_closed_loop(replace(experiment, substeps=s), robot=robot)
        rows.append({"substeps": s, **_summary(result.metrics, mask)})
    return rows


def _print(samples: list[dict], runs: list[dict], fine: int) -> None:
    print(f"one sample against {fine} sub-steps")
    print("sub-steps  max|dq| [counts]           max|dqd| [rad/s]                readings off")
    for r in samples:
        dq = "  ".join(f"{v:7.4f}" for v in r["max_dq_counts"])
        dv = "  ".join(f"{v:8.1e}" for v in r["max_dqd"])
        print(f"{r['substeps']:9d}  {dq}   {dv}   {r['readings_off']:6d}")
    print("\nthe experiment's metrics")
    print("sub-steps  max after 2 s [mm mm deg]  RMS [mm mm deg]          in band   TV [V/s]")
    for r in runs:
        late = " ".join(f"{v:6.3f}" for v in r["max_after_settle"])
        rms = " ".join(f"{v:6.3f}" for v in r["rms"])
        tv = " ".join(f"{v:5.2f}" for v in r["tv_per_second"])
        print(f"{r['substeps']:9d}  {late}      {rms}   {100 * r['share_in_band']:7.3f}   {tv}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cso_codegen.bench.plant_convergence",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=int, default=40)
    parser.add_argument("--fine", type=int, default=640)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    experiment = paper_experiment()
    robot = load_robot(experiment.robot)
    samples = one_sample(robot, experiment, args.reference, args.fine)
    runs = metrics(robot, experiment, args.reference)
    _print(samples, runs, args.fine)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"one_sample": samples, "metrics": runs, "fine": args.fine,
                       "reference": args.reference}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
