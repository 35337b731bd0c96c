"""`python -m cso_codegen.bench.tune`: `tune` with its defaults on each robot, timed.

For every robot named (default: the shipped ones; a robot derived elsewhere is found
through ``$CSO_GENERATED_DIR``), runs ``python -m cso_codegen tune --robot NAME
--threads 1`` in a fresh folder, with no other option, and reads back its
``evaluations.json``. Prints one row per robot: evaluations, wall time and CPU time of
the command (one core), the goal's verdict on the held-out trajectory for the first
guess and for the tuned gains (worst error per coordinate in mm and °, least share in
band, saturated samples, largest input variation), and writes the table as JSON.
A benchmark, not a test: times depend on the machine and its load (printed).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHIPPED = ("a465_planar", "two_link_planar", "rrp_arm", "a465")


def _cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def tune_once(robot: str, out: Path, extra: list[str]) -> dict:
    """One default tuning of ``robot`` into ``out``: timings and the goal's verdicts."""
    cpu0, t0 = _cpu_of_children(), time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "cso_codegen", "tune", "--robot", robot,
                           "--threads", "1", "--no-progress", "--out", str(out), *extra],
                          capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _cpu_of_children() - cpu0
    row = {"robot": robot, "exit": done.returncode, "wall_s": wall, "cpu_s": cpu}
    if done.returncode != 0:
        row["error"] = (done.stderr or done.stdout).strip().splitlines()[-1:]
        return row
    doc = json.loads((out / "evaluations.json").read_text())
    row["evaluations"] = len(doc["evaluations"])
    row["stopped"] = doc.get("stopped")  # where the default budget ended, and why
    row["goal"] = doc["validation"]["goal"]
    return row


def _verdict(goal: dict) -> str:
    if "failed" in goal:
        return "failed: " + ", ".join(goal["failed"])
    worst = " ".join(f"{v:.2f}" for v in goal["worst_error_mm_deg"])
    return (f"{'met' if goal['met'] else 'not met'}: {worst} | "
            f"{100 * goal['least_share_inside_band']:.1f} % | sat {goal['saturation_count']}"
            f" | TV {max(goal['max_tv_per_second']):.3g}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cso_codegen.bench.tune",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("robots", nargs="*", default=list(SHIPPED), metavar="NAME")
    parser.add_argument("--json", type=Path, default=Path("bench/tune.json"), metavar="FILE")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="tune into DIR/NAME and keep the results (default: a "
                             "temporary folder)")
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-tune-") as tmp:
        for robot in args.robots:
            row = tune_once(robot, (args.keep or Path(tmp)) / robot, [])
            rows.append(row)
            head = (f"{robot:<18s} {row.get('evaluations', 0):5d} evaluations  "
                    f"{row['wall_s']:7.1f} s wall  {row['cpu_s']:7.1f} s CPU")
            if "goal" not in row:
                print(f"{head}  exit {row['exit']}: {row.get('error')}", flush=True)
                continue
            print(head, flush=True)
            print(f"    first guess  {_verdict(row['goal']['start'])}")
            print(f"    tuned        {_verdict(row['goal']['tuned'])}", flush=True)
            if row.get("stopped"):
                print(f"    {row['stopped']}", flush=True)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"load_average": os.getloadavg(), "rows": rows},
                                    indent=1) + "\n")
    print(f"wrote {args.json} (load average {', '.join(f'{v:.1f}' for v in os.getloadavg())})")
    return 0 if all(r["exit"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
