"""`python -m cso_codegen bench`: how fast the pipeline and the generated code are.

Prints a table and writes JSON. Times are medians of repeated runs measured in this one
invocation (ratios between rows are meaningful; absolute numbers depend on the machine).
Nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ..runtime.load.artifacts import find_artifacts
from ..runtime.load.compiled import compiler
from ..runtime.load.loader import load_robot


def _median_time(fn, repeats: int, number: int) -> float:
    """Median over ``repeats`` of the mean seconds per call over ``number`` calls."""
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def derive_stages(robot: str, repeats: int = 3) -> dict:
    """Wall time of the whole `python -m derive --robot R` (imports included), and the
    stage lines it prints, medians over ``repeats`` runs."""
    walls, stages = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-m", "derive", "--robot", robot, "--out", tmp],
                                 capture_output=True, text=True, check=True).stdout
            walls.append(time.perf_counter() - t0)
            for line in out.splitlines():
                if line.startswith("  ") and line.rstrip().endswith(" ms"):
                    name, value = line.strip().rsplit(None, 2)[0], line.split()[-2]
                    stages.setdefault(name, []).append(float(value))
    return {"command_s": statistics.median(walls),
            "stages_ms": {k: statistics.median(v) for k, v in stages.items()}}


def c_harness(robot: str, calls: int = 20000, repeats: int = 9) -> dict:
    """ns per call of every generated function, from a C program built with -O2."""
    cc = compiler()
    if cc is None:
        return {"skipped": "no C compiler"}
    import jinja2

    from ..codegen.emit import templates_dir

    art = find_artifacts(robot)
    functions = [{"name": e["name"], "symbol": e["symbol"],
                  "in_size": sum(a * b for a, b in (p["shape"] for p in e["inputs"]))}
                 for e in art.manifest["functions"]]
    sizes = [sum(a * b for a, b in (p["shape"] for p in e["outputs"]))
             for e in art.manifest["functions"]]
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates_dir())),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    source = env.get_template("bench_harness.c.j2").render(
        robot=robot, functions=functions, calls=calls, repeats=repeats,
        max_in=max(f["in_size"] for f in functions), max_out=max(sizes))
    with tempfile.TemporaryDirectory() as tmp:
        main = Path(tmp) / "bench.c"
        main.write_text(source)
        exe = Path(tmp) / "bench"
        subprocess.run([cc, "-std=c99", "-O2", "-I", str(art.folder), "-o", str(exe), str(main),
                        *[str(p) for p in art.c_sources()], "-lm"], check=True)
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return {"compiler": cc, "flags": "-O2",
            "ns_per_call": {line.split()[0]: float(line.split()[1]) for line in out.splitlines()}}


def _backend_timings(r, rng, batch: int, number: int) -> dict:
    q = rng.uniform(-1, 1, r.dof)
    qd = rng.normal(size=r.dof)
    Q = rng.uniform(-1, 1, (batch, r.dof))
    QD = rng.normal(size=(batch, r.dof))
    return {
        "single_us": {
            "fk": 1e6 * _median_time(lambda: r.fk(q), 5, number),
            "jacobian_inv": 1e6 * _median_time(lambda: r.jacobian_inv(q), 5, number),
            "coriolis": 1e6 * _median_time(lambda: r.coriolis(q, qd), 5, number),
            "forward_dynamics": 1e6 * _median_time(lambda: r.forward_dynamics(q, qd, qd), 5,
                                                   number),
        },
        "batch_us_per_state": {
            "inertia": 1e6 * _median_time(lambda: r.inertia.batch(Q), 5, 1) / batch,
            "coriolis": 1e6 * _median_time(lambda: r.coriolis.batch(Q, QD), 5, 1) / batch,
            "gravity": 1e6 * _median_time(lambda: r.gravity.batch(Q), 5, 1) / batch,
        },
    }


def python_calls(robot: str, batch: int = 10000) -> dict:
    """µs per single call and per state in a batch, compiled vs serialized backends."""
    rng = np.random.default_rng(0)
    backends = ["compiled", "serialized"] if compiler() else ["serialized"]
    out = {b: _backend_timings(load_robot(robot, backend=b), rng, batch,
                               20000 if b == "compiled" else 2000)
           for b in backends}
    if "compiled" in out:
        c, s = out["compiled"], out["serialized"]
        out["ratio_serialized_over_compiled"] = {
            "single_" + k: s["single_us"][k] / c["single_us"][k] for k in c["single_us"]}
        out["ratio_serialized_over_compiled"].update({
            "batch_" + k: s["batch_us_per_state"][k] / c["batch_us_per_state"][k]
            for k in c["batch_us_per_state"]})
    return out


def _optional(module: str) -> dict | None:
    """The section of ``cso_codegen.bench.<module>``; None, said on stderr, when a
    package it needs is not installed (an import error of the project's own is raised)."""
    import importlib

    try:
        mod = importlib.import_module(f"{__package__}.{module}")
    except ImportError as exc:
        if (exc.name or "").split(".")[0] == "cso_codegen":
            raise
        sys.stderr.write(f"bench: section {module} skipped: {exc}\n")
        return None
    return mod.run()


def _optional_goals() -> dict | None:
    from .models import model_goals

    return model_goals()


def _table(results: dict) -> str:
    lines = []
    d = results["derive"]
    lines.append(f"python -m derive --robot {results['robot']}: {d['command_s']:.2f} s "
                 "(whole command, imports included; median)")
    for name, ms in d["stages_ms"].items():
        lines.append(f"  {name:<56s} {ms:9.1f} ms")
    c = results["c_harness"]
    if "ns_per_call" in c:
        lines.append(f"\ngenerated C, ns per call ({c['compiler']} {c['flags']}, median)")
        for name, ns in c["ns_per_call"].items():
            lines.append(f"  {name:<24s} {ns:9.1f} ns")
    p = results["python"]
    backends = [b for b in ("compiled", "serialized") if b in p]
    lines.append("\nfrom Python, µs" + "".join(f"{b:>14s}" for b in backends) + "   ratio s/c")
    ratio = p.get("ratio_serialized_over_compiled", {})
    for kind, key in (("single", "single_us"), ("batch", "batch_us_per_state")):
        for name in p[backends[0]][key]:
            row = "".join(f"{p[b][key][name]:14.3f}" for b in backends)
            extra = f"{ratio[kind + '_' + name]:11.1f}" if ratio else ""
            label = f"{name} ({'per call' if kind == 'single' else 'per state, batch 10k'})"
            lines.append(f"  {label:<38s}{row}{extra}")
    from .models import model_goals_table
    from .own_arm import table as _own_arms_table

    for key, render in (("closed_loop", _closed_loop_table), ("firmware", _firmware_table),
                        ("models_vs_pinocchio", _models_table),
                        ("first_load", _first_load_table), ("own_arms", _own_arms_table),
                        ("model_goals", model_goals_table), ("studies", _studies_table),
                        ("lanes", _lanes_table),
                        ("speed", _speed_table)):
        section = results.get(key)
        if section:
            lines.append("")
            lines.extend([f"{key}: skipped ({section['skipped']})"] if "skipped" in section
                         else render(section))
    return "\n".join(lines)


def _first_load_table(r: dict) -> list[str]:
    from .load import table

    return table(r)


def _closed_loop_table(r: dict) -> list[str]:
    e = r["experiment"]
    lines = [f"closed loop, the paper's experiment ({e['duration_s']:g} s, {e['samples']} "
             f"samples; shipped plant: {e['substeps']} sub-step(s)), median of "
             f"{r['repeats']}, ms",
             f"  {'sub-steps':>9s} {'compiled':>10s} {'python':>10s} {'ratio p/c':>10s}"]
    for row in r["by_substeps"]:
        mark = "  <- shipped" if row["substeps"] == e["substeps"] else ""
        lines.append(f"  {row['substeps']:9d} {row['compiled_ms']:10.2f} "
                     f"{row['python_ms']:10.2f} {row['ratio']:10.1f}{mark}")
    t, met = r["targets_ms"], r["meets_targets"]
    lines.append(f"  targets: compiled < {t['compiled']:g} ms "
                 f"({'met' if met['compiled'] else 'NOT met'}), python < {t['python']:g} ms "
                 f"({'met' if met['python'] else 'NOT met'})")
    end = r["end_to_end"]
    lines.append(f"  with setup, series and metrics: compiled {end['compiled_ms']:.1f} ms, "
                 f"python {end['python_ms']:.1f} ms; one-time build {r['compiled_build_s']:.2f} s")
    return lines


def _firmware_table(r: dict) -> list[str]:
    guard = r["x86_guard"]["instructions_per_step"]
    lines = [f"firmware step {r['step']} ({r['compiler']} -O2, x86-64); regression guard "
             f"<= {guard} instructions (double)",
             f"  artifacts: {r.get('artifacts', '?')}",
             f"  {'precision':<10s} {'ns/step':>8s} {'instr/step':>11s}  dominated by"]
    for precision in ("double", "single"):
        m = r.get(precision, {})
        if "skipped" in m or not m:
            lines.append(f"  {precision:<10s} skipped ({m.get('skipped', 'not run')})")
            continue
        over = (" (over the guard)" if precision == "double"
                and m.get("instructions_per_step", 0) > guard else "")
        lines.append(f"  {precision:<10s} {m['ns_per_step']:8.1f} "
                     f"{m.get('instructions_per_step', float('nan')):11.0f}{over}  "
                     f"{m.get('dominated_by', '')}")
        for name, count in m.get("breakdown", {}).items():
            lines.append(f"      {name:<36s} {count:8.0f}")
    graph, kernel = r.get("kernel_graph"), r.get("double", {}).get("breakdown", {})
    if graph:
        ops = graph["arithmetic"] + graph["inputs"] + graph["outputs"] + graph["constants"]
        measured = kernel.get(graph["symbol"])
        per_op = f"; {measured / ops:.2f} x86 instructions per graph op" if measured else ""
        lines.append(f"  kernel graph: {graph['arithmetic']} arithmetic ops, {graph['inputs']} "
                     f"input reads, {graph['outputs']} output writes, {graph['constants']} "
                     f"constants{per_op}")
    arm = r.get("cortex_m4f", {})
    if "total" in arm:
        total = arm["total"]
        lines.append(f"  Cortex-M4F ({arm['flags']}): .text {total['text']} B, .data "
                     f"{total['data']} B, .bss {total['bss']} B (guard .text <= "
                     f"{arm['guard']['text']}, .data + .bss = {arm['guard']['data_plus_bss']})")
    elif arm:
        lines.append(f"  Cortex-M4F: skipped ({arm.get('skipped')})")
    return lines + _target_table(r.get("target"))


def _target_table(t: dict | None) -> list[str]:
    """The float step on the emulated Cortex-M4F, one row per robot and -O level."""
    if not t:
        return []
    if "skipped" in t:
        return [f"  on target: skipped ({t['skipped']})"]
    lines = [f"  on target: {t['machine']}; instructions exact (trace) / calibrated (SysTick, "
             "with the call); cycles estimated from the mix (TRM, P = 1..3)",
             f"    {'robot':<12s} {'opt':<4s} {'instr':>6s} {'calib':>7s} {'guard':>6s} "
             f"{'cycles':>11s} {'.text':>6s} {'guard':>6s} {'stack':>6s} {'guard':>6s}"]
    for robot, per in t["robots"].items():
        g = per["guard"]
        for opt in ("-Os", "-O2"):
            f = per[opt]
            lines.append(
                f"    {robot:<12s} {opt:<4s} {f['instructions_exact']:6.0f} "
                f"{f['instructions_calibrated']:7.1f} {g['instructions']:6d} "
                f"{f['cycles'][0]:5.0f}-{f['cycles'][1]:<5.0f} {f['sizes']['text']:6d} "
                f"{g['text']:6d} {f['stack_painted']:6d} {g['stack']:6d}")
    return lines


def _speed_table(r: dict) -> list[str]:
    from .speed import table

    return table(r)


def _lanes_section(before: str | None) -> dict:
    """The batch's vector units (cso_codegen/bench/studies.py `lanes`), also written to
    cso_codegen/bench/data/lanes.json."""
    from .studies import LANES_JSON, lanes

    result = lanes(before)
    if "skipped" not in result:
        LANES_JSON.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    return result


def _lanes_table(r: dict) -> list[str]:
    from .studies import lanes_table

    return lanes_table(r)


def _studies_table(r: dict) -> list[str]:
    from .studies import table

    return table(r)


def _models_table(r: dict) -> list[str]:
    lines = [f"models vs Pinocchio, batch of {r['states']} states, µs per state",
             f"  {'robot':<14s} {'quantity':<6s} {'generated':>10s} {'Pinocchio':>10s} "
             f"{'speed-up':>9s}"]
    for robot, m in r["robots"].items():
        for quantity, ours in m["generated_us_per_state"].items():
            theirs = m["pinocchio_us_per_state"][quantity]
            lines.append(f"  {robot:<14s} {quantity:<6s} {ours:10.3f} {theirs:10.3f} "
                         f"{m['speedup'][quantity]:8.1f}x")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cso_codegen bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="a465_planar")
    parser.add_argument("--json", type=Path, default=Path("bench/results.json"),
                        help="where to write the results (default bench/results.json)")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--models", action="store_true",
                        help="only the model-code goals (UR5, Kinova, a465 against Pinocchio)")
    parser.add_argument("--speed", action="store_true",
                        help="only issue 24's sections (derive time, forward dynamics, "
                             "trigonometry; cso_codegen/bench/speed.py)")
    parser.add_argument("--section", action="append", metavar="NAME",
                        choices=("derive", "forward_dynamics", "trigonometry", "growth"),
                        help="with --speed: only this section (repeatable)")
    parser.add_argument("--before", metavar="CHECKOUT",
                        help="with --speed or --lanes (and the lanes section of the whole "
                             "bench): another checkout of this project (e.g. a git "
                             "worktree of main) run beside this one in the same rounds")
    parser.add_argument("--lanes", action="store_true",
                        help="only the batch's vector units: instructions per run-sample "
                             "(callgrind) and runs/s (cso_codegen/bench/studies.py; JSON "
                             "also into cso_codegen/bench/data/lanes.json)")
    parser.add_argument("--baseline", action="store_true",
                        help="with --models: record the figures as the 'before' baseline")
    args = parser.parse_args(argv)
    if args.models:
        return _models(args)
    if args.speed:
        return _speed(args)
    if args.lanes:
        lanes = _lanes_section(args.before)
        print("\n".join(_lanes_table(lanes)))
        _write_json(args.json, {"lanes": lanes})
        return 0
    repeats = 1 if args.quick else 3
    results = {
        "robot": args.robot,
        "machine": {"python": platform.python_version(), "processor": platform.machine(),
                    "cpus": os.cpu_count()},
        "derive": derive_stages(args.robot, repeats),
        "c_harness": c_harness(args.robot),
        "python": python_calls(args.robot),
        "closed_loop": _optional("loop"),
        "firmware": _optional("firmware"),
        "models_vs_pinocchio": _optional("models"),
        "first_load": _optional("load"),
        "own_arms": _optional("own_arm"),
        "model_goals": _optional_goals(),
        "studies": _optional("studies"),
        "lanes": _lanes_section(args.before),
        "speed": _optional("speed"),
    }
    print(_table(results))
    _write_json(args.json, results)
    return 0


def _write_json(path: Path, results: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"\nwrote {path}")


def _models(args) -> int:
    """``bench --models``: the model-code goals against Pinocchio."""
    from .models import BASELINE, model_goals, model_goals_table

    goals = model_goals()
    print("\n".join(model_goals_table(goals)))
    if args.baseline:
        goals.pop("before", None)
    _write_json(BASELINE if args.baseline else args.json, goals)
    return 0


def _speed(args) -> int:
    """``bench --speed``: derive time, forward dynamics, trigonometry, growth."""
    from .speed import SECTIONS, growth_figure, run, table

    speed = run(quick=args.quick, before=args.before,
                sections=tuple(args.section) if args.section else SECTIONS)
    print("\n".join(table(speed)))
    if "growth" in speed:
        figure = growth_figure(speed["growth"], args.json.with_name(
            args.json.stem + "_growth.png"))
        print(f"wrote {figure}")
    _write_json(args.json, speed)
    return 0
