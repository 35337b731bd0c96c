"""Tuning the gains of an arm: a short `tune` run, then the tuned gains in the loop.

`tune` searches the paper's gain structure by CMA-ES over eight perturbed plants, from the
first guess, holding every run's input variation to the motor's budget, and judges the
result on a trajectory and nine plants it never tuned on. This example cuts the budget so
that it runs in seconds; the default budget (no ``--budget``) is what meets the goal
(docs/TUNING.md has the table).

    python examples/tuning.py [--robot NAME] [--budget N] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

from cso_codegen import load_gains, run_closed_loop
from cso_codegen.studies import tune
from cso_codegen.studies.plan import seed_gains, study_experiment


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="two_link_planar")
    parser.add_argument("--budget", type=int, default=48, help="gain sets to try")
    parser.add_argument("--out", type=Path, help="results folder (default: a temporary one)")
    args = parser.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="cso_tuning_"))

    # the command line's tune, called in-process: writes gains.toml, evaluations.json, …
    status = tune.main(["--robot", args.robot, "--budget", str(args.budget), "--popsize", "8",
                        "--threads", "1", "--no-progress", "--out", str(out), "--force"])
    if status not in (0, 1):  # 1: the goal's verdict is "not met"
        return status
    evaluations = json.loads((out / "evaluations.json").read_text())
    print(f"{len(evaluations['evaluations'])} gain sets tried; results in {out}")
    print(f"Pareto front (accuracy against smoothness): "
          f"{len(evaluations.get('pareto', []))} gain files in {out / 'pareto'}")

    # the tuned gains in the nominal loop, through the API
    from cso_codegen import load_robot

    robot = load_robot(args.robot)
    experiment = study_experiment(robot, None)     # the experiment tune ran on
    start, origin = seed_gains(robot, experiment)  # where the search started
    print(f"start: {origin}")
    for label, gains in (("start", start), ("tuned", load_gains(out / "gains.toml"))):
        m = run_closed_loop(experiment, robot=robot, gains=gains).metrics
        late = m["tracking_error"]["max_abs_after_settle"]
        shown = ", ".join(f"{e * 1e3:.2f} mm" if u == "m" else f"{math.degrees(e):.2f} deg"
                          for e, u in zip(late, m["units"]["task"]))
        print(f"{label:>5s}: max error after settling {shown}; in band "
              f"{m['tracking_error']['share_all_inside_band']:.1%}; largest TV "
              f"{max(m['input']['total_variation_per_second']):.1f} V/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
