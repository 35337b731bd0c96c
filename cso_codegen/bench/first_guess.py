"""The first guess on published arms: each arm's default experiment before any tuning.

For each published arm vendored in tests/data/urdf/ (unedited URDFs and their TOML
wrappers; NOTICE there names source and licence) and for the shipped robots: the derive
time (`derive.__main__.generate` in this process, then `write_tree` into a temporary
folder; one arm after another in one process, so the first also pays the imports), the
first guess of `runtime/experiment/first_guess.py` (λ, the rule that bound it, κ,
the mode spread of diag(H) H⁻¹), and its default experiment
(`runtime.experiment.default_experiment`,
what `simulate --robot NAME` runs) on the nominal plant through the batch loop: the
largest error after the settle time per task coordinate (mm, °), the share of samples
with every coordinate inside the band, the saturation count and each joint's input total
variation per second (V/s). The paper's arm ``a465_planar`` runs the paper's experiment
with the paper's gains (the anchor), not the first guess.

The published arms stay out of the tuning of the rule: the rule is not changed for
them, and nothing is tuned here. The bar (the issue's, for a guess before any tuning):
every run finite, no saturation, every coordinate within 5 mm / 2° after settling.

``python -m cso_codegen.bench.first_guess [--json FILE] [--threads N] [--robot NAME ...]``
prints one table and writes cso_codegen/bench/data/first_guess.json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[2] / "tests" / "data" / "urdf"
JSON = Path(__file__).resolve().parent / "data" / "first_guess.json"
#: published arm (robot name) -> description file in DATA; none of them is used to set
#: the rule's constants
PUBLISHED = {
    "ur3": "ur3_robot.urdf",
    "ur10": "ur10_robot.urdf",
    "kinova": "kinova.urdf",
    "talos_left_arm": "talos_left_arm.toml",
    "centauro_arm": "centauro_arm.toml",
    "romeo_left_arm": "romeo_left_arm.toml",
    "simple_humanoid_left_arm": "simple_humanoid_left_arm.toml",
    "g1_left_arm": "g1_left_arm.toml",
    # tried, and the first guess does not meet the bar on them (kept to show it)
    "z1": "z1.toml",
    "xarm6": "xarm6_robot.urdf",
    "xarm7": "xarm7.toml",
    "kuka_iiwa": "kuka_iiwa.toml",
    "baxter_left_arm": "baxter_left_arm.toml",
}
#: the arms on which the first guess meets the bar (tests/test_published_first_guess.py)
MEETS_BAR = ("ur3", "ur10", "kinova", "talos_left_arm", "centauro_arm", "romeo_left_arm",
             "simple_humanoid_left_arm", "g1_left_arm")
#: shipped robots (generated/); a465_planar runs the paper's gains
SHIPPED = ("a465", "rrp_arm", "two_link_planar", "a465_planar")
#: the bar for a first guess, after the settle time
MAX_POSITION_ERROR = 5e-3  # m
MAX_ANGLE_ERROR = math.radians(2.0)  # rad


def derive(names, out: Path) -> dict[str, float]:
    """Derive the published arms ``names`` into ``out``, one at a time; seconds per arm
    (load, derivation, emission and writing)."""
    from cso_codegen.codegen.tree import write_tree
    from derive.__main__ import _Clock, generate

    seconds = {}
    for name in names:
        t0 = time.perf_counter()
        write_tree(out, generate([DATA / PUBLISHED[name]], _Clock(quiet=True)))
        seconds[name] = time.perf_counter() - t0
    return seconds


def first_guess_run(name: str, threads: int = 2) -> dict:
    """The default experiment of generated robot ``name`` with its first guess (the
    paper's experiment and gains for ``a465_planar``) on the nominal plant."""
    from cso_codegen.runtime.experiment.default_experiment import build_default_experiment
    from cso_codegen.runtime.experiment.gains import Gains
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.runtime.experiment.task import task_angle_mask
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from cso_codegen.studies.engine import RunSpec, Study, evaluate_runs

    robot = load_robot(name, backend="compiled")
    experiment = plan.study_experiment(robot, None)
    row: dict = {"robot": name, "dof": robot.dof}
    if experiment.source.startswith("<default"):
        guess = build_default_experiment(robot).guess
        gains = Gains(**guess.gains, source="<model-based first guess>")
        e_min, e_max = guess.mode_spread
        row.update({"gains": "first guess", "lambda": guess.bandwidth,
                    "bound_by": guess.bound_by, "kappa": guess.kappa,
                    "mode_spread": [e_min, e_max]})
    else:
        gains, source = plan.seed_gains(robot, experiment)
        row.update({"gains": source, "lambda": None, "bound_by": None})
    vector = gains.vector(robot.dof, robot.manifest["controller"]["gain_layout"])
    mask = task_angle_mask(robot.manifest)
    t0 = time.perf_counter()
    (_, metrics), = evaluate_runs(Study(name, experiment),
                                  [RunSpec(0, tuple(vector), Scenario("nominal"))], threads)
    row["run_seconds"] = time.perf_counter() - t0
    row["settle_time"] = experiment.settle_time
    row["duration"] = experiment.duration
    row["task"] = ["angle" if a else "position" for a in mask]
    row["ok"] = bool(metrics.get("ok"))
    if not row["ok"]:
        row["reason"] = metrics.get("reason")
        row["meets_bar"] = False
        return row
    error = np.asarray(metrics["tracking_error"]["max_abs_after_settle"], dtype=float)
    limit = np.where(mask, MAX_ANGLE_ERROR, MAX_POSITION_ERROR)
    row["max_error_after_settle"] = np.where(mask, np.degrees(error), error * 1e3).tolist()
    row["max_error_units"] = ["deg" if a else "mm" for a in mask]
    row["share_inside_band"] = metrics["tracking_error"]["share_all_inside_band"]
    row["saturation_count"] = metrics["input"]["saturation_count"]
    row["tv_per_second"] = metrics["input"]["total_variation_per_second"]
    row["u_min"], row["u_max"] = metrics["input"]["min"], metrics["input"]["max"]
    row["finite"] = bool(np.all(np.isfinite(error)))
    row["meets_bar"] = bool(row["finite"] and row["saturation_count"] == 0
                            and np.all(error <= limit))
    return row


def _fmt(values, digits=2) -> str:
    return " ".join(f"{v:.{digits}f}" for v in values)


def table(rows: list[dict]) -> str:
    head = (f"{'robot':<26s}{'dof':>4s}{'derive s':>9s}  {'lambda':>7s} {'bound by':<9s}"
            f"{'max error t>=settle [mm ... / deg ...]':<44s}{'in band':>8s}{'sat':>6s}  "
            f"{'TV per joint [V/s]':<s}  bar")
    lines = [head, "-" * len(head)]
    for r in rows:
        derive_s = f"{r['derive_seconds']:.1f}" if r.get("derive_seconds") else "-"
        lam = f"{r['lambda']:.3g}" if r.get("lambda") else "paper"
        bound = r.get("bound_by") or "-"
        if not r["ok"]:
            lines.append(f"{r['robot']:<26s}{r['dof']:>4d}{derive_s:>9s}  {lam:>7s} "
                         f"{bound:<9s}FAILED: {r.get('reason')}")
            continue
        lines.append(f"{r['robot']:<26s}{r['dof']:>4d}{derive_s:>9s}  {lam:>7s} {bound:<9s}"
                     f"{_fmt(r['max_error_after_settle']):<44s}"
                     f"{100 * r['share_inside_band']:>7.1f}%{r['saturation_count']:>6d}  "
                     f"{_fmt(r['tv_per_second'], 1)}  "
                     f"{'met' if r['meets_bar'] else 'NOT MET'}")
    return "\n".join(lines)


def run(names=None, threads: int = 2) -> dict:
    """Derive the published arms into a temporary folder and run every default
    experiment; the JSON document."""
    from cso_codegen.runtime.load.artifacts import ENV_GENERATED

    names = list(names or [*PUBLISHED, *SHIPPED])
    published = [n for n in names if n in PUBLISHED]
    rows = []
    saved = os.environ.get(ENV_GENERATED)
    with tempfile.TemporaryDirectory(prefix="first-guess-") as tmp:
        out = Path(tmp)
        seconds = derive(published, out)
        os.environ[ENV_GENERATED] = str(out)
        try:
            for name in names:
                row = first_guess_run(name, threads)
                row["derive_seconds"] = seconds.get(name)
                row["spec"] = PUBLISHED.get(name, f"generated/{name} (shipped)")
                rows.append(row)
                print(f"  {name}: {'met' if row['meets_bar'] else 'NOT MET'} "
                      f"({row['run_seconds']:.1f} s)", file=sys.stderr, flush=True)
        finally:
            if saved is None:
                os.environ.pop(ENV_GENERATED, None)
            else:
                os.environ[ENV_GENERATED] = saved
    return {"bar": {"max_position_error_mm": MAX_POSITION_ERROR * 1e3,
                    "max_angle_error_deg": math.degrees(MAX_ANGLE_ERROR),
                    "saturation_count": 0},
            "threads": threads, "load_average": list(os.getloadavg()),
            "python": platform.python_version(), "machine": platform.machine(),
            "robots": rows}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cso_codegen.bench.first_guess",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=JSON, help=f"output (default: {JSON})")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--robot", action="append", help="only these robots (repeatable)")
    args = parser.parse_args(argv)
    doc = run(args.robot, args.threads)
    print(table(doc["robots"]))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
