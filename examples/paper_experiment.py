"""The paper's experiment through the Python API (Arteaga et al. 2006, Section 4).

Loads the generated CRS A465 planar arm, closes the loop of the paper's experiment on the
simulated plant with the paper's gains, and prints what the paper claims beside what the
simulation gives: every task error inside ±1 mm / ±0.5° after the first seconds, with a
smooth input.

    python examples/paper_experiment.py [--figures DIR]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from cso_codegen import load_robot, paper_experiment, run_closed_loop


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", help="also write Figs. 3-5 into this folder")
    args = parser.parse_args(argv)

    experiment = paper_experiment()                 # the shipped experiment file
    robot = load_robot(experiment.robot)            # numpy callables over the generated C
    q0 = np.radians([90.0, -90.0, 0.0])
    print(f"robot {robot.name}: {robot.dof} joints, x(q0) = f(q0) = {robot.fk(q0).round(4)}")

    result = run_closed_loop(experiment, robot=robot)   # the whole loop in one compiled call
    m = result.metrics
    late = m["tracking_error"]["max_abs_after_settle"]
    scale = [1e3 if unit == "m" else 180.0 / math.pi for unit in m["units"]["task"]]
    shown = ", ".join(f"{e * s:.2f} {'mm' if s > 100 else 'deg'}" for e, s in zip(late, scale))
    print(f"max |error| after {m['settle_time']:g} s: {shown}")
    print(f"share of the run inside the band: {m['tracking_error']['share_all_inside_band']:.1%}")
    tv = m["input"]["total_variation_per_second"]
    print(f"input variation per joint: {', '.join(f'{v:.1f}' for v in tv)} V/s; "
          f"saturated samples: {m['input']['saturation_count']}")
    inside = all(e < b for e, b in zip(late, m["band"]))
    print("paper's claim (inside 1 mm / 0.5 deg after settling):", "holds" if inside else "FAILS")

    if args.figures:
        from cso_codegen.runtime.show.plots import paper_figures

        for path in paper_figures(result, args.figures):
            print(f"wrote {path}")
    return 0 if inside else 1


if __name__ == "__main__":
    raise SystemExit(main())
