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
- ``dask_2_workers``: the same runs on an in-process 2-worker LocalCluster, the
  engine's own chunks (`chunk_size`: 32 runs per task for 64 runs on 2 workers). The
  cluster is started and the study prepared on it first (robot loaded, loops built), and
  that is not counted.

``batch_runs_per_cpu_second`` is the 1-core batch rate per CPU-second of this process,
not per wall-clock second. It is what one core does when nobody else uses it.

``runs_per_cpu_second`` compares the local 2-thread path and Dask by CPU, not wall
clock (a shared machine stretches the wall clock, not the CPU seconds much). Measured
in turn, local then Dask, ``cpu_repeats`` times (at least 5), medians:

- ``batch_2_cores``: the CPU seconds of this process (every thread) over one
  `LocalEngine(2).evaluate`;
- ``dask_2_workers``: the CPU seconds, over one `DaskEngine.evaluate`, of both worker
  processes (every thread: the task, the worker's event loop, its heartbeats) plus
  this process's (the client, and the scheduler and the nannies, which a LocalCluster
  runs in this process's event loop). Everything the cluster spent on the call;
- ``dask_tasks_only``: the CPU seconds of the tasks' own threads (`evaluate_chunk`),
  i.e. without anything Dask does around them.

``dask_cpu_ratio`` is ``dask_2_workers`` over ``batch_2_cores``; the goal is
``dask_cpu_goal`` (0.85). ``dask_cpu_s`` splits the Dask CPU seconds (medians).

Medians of ``repeats``. Since the machine may be shared, ``load_average`` is recorded
beside the numbers. ``python -m cso_codegen.bench.studies [--json FILE]`` runs this section alone.

``lanes()`` (``python -m cso_codegen.bench.studies --lanes [--before CHECKOUT]``, and the
``lanes`` section of ``python -m cso_codegen bench``) measures the batch's vector units
themselves, on the paper's experiment with ``LANE_RUNS`` of these runs:

- ``instructions_per_run_sample``: x86 instructions per run and sample, exact
  (``valgrind --tool=callgrind``, collection on inside the unit's entry only: the sample
  function over the lanes, the sin/cos memory, libm, the reduction), for every unit this
  CPU runs: ``generic`` (two lanes, SSE2) and ``avx2`` (four); ``avx512`` (eight) only
  where the CPU has AVX-512F, and said where it has not. ``breakdown`` splits the
  count by function (libm's sincos and exp, the unit itself);
- ``runs_per_s``: the 64 runs above through `LocalEngine` on 1 and 2 threads (wall
  clock, setup and metrics included), and per CPU-second of one thread;
- per unit, ``runs_per_cpu_second``: the same 64 runs through that unit alone, one
  thread, CPU seconds of the batch call only (what the count does not tell: how fast the
  instructions go).

With ``before`` (another checkout of this project, e.g. a git worktree of main), the same
numbers of that checkout's code, measured by this code in the same run, in turns.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from ..runtime.load.compiled import compiler

GOAL_RUNS_PER_S = 200.0
LANE_RUNS = 16  # runs of `_specs` counted by callgrind (each unit: 16 x 16,001 samples)
LANE_GOALS = {"instructions_per_run_sample": 1500.0, "runs_per_s_2_cores": 300.0}
LANES_JSON = Path(__file__).resolve().parent / "data" / "lanes.json"
DASK_CPU_GOAL = 0.85  # Dask runs per CPU-second over the local 2-thread path's


def _process_cpu() -> float:
    """CPU seconds (user + system, every thread) of the process that calls it."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def cpu_rates(study, specs, engine, repeats: int) -> dict:
    """Runs per CPU-second of `LocalEngine(2)` and of ``engine`` (a `DaskEngine` on a
    LocalCluster), measured in turn (module docstring); the CPU seconds of Dask split."""
    from ..studies.engine import LocalEngine

    local, dask, tasks, workers, here = [], [], [], [], []
    for _ in range(repeats):
        t0 = _process_cpu()
        LocalEngine(2).evaluate(study, specs)
        local.append(_process_cpu() - t0)
        before = engine.client.run(_process_cpu)
        task0, t0 = getattr(engine, "task_cpu_s", 0.0), _process_cpu()
        engine.evaluate(study, specs)
        here.append(_process_cpu() - t0)
        tasks.append(getattr(engine, "task_cpu_s", 0.0) - task0)
        after = engine.client.run(_process_cpu)
        workers.append(sum(after[w] - before[w] for w in after if w in before))
        dask.append(workers[-1] + here[-1])
    runs = len(specs)
    rates = {"batch_2_cores": runs / statistics.median(local),
             "dask_2_workers": runs / statistics.median(dask),
             "dask_tasks_only": (runs / statistics.median(tasks)
                                 if statistics.median(tasks) > 0 else None)}
    return {"runs_per_cpu_second": rates,
            "dask_cpu_s": {"worker_processes": statistics.median(workers),
                           "of_which_tasks": statistics.median(tasks),
                           "client_scheduler_nannies": statistics.median(here),
                           "local_2_threads": statistics.median(local)},
            "dask_cpu_ratio": rates["dask_2_workers"] / rates["batch_2_cores"],
            "dask_cpu_goal": DASK_CPU_GOAL}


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
    from ..studies.engine import DaskEngine, LocalEngine, Study, chunk_size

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
    engine = DaskEngine(None, workers=2)
    try:
        engine.prepare(study, specs)  # workers load the robot and the loop, once
        engine.evaluate(study, specs[:16])
        dask = _rate(lambda: engine.evaluate(study, specs), runs, repeats)
        by_cpu = cpu_rates(study, specs, engine, max(repeats, 5))
        dask_chunk = engine.chunk or chunk_size(runs, engine.slots())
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
        **by_cpu,
        "cpu_repeats": max(repeats, 5),
        "meets_dask_cpu_goal": by_cpu["dask_cpu_ratio"] >= DASK_CPU_GOAL,
        "dask_runs_per_task": dask_chunk,
        "batch_unit": batch_loop(robot, experiment.sample_period, experiment.substeps,
                                 experiment.quantize, payload=False).unit,
        "goal_runs_per_s": GOAL_RUNS_PER_S,
        "meets_goal": two >= GOAL_RUNS_PER_S,
        "speedup_batch_2_cores_over_python_api": two / python_api,
    }



# Run in a checkout (this one or ``before``) by `lanes`: its own batch C of the paper's
# experiment and the inputs of the runs, written into a folder; or its runs per second.
_DUMP = """
import json, sys
from pathlib import Path
import casadi as ca
import numpy as np
from cso_codegen.bench.studies import _specs
from cso_codegen.runtime.experiment.definition import paper_experiment
from cso_codegen.runtime.load.loader import load_robot
from cso_codegen.runtime.loop.batch import batch_loop, batch_sources
from cso_codegen.runtime.loop.batch_inputs import run_inputs
out, runs = Path(sys.argv[1]), int(sys.argv[2])
experiment = paper_experiment()
robot = load_robot(experiment.robot, backend="compiled")
loop = batch_loop(robot, experiment.sample_period, experiment.substeps, experiment.quantize,
                  payload=False)
inputs = [run_inputs(loop, experiment, robot, np.array(s.gains), s.scenario)
          for s in _specs(runs)]
for key in ("X0", "P", "S"):
    np.stack([getattr(i, key) for i in inputs]).astype(float).tofile(out / (key + ".bin"))
inputs[0].times.astype(float).tofile(out / "t.bin")
sizes = dict(n=loop.n, nx=loop.state_size, np=loop.layout.size, ns=loop.n_settings,
             no=loop.n_out)
sources, vectorized = batch_sources(loop.sample, sizes)
for name, text in sources.items():
    (out / name).write_text(text)
fn = loop.sample
generator = ca.CodeGenerator(fn.name() + ".c", {"with_header": False})
generator.add(fn)
generator.generate(str(out) + "/")
import cso_codegen
json.dump(dict(source=str(Path(cso_codegen.__file__).parent), name=fn.name(),
               runs=runs, count=int(inputs[0].times.size),
               vectorized=vectorized, unit=loop.unit, sample_ops=fn.n_instructions(),
               **sizes), open(out / "meta.json", "w"))
"""
_RATES = """
import json, sys, time
from cso_codegen.bench.studies import _specs
from cso_codegen.runtime.experiment.definition import paper_experiment
from cso_codegen.studies.engine import LocalEngine, Study
experiment = paper_experiment()
study, specs = Study(experiment.robot, experiment), _specs(int(sys.argv[1]))
LocalEngine(1).evaluate(study, specs[:2])  # the loop built (or loaded) first
out = {}
for threads in (1, 2):
    t0, c0 = time.perf_counter(), time.process_time()
    LocalEngine(threads).evaluate(study, specs)
    out[threads] = (time.perf_counter() - t0, time.process_time() - c0)
# each vector unit alone, one thread: CPU seconds of the batch call over the same runs
import numpy as np
from cso_codegen.runtime.load.artifacts import ArtifactError
from cso_codegen.runtime.load.loader import load_robot
from cso_codegen.runtime.loop.batch import batch_loop
from cso_codegen.runtime.loop.batch_inputs import run_inputs
robot = load_robot(experiment.robot, backend="compiled")
loop = batch_loop(robot, experiment.sample_period, experiment.substeps, experiment.quantize,
                  payload=False)
inputs = [run_inputs(loop, experiment, robot, np.array(s.gains), s.scenario) for s in specs]
X0, P, S = (np.stack([getattr(i, key) for i in inputs]) for key in ("X0", "P", "S"))
out["units"] = {}
for variant in ("generic", "avx2", "avx512"):
    try:
        c0 = time.process_time()
        loop.run(X0, inputs[0].times, P, S, threads=1, variant=variant)
        out["units"][variant] = time.process_time() - c0
    except ArtifactError:
        pass
print(json.dumps(out))
"""
# The harness: the inputs from the folder, one call of a unit's entry over every run.
_HARNESS_C = """
#include <stdio.h>
#include <stdlib.h>
int {name}_batch_{variant}(long, long, const double*, const double*, const double*,
                           const double*, double*);
static double* load(const char* dir, const char* file, long count)
{{
    char path[4096];
    FILE* f;
    double* data = malloc(sizeof(double) * (size_t)count);
    snprintf(path, sizeof path, "%s/%s", dir, file);
    f = fopen(path, "rb");
    if (!f || !data || fread(data, sizeof(double), (size_t)count, f) != (size_t)count) exit(2);
    fclose(f);
    return data;
}}
int main(int argc, char** argv)
{{
    const long runs = {runs}, count = {count};
    double *t, *X0, *P, *S, *out;
    (void)argc;
    t = load(argv[1], "t.bin", count);
    X0 = load(argv[1], "X0.bin", runs * {nx});
    P = load(argv[1], "P.bin", runs * {np});
    S = load(argv[1], "S.bin", runs * {ns});
    out = malloc(sizeof(double) * runs * {no});
    if (!{name}_batch_{variant}(runs, count, t, X0, P, S, out)) return 3;  /* not here */
    fwrite(out, sizeof(double), (size_t)(runs * {no}), stdout);
    return 0;
}}
"""
_UNITS = (("generic", 2), ("avx2", 4), ("avx512", 8))
_UNIT_KEY = "batch unit (sample function, sin/cos memory, reduction)"


def _checkout_python(tree: str | None, script: str, *args: str) -> str:
    """Run ``script`` with this interpreter on checkout ``tree`` (None: this one)."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([tree, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    cwd = tree or str(Path(__file__).resolve().parents[2])
    return subprocess.run([sys.executable, "-c", script, *args], env=env, cwd=cwd,
                          capture_output=True, text=True, check=True).stdout


def _callgrind_units(folder: Path) -> dict:
    """Instructions per run-sample of every unit of the batch C in ``folder``."""
    from ..runtime.load.compiled import compiler_command

    meta = json.loads((folder / "meta.json").read_text())
    name, samples = meta["name"], meta["runs"] * meta["count"]
    sources = [str(folder / f"{name}.c")] + sorted(str(p) for p in folder.glob(f"{name}_batch*.c"))
    units, reference = {}, None
    for variant, lanes in _UNITS:
        main = folder / f"harness_{variant}.c"
        main.write_text(_HARNESS_C.format(variant=variant, **meta))
        exe = folder / f"harness_{variant}"
        subprocess.run([*compiler_command(), "-std=c99", "-O2", "-o", str(exe), str(main),
                        *sources, "-lm"], check=True, capture_output=True)
        plain = subprocess.run([str(exe), str(folder)], capture_output=True)
        if plain.returncode == 3:
            units[variant] = {"lanes": lanes, "measured": False,
                              "reason": f"this CPU has no {variant.upper()} "
                                        f"(the unit is compiled, not run)"}
            continue
        plain.check_returncode()
        reference = plain.stdout if reference is None else reference
        out = folder / f"callgrind.{variant}"
        entry = f"{name}_batch_{variant}"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                        f"--toggle-collect={entry}", str(exe), str(folder)],
                       check=True, capture_output=True)
        total, breakdown = _callgrind_split(out)
        units[variant] = {"lanes": lanes, "measured": True,
                          "instructions_per_run_sample": total / samples,
                          "breakdown": {k: v / samples for k, v in breakdown.items()},
                          "same_numbers_as_generic": plain.stdout == reference}
    return {"source": meta["source"], "runs": meta["runs"], "samples": meta["count"],
            "units": units,
            "sample_function_instructions": meta["sample_ops"], "unit": meta["unit"]}


def _callgrind_split(out: Path) -> tuple[int, dict]:
    """Total instructions of a callgrind file and their split: libm's sincos, its exp,
    the rest (the unit: sample function, sin/cos memory, reduction, loop)."""
    total = None
    for line in out.read_text().splitlines():
        if line.startswith(("totals:", "summary:")):
            total = int(line.split()[1])
    annotate = shutil.which("callgrind_annotate")
    split = {"sincos (libm)": 0, "exp (libm)": 0, "other": 0}
    if annotate and total:
        text = subprocess.run([annotate, "--threshold=100", "--auto=no", str(out)],
                              capture_output=True, text=True).stdout
        text = text.split("file:function", 1)[-1]  # the self cost of each function
        for line in text.splitlines():
            fields = line.split()
            if len(fields) < 2 or not fields[0].replace(",", "").isdigit() or "TOTALS" in line:
                continue
            count = int(fields[0].replace(",", ""))
            where = line.split(None, 2)[-1] if "(" in fields[1] else line.split(None, 1)[-1]
            function = where.split(":")[-1].split()[0] if ":" in where else where
            key = ("sincos (libm)" if "sincos" in function or function in ("sin", "cos")
                   else "exp (libm)" if "exp" in function else "other")
            split[key] += count
        del split["other"]
        split[_UNIT_KEY] = (
            total - split["sincos (libm)"] - split["exp (libm)"])
    return total, split


def lanes(before: str | None = None, rounds: int = 3) -> dict:
    """Instructions per run-sample of each vector unit (callgrind) and runs/s on 1 and 2
    threads, of this checkout and (``before``) another, in the same run (module doc)."""
    if compiler() is None:
        return {"skipped": "no C compiler"}
    if shutil.which("valgrind") is None:
        return {"skipped": "no valgrind"}
    trees = {"now": None, **({"before": str(Path(before).resolve())} if before else {})}
    result: dict = {"experiment": "paper (16 s, 16,001 samples)", "runs_timed": 64,
                    "rounds": rounds, "goals": LANE_GOALS, "cpus": os.cpu_count(),
                    "load_average_start": list(os.getloadavg()), "trees": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for label, tree in trees.items():
            folder = Path(tmp) / label
            folder.mkdir()
            _checkout_python(tree, _DUMP, str(folder), str(LANE_RUNS))
            result["trees"][label] = {"checkout": tree or "this one",
                                      **_callgrind_units(folder)}
    timings: dict = {label: {1: [], 2: []} for label in trees}
    unit_cpu: dict = {label: {} for label in trees}
    for _ in range(rounds):  # in turns: a busy spell of the machine hits both
        for label, tree in trees.items():
            got = json.loads(_checkout_python(tree, _RATES, "64"))
            for variant, cpu in got.pop("units", {}).items():
                unit_cpu[label].setdefault(variant, []).append(cpu)
            for threads, pair in got.items():
                timings[label][int(threads)].append(pair)
    for label in trees:
        wall1 = statistics.median(w for w, _ in timings[label][1])
        wall2 = statistics.median(w for w, _ in timings[label][2])
        cpu1 = statistics.median(c for _, c in timings[label][1])
        result["trees"][label]["runs_per_s"] = {"1_core": 64 / wall1, "2_cores": 64 / wall2,
                                                "per_cpu_second_1_thread": 64 / cpu1}
        for variant, cpus in unit_cpu[label].items():  # the unit alone, one thread
            unit = result["trees"][label]["units"].get(variant, {})
            if unit.get("measured"):
                unit["runs_per_cpu_second"] = 64 / statistics.median(cpus)
    result["load_average_end"] = list(os.getloadavg())
    from ..runtime.load.compiled import compiler_command

    result["compiler"] = " ".join(compiler_command())
    avx512 = result["trees"]["now"]["units"].get("avx512", {})
    result["avx512_measured"] = bool(avx512.get("measured"))
    return result


def lanes_table(r: dict) -> list[str]:
    if "skipped" in r:
        return [f"lanes: skipped ({r['skipped']})"]
    now = r["trees"]["now"]
    lines = [f"lanes: the batch's vector units on the paper's experiment; callgrind over "
             f"{now['runs']} runs x {now['samples']} samples, runs/s over "
             f"{r['runs_timed']} runs (median of {r['rounds']}, trees in turn); load "
             f"average {r['load_average_start'][0]:.1f} -> {r['load_average_end'][0]:.1f} "
             f"on {r['cpus']} cores",
             f"  {'tree':<7s} {'unit':<8s} {'lanes':>5s} {'instr/run-sample':>17s}  "
             f"{'sincos':>7s} {'exp':>5s} {'unit':>6s} {'runs/CPU-s':>11s}"]
    for label, tree in r["trees"].items():
        for variant, unit in tree["units"].items():
            if not unit["measured"]:
                lines.append(f"  {label:<7s} {variant:<8s} {unit['lanes']:5d}  not measured: "
                             f"{unit['reason']}")
                continue
            b = unit["breakdown"]
            own = b.get(_UNIT_KEY, 0)
            lines.append(f"  {label:<7s} {variant:<8s} {unit['lanes']:5d} "
                         f"{unit['instructions_per_run_sample']:17.1f}  "
                         f"{b.get('sincos (libm)', 0):7.1f} {b.get('exp (libm)', 0):5.1f} "
                         f"{own:6.1f} {unit.get('runs_per_cpu_second', float('nan')):11.1f}"
                         + ("" if unit["same_numbers_as_generic"] else "  NOT the same bits"))
    lines.append(f"  {'tree':<7s} {'runs/s 1 core':>14s} {'2 cores':>8s} "
                 f"{'per CPU-s':>10s}")
    for label, tree in r["trees"].items():
        rate = tree["runs_per_s"]
        lines.append(f"  {label:<7s} {rate['1_core']:14.1f} {rate['2_cores']:8.1f} "
                     f"{rate['per_cpu_second_1_thread']:10.1f}")
    goals, best = r["goals"], now["units"].get(now["unit"], {})
    if best.get("measured"):
        instr = best["instructions_per_run_sample"]
        two = now["runs_per_s"]["2_cores"]
        lines.append(f"  goals: <= {goals['instructions_per_run_sample']:g} instructions per "
                     f"run-sample ({now['unit']}: {instr:.0f}, "
                     f"{'met' if instr <= goals['instructions_per_run_sample'] else 'NOT met'}); "
                     f">= {goals['runs_per_s_2_cores']:g} runs/s on 2 cores "
                     f"({two:.0f}, {'met' if two >= goals['runs_per_s_2_cores'] else 'NOT met'})")
    if not r["avx512_measured"]:
        lines.append("  AVX-512 is not measured on this machine: its CPU has no AVX-512F "
                     "(the 8-lane unit is compiled, and its test skips)")
    return lines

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
    if "runs_per_cpu_second" in r:
        cpu, split = r["runs_per_cpu_second"], r["dask_cpu_s"]
        lines.append(f"  runs per CPU-second (every thread of the processes involved, "
                     f"median of {r.get('cpu_repeats', r['repeats'])}, local and Dask in "
                     f"turn):")
        for name, rate in cpu.items():
            lines.append(f"  {name:<16s} {rate:8.1f}" if rate is not None
                         else f"  {name:<16s}        -")
        lines.append(f"  Dask CPU per call: workers {split['worker_processes']:.3f} s "
                     f"(tasks {split['of_which_tasks']:.3f} s) + client, scheduler and "
                     f"nannies {split['client_scheduler_nannies']:.3f} s; "
                     f"{r.get('dask_runs_per_task', '?')} runs per task")
        lines.append(f"  Dask / local runs per CPU-second: {r['dask_cpu_ratio']:.2f}, goal >= "
                     f"{r['dask_cpu_goal']:g}: "
                     f"{'met' if r['meets_dask_cpu_goal'] else 'NOT met'}")
    return lines


def main(argv: list[str] | None = None) -> int:
    """`python -m cso_codegen.bench.studies [--json FILE]`: this section alone."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m cso_codegen.bench.studies",
                                     description="Closed-loop runs per second of the "
                                                 "studies (one section of the bench).")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the results")
    parser.add_argument("--lanes", action="store_true",
                        help="the vector units instead: instructions per run-sample "
                             "(callgrind) and runs/s; JSON into " + str(LANES_JSON.name))
    parser.add_argument("--before", metavar="CHECKOUT",
                        help="with --lanes: another checkout measured beside this one")
    args = parser.parse_args(argv)
    if args.lanes:
        result = lanes(args.before)
        print("\n".join(lanes_table(result)))
        path = args.json or LANES_JSON
        path.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
        print(f"wrote {path}")
        return 0
    result = run()
    print("\n".join(table(result)) if "skipped" not in result else result)
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
