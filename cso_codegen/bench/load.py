"""First `load_robot` from a cold cache, compile included: before (one ``cc`` call over
every unit, the build of earlier versions) and now (runtime/load/compiled.py: the units in
parallel, then one link), per robot; and a warm load (cache hit, sha256-verified).

Each cold load runs in a fresh process with an empty cache; times are medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..runtime.load.artifacts import find_artifacts
from ..runtime.load.compiled import CFLAGS, ENV_CACHE, compiler_command

ROBOTS = ("a465", "a465_planar")
_LOAD = ("import sys, time\nt0 = time.perf_counter()\nfrom cso_codegen import load_robot\n"
         "t1 = time.perf_counter()\nload_robot(sys.argv[1], backend='compiled')\n"
         "t2 = time.perf_counter()\nload_robot(sys.argv[1], backend='compiled')\n"
         "print(t2 - t1, time.perf_counter() - t2)\n")


def _serial_build(folder: Path, cmd: list[str]) -> tuple[float, float]:
    """Wall and compiler CPU seconds of one cc call over every unit."""
    sources = [str(p) for p in sorted(folder.glob("*.c"))]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.Popen([*cmd, *CFLAGS, "-I", str(folder), "-o",
                                 os.path.join(tmp, "lib.so"), *sources, "-lm"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            raise RuntimeError(f"building {folder} failed")
        return time.perf_counter() - t0, usage.ru_utime + usage.ru_stime


def _cold_load(robot: str) -> tuple[float, float, dict[str, float]]:
    """Cold and warm load_robot seconds in a fresh process and cache, and the compiler
    CPU seconds per unit that the build recorded."""
    root = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, **{ENV_CACHE: cache}, PYTHONPATH=str(root))
        out = subprocess.run([sys.executable, "-c", _LOAD, robot], env=env, check=True,
                             capture_output=True, text=True).stdout.split()
        (record,) = Path(cache).glob(f"lib{robot}-*.json")
        cpu = json.loads(record.read_text())["compiler_cpu_s"]
    return float(out[0]), float(out[1]), cpu


def run(repeats: int = 3) -> dict:
    cmd = compiler_command()
    if cmd is None:
        return {"skipped": "no C compiler"}
    rows = {}
    for robot in ROBOTS:
        art = find_artifacts(robot)
        serial = [_serial_build(art.folder, cmd) for _ in range(repeats)]
        loads = [_cold_load(robot) for _ in range(repeats)]
        units = [{k: v for k, v in cpu.items() if k != "link"} for _, _, cpu in loads]
        rows[robot] = {
            "units": len(art.c_sources()),
            "c_kB": sum(p.stat().st_size for p in art.c_sources()) / 1e3,
            "serial_build_s": statistics.median(w for w, _ in serial),
            "serial_cpu_s": statistics.median(c for _, c in serial),
            "cold_load_s": statistics.median(c for c, _, _ in loads),
            "warm_load_ms": 1e3 * statistics.median(w for _, w, _ in loads),
            "compiler_cpu_s": statistics.median(sum(cpu.values()) for _, _, cpu in loads),
            # the cold load on an idle machine with a core per unit: longest unit + link
            "critical_path_cpu_s": statistics.median(
                max(u.values()) + cpu["link"] for u, (_, _, cpu) in zip(units, loads)),
            "longest_unit": max(units[0], key=units[0].get),
        }
    return {"compiler": " ".join(cmd), "cpus": os.cpu_count(), "repeats": repeats,
            "goal_cold_load_s": 3.0, "robots": rows}


def table(r: dict) -> list[str]:
    lines = [f"first load_robot, cold cache ({r['compiler']} -O2, {r['cpus']} CPUs, median "
             f"of {r['repeats']}); goal <= {r['goal_cold_load_s']:g} s",
             "  before: one cc call over every unit; now: units in parallel, then a link",
             "  (CPU: compiler process time; critical path: longest unit + link, the cold",
             "  load on an idle machine with a core per unit)",
             f"  {'robot':<12s} {'C kB':>6s} {'before wall':>11s} {'CPU':>7s} "
             f"{'now wall':>9s} {'CPU':>7s} {'critical':>9s}  {'warm load':>9s}  longest unit"]
    for robot, m in r["robots"].items():
        lines.append(f"  {robot:<12s} {m['c_kB']:6.0f} {m['serial_build_s']:9.2f} s "
                     f"{m['serial_cpu_s']:5.2f} s {m['cold_load_s']:7.2f} s "
                     f"{m['compiler_cpu_s']:5.2f} s {m['critical_path_cpu_s']:7.2f} s  "
                     f"{m['warm_load_ms']:6.1f} ms  {m['longest_unit']}")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen.bench.load",
        description="first load_robot with a cold cache: serial against parallel C units")
    parser.add_argument("repeats", nargs="?", type=int, default=3,
                        help="runs per robot; the table shows medians (default 3)")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("repeats must be at least 1")
    print("\n".join(table(run(args.repeats))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
