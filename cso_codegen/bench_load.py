"""First `load_robot` from a cold cache, compile included: before (one ``cc`` call over
every unit, the build of earlier versions) and now (runtime/compiled.py: the units in
parallel, then one link), per robot; and a warm load (cache hit, sha256-verified).

Each cold load runs in a fresh process with an empty cache; times are medians.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .runtime.artifacts import find_artifacts
from .runtime.compiled import CFLAGS, ENV_CACHE, compiler_command

ROBOTS = ("a465", "a465_planar")
_LOAD = ("import sys, time\nt0 = time.perf_counter()\nfrom cso_codegen import load_robot\n"
         "t1 = time.perf_counter()\nload_robot(sys.argv[1], backend='compiled')\n"
         "t2 = time.perf_counter()\nload_robot(sys.argv[1], backend='compiled')\n"
         "print(t2 - t1, time.perf_counter() - t2)\n")


def _serial_build_s(folder: Path, cmd: list[str]) -> float:
    sources = [str(p) for p in sorted(folder.glob("*.c"))]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([*cmd, *CFLAGS, "-I", str(folder), "-o", os.path.join(tmp, "lib.so"),
                        *sources, "-lm"], check=True, capture_output=True)
        return time.perf_counter() - t0


def _cold_load_s(robot: str) -> tuple[float, float]:
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, **{ENV_CACHE: cache}, PYTHONPATH=str(root))
        out = subprocess.run([sys.executable, "-c", _LOAD, robot], env=env, check=True,
                             capture_output=True, text=True).stdout.split()
    return float(out[0]), float(out[1])


def run(repeats: int = 3) -> dict:
    cmd = compiler_command()
    if cmd is None:
        return {"skipped": "no C compiler"}
    rows = {}
    for robot in ROBOTS:
        art = find_artifacts(robot)
        serial = [_serial_build_s(art.folder, cmd) for _ in range(repeats)]
        loads = [_cold_load_s(robot) for _ in range(repeats)]
        rows[robot] = {
            "units": len(art.c_sources()),
            "c_kB": sum(p.stat().st_size for p in art.c_sources()) / 1e3,
            "serial_build_s": statistics.median(serial),
            "cold_load_s": statistics.median(c for c, _ in loads),
            "warm_load_ms": 1e3 * statistics.median(w for _, w in loads),
        }
    return {"compiler": " ".join(cmd), "cpus": os.cpu_count(), "repeats": repeats,
            "goal_cold_load_s": 3.0, "robots": rows}


def table(r: dict) -> list[str]:
    lines = [f"first load_robot, cold cache ({r['compiler']} -O2, {r['cpus']} CPUs, median "
             f"of {r['repeats']}); goal <= {r['goal_cold_load_s']:g} s",
             f"  {'robot':<12s} {'units':>5s} {'C kB':>7s} {'before: one cc':>15s} "
             f"{'now: cold load':>15s} {'warm load':>10s}"]
    for robot, m in r["robots"].items():
        lines.append(f"  {robot:<12s} {m['units']:5d} {m['c_kB']:7.0f} "
                     f"{m['serial_build_s']:13.2f} s {m['cold_load_s']:13.2f} s "
                     f"{m['warm_load_ms']:7.1f} ms")
    return lines


if __name__ == "__main__":
    print("\n".join(table(run(int(sys.argv[1]) if len(sys.argv) > 1 else 3))))
