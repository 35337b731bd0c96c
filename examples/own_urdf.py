"""Your own arm from a published URDF: derive, a default experiment, the closed loop.

The same steps as the README's five commands, from Python: derive the URDF into a folder
of your own (``python -m derive --spec``), write the robot's default experiment and its
gains (the first guess from the sampled closed loop, or shipped tuned gains where they
fit), run it on the simulated plant and print the verdict.

    python examples/own_urdf.py [--urdf FILE] [--out DIR]

Without ``--urdf`` it takes the vendored UR5 file of ``tests/data/urdf/``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from cso_codegen import load_experiment, load_robot, run_closed_loop
from cso_codegen.runtime.experiment.default_experiment import write_default_experiment

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--urdf", type=Path, default=ROOT / "tests/data/urdf/ur5_robot.urdf",
                        help="a URDF file, or the TOML wrapper of one")
    parser.add_argument("--out", type=Path, help="working folder (default: a temporary one)")
    args = parser.parse_args(argv)
    work = args.out or Path(tempfile.mkdtemp(prefix="cso_own_urdf_"))
    generated = work / "generated"

    # 1. derive: SymPy model -> CasADi -> C, into our own folder (prints every decision)
    subprocess.run([sys.executable, "-m", "derive", "--spec", str(args.urdf),
                    "--out", str(generated)], check=True)
    name = next(p.name for p in generated.iterdir() if (p / "manifest.json").is_file())
    # the runtime looks in $CSO_GENERATED_DIR first, then ./generated and the package's
    os.environ["CSO_GENERATED_DIR"] = str(generated)
    robot = load_robot(name)
    print(f"derived {name}: {robot.dof} joints, task "
          f"{[c['name'] for c in robot.manifest['task_coordinates']]}")

    # 2. the default experiment and its gains, as editable TOML
    experiment_file, gains_file = write_default_experiment(robot, work)
    print(f"wrote {experiment_file.name} and {gains_file.name} in {work}")
    print(f"gains: {gains_file.read_text().splitlines()[0]}")

    # 3. the closed loop on the simulated plant
    result = run_closed_loop(load_experiment(experiment_file), robot=robot)
    m = result.metrics
    late = m["tracking_error"]["max_abs_after_settle"]
    units = m["units"]["task"]
    shown = ", ".join(f"{e * 1e3:.2f} mm" if u == "m" else f"{math.degrees(e):.2f} deg"
                      for e, u in zip(late, units))
    print(f"max |error| after {m['settle_time']:g} s: {shown}")
    saturated = m["input"]["saturation_count"]
    worst_tv = max(m["input"]["total_variation_per_second"])
    print(f"saturated samples: {saturated}; largest input variation {worst_tv:.1f} V/s")
    # the first guess's bar: within 5 mm / 2 deg after settling, no saturation
    ok = saturated == 0 and all(e < (5e-3 if u == "m" else math.radians(2.0))
                                for e, u in zip(late, units))
    print("first-time bar (5 mm / 2 deg, no saturation):", "met" if ok else "NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
