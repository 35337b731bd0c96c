"""Issue 24's goals, one section per point (`python -m cso_codegen bench --speed`).

0. ``derive``: the whole `python -m derive --robot R` per shipped robot: wall and CPU
   seconds (medians), and the exact count of Remez exchanges it ran (0: the fits are
   stored, ``codegen/trig_fits.json``).

1. ``forward_dynamics``: x86 instructions per state (callgrind, a batch of 10,000 through
   the generated ``<robot>_forward_dynamics_batch``) against the same function expanded
   into one SX graph (``Function.expand()``, CasADi's C of it called in the same loop),
   and both graphs' SX operation counts, on every shipped robot and the UR5, Kinova and
   Panda (``bench_models.goal_robots``).
2. ``trigonometry``: the RNEA (``inverse_dynamics``) and H, per state as in 1, with the
   flat API's sin/cos as built (AVX2 where the CPU has it), forced to two lanes
   (``-DCSO_SINCOS_NO_AVX2``) and scalar (``-DCSO_SCALAR_SINCOS``); before: libm's.
5. ``growth``: against the number of joints (2, 3, 5, 6, 7 and a 12-joint chain,
   ``GROWTH_ROBOTS``): SX operations and x86 instructions per state of H, τ and q̈, the
   model C's size, gcc -O2 CPU seconds of the folder, and µs per state of 10k-state
   batches beside Pinocchio's crba, rnea and aba; :func:`growth_figure` draws it
   (docs/GROWTH.md, docs/growth.png).

Exact counts first (instructions, operations, calls); times are medians of one run and
depend on the machine's load, which is printed with them. Nothing here is asserted by the
tests.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DERIVE_GOALS_S = {"a465_planar": 1.5, "all": 4.0}

# Runs `python -m derive` with trig._remez counted; prints the count last.
_COUNTING = """\
import runpy, sys
from cso_codegen.codegen import trig
count = [0]
fit = trig._remez
def counted(*args):
    count[0] += 1
    return fit(*args)
trig._remez = counted
sys.argv = ["derive", *sys.argv[1:]]
try:
    runpy.run_module("derive", run_name="__main__")
except SystemExit:
    pass
print("remez exchanges", count[0])
"""


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _derive_once(args: list[str], cwd: str | None) -> tuple[float, float]:
    c0, t0 = _children_cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "derive", *args], check=True, capture_output=True,
                   cwd=cwd)
    return time.perf_counter() - t0, _children_cpu() - c0


def derive_times(robots: list[str] | None = None, repeats: int = 3,
                 before: str | None = None) -> dict:
    """Per shipped robot: the command's wall and CPU seconds (medians of ``repeats``) and
    the Remez exchanges of one run (exact). ``before``: another checkout's root, whose
    `python -m derive` (its own packages, this interpreter) is run alternately with this
    one's, in the same rounds."""
    import derive

    robots = robots or sorted(derive.shipped_descriptions())
    here = str(Path(__file__).resolve().parents[2])
    trees = {"now": here, **({"before": str(Path(before).resolve())} if before else {})}
    out = {"repeats": repeats, "load_average": os.getloadavg()[0], "robots": {},
           "goals_s": DERIVE_GOALS_S, "trees": trees}
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            args = ["--robot", robot, "--out", tmp, "--quiet"]
            runs: dict[str, list] = {k: [] for k in trees}
            for _ in range(repeats):
                for key, cwd in trees.items():
                    runs[key].append(_derive_once(args, cwd))
            entry = {}
            for key, cwd in trees.items():
                counted = subprocess.run([sys.executable, "-c", _COUNTING, *args], check=True,
                                         capture_output=True, text=True, cwd=cwd).stdout
                entry[key] = {"wall_s": statistics.median(w for w, _ in runs[key]),
                              "cpu_s": statistics.median(c for _, c in runs[key]),
                              "remez_exchanges": int(counted.split()[-1])}
            out["robots"][robot] = entry
    return out


def derive_table(r: dict) -> list[str]:
    trees = list(r["trees"])
    lines = [f"0. python -m derive --robot R (whole command; median of {r['repeats']}, "
             f"alternating {' / '.join(trees)}; load average {r['load_average']:.1f})",
             f"  {'robot':<16s} {'tree':<7s} {'wall s':>7s} {'CPU s':>7s} "
             f"{'Remez exchanges':>16s}  goal"]
    for robot, per in r["robots"].items():
        goal = r["goals_s"].get(robot, r["goals_s"]["all"])
        for key in trees:
            m = per[key]
            lines.append(f"  {robot:<16s} {key:<7s} {m['wall_s']:7.2f} {m['cpu_s']:7.2f} "
                         f"{m['remez_exchanges']:16d}  <= {goal:g} s")
    return lines


STATES = 10_000
SEED = 24
FD_GOAL = 1.1  # shipped FD instructions <= 1.1 x the expanded graph's

_HARNESS = """\
#include <stdio.h>
#include <stdlib.h>
#include "{header}"
{decl}
static casadi_int iw[{iw}];
static casadi_real w[{w}];

__attribute__((noinline)) int run_batch(long count, const casadi_real *in, casadi_real *out)
{{
{body}
}}

int main(int argc, char **argv)
{{
    long count = atol(argv[2]), k;
    casadi_real *in = malloc(sizeof(casadi_real) * count * {n_in});
    casadi_real *out = malloc(sizeof(casadi_real) * count * {n_out});
    double sum = 0;
    FILE *f = fopen(argv[1], "rb");
    (void)argc;
    if (f == NULL || fread(in, sizeof(casadi_real), count * {n_in}, f) != (size_t)(count * {n_in}))
        return 2;
    fclose(f);
    if (run_batch(count, in, out) != 0)
        return 3;
    for (k = 0; k < count * {n_out}; ++k)
        sum += out[k];
    printf("%.17g\\n", sum);
    return 0;
}}
"""


def _loop_body(symbol: str, fn, n_in: int, n_out: int) -> str:
    """A loop calling CasADi's ``symbol`` once per state, arguments back to back."""
    offsets, lines = 0, []
    for i in range(fn.n_in()):
        lines.append(f"        arg[{i}] = in + k * {n_in} + {offsets};")
        offsets += fn.nnz_in(i)
    return (f"    const casadi_real *arg[{max(fn.sz_arg(), 1)}];\n"
            f"    casadi_real *res[{max(fn.sz_res(), 1)}];\n    long k;\n"
            f"    for (k = 0; k < count; ++k) {{\n" + "\n".join(lines) + "\n"
            f"        res[0] = out + k * {n_out};\n"
            f"        if ({symbol}(arg, res, iw, w, 0) != 0) return 1;\n    }}\n    return 0;")


def _callgrind_total(exe: Path, data: Path, count: int, tmp: Path) -> int:
    out = tmp / f"callgrind.{exe.name}"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                    "--toggle-collect=run_batch", str(exe), str(data), str(count)],
                   check=True, capture_output=True)
    for line in out.read_text().splitlines():
        if line.startswith(("totals:", "summary:")):
            return int(line.split()[1])
    raise RuntimeError(f"no totals in {out}")


def sx_ops(fn) -> int:
    """Arithmetic SX operations of ``fn`` (SX; inputs, outputs, constants not counted)."""
    import casadi as ca

    skip = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER)
    return sum(fn.instruction_id(k) not in skip for k in range(fn.n_instructions()))


def shipped_ops(fn) -> int:
    """SX operations the C of ``fn`` executes per call: its own (an SX function) or those
    of every SX function its MX body calls, once per call."""
    if fn.is_a("SXFunction"):
        return sx_ops(fn)
    total = 0
    for k in range(fn.n_instructions()):
        if fn.instruction_id(k) == __import__("casadi").OP_CALL:
            total += shipped_ops(fn.instruction_MX(k).which_function())
    return total


def _inputs(fn, count: int):
    """Random inputs of ``fn`` for ``count`` states (a numpy array)."""
    import numpy as np

    rng = np.random.default_rng(SEED)
    cols = []
    for i in range(fn.n_in()):
        size = fn.nnz_in(i)
        cols.append(rng.uniform(-np.pi, np.pi, (count, size)) if fn.name_in(i) == "q"
                    else rng.normal(size=(count, size)))
    return np.ascontiguousarray(np.hstack(cols))


def per_state(folder: Path, names: list[str], count: int = STATES,
              expanded: bool = True, cflags: tuple[str, ...] = ()) -> dict:
    """For each function of ``names`` in the generated robot ``folder``: callgrind
    instructions per state of its ``_batch`` entry and, with ``expanded``, of its
    expanded SX graph called in the same kind of loop; SX operations of both."""
    import json

    import casadi as ca

    from ..codegen.casadi_c import casadi_sources
    from ..runtime.load.compiled import compiler

    cc = compiler()
    manifest = json.loads((folder / "manifest.json").read_text())
    robot = manifest["robot"]
    by_name = {fn.name(): fn for fn in ca.FileDeserializer(
        str(folder / "functions.casadi")).unpack()}
    sources = sorted(str(p) for p in folder.glob("*.c"))
    out = {}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for name in names:
            symbol = f"{robot}_{name}"
            fn = by_name[symbol]
            n_in, n_out = sum(fn.nnz_in(i) for i in range(fn.n_in())), fn.nnz_out(0)
            data = tmp / f"{name}.bin"
            _inputs(fn, count).tofile(data)
            entry = {"shipped_ops": shipped_ops(fn)}
            harness = tmp / f"{name}_shipped.c"
            harness.write_text(_HARNESS.format(
                header=f"{robot}_flat.h", decl="", iw=1, w=1, n_in=n_in, n_out=n_out,
                body=f"    return {symbol}_batch(count, in, out);"))
            exe = tmp / f"{name}_shipped"
            subprocess.run([cc, "-std=c99", "-O2", *cflags, "-I", str(folder), "-o", str(exe),
                            str(harness), *sources, "-lm"], check=True, capture_output=True)
            entry["shipped_instructions"] = _callgrind_total(exe, data, count, tmp) / count
            if expanded:
                ex = fn.expand(f"{symbol}_expanded", {"cse": True}) if not fn.is_a(
                    "SXFunction") else ca.Function(f"{symbol}_expanded", fn.sx_in(),
                                                   fn.call(fn.sx_in()), {"cse": True})
                unit = f"{name}_expanded"
                for fname, text in casadi_sources(unit, {name: ex}, hoist=True).items():
                    (tmp / fname).write_bytes(text)
                harness = tmp / f"{name}_expanded_main.c"
                harness.write_text(_HARNESS.format(
                    header=f"{unit}.h", decl="", iw=max(ex.sz_iw(), 1),
                    w=max(ex.sz_w(), 1), n_in=n_in, n_out=n_out,
                    body=_loop_body(ex.name(), ex, n_in, n_out)))
                exe = tmp / f"{name}_expanded"
                subprocess.run([cc, "-std=c99", "-O2", "-I", str(tmp), "-o", str(exe),
                                str(harness), str(tmp / f"{unit}.c"), "-lm"], check=True,
                               capture_output=True)
                entry["expanded_ops"] = sx_ops(ex)
                entry["expanded_instructions"] = _callgrind_total(exe, data, count, tmp) / count
                entry["ratio"] = entry["shipped_instructions"] / entry["expanded_instructions"]
            out[name] = entry
    return out


def _speed_robots() -> list[tuple[str, Path | None, Path | None]]:
    """(name, generated folder or None, spec to generate from or None): the shipped robots
    (their generated/ folders) and the goal robots of bench_models that are not shipped."""
    import derive

    from .models import goal_robots

    root = Path(__file__).resolve().parents[2] / "generated"
    shipped = sorted(derive.shipped_descriptions())
    rows = [(name, root / name, None) for name in shipped]
    rows += [(desc.name, None, spec) for desc, spec in goal_robots() if desc.name not in shipped]
    return rows


def _folders(tmp: Path, before: str | None):
    """Per robot of :func:`_speed_robots`: {"now": folder, "before": folder} (before: the
    other checkout's generated/ folder, or its `python -m derive` of the spec)."""
    trees = {"now": None, **({"before": str(Path(before).resolve())} if before else {})}
    for robot, folder, spec in _speed_robots():
        out = {}
        for key, cwd in trees.items():
            if folder is not None:
                out[key] = folder if cwd is None else Path(cwd) / "generated" / robot
                continue
            target = tmp / key
            subprocess.run([sys.executable, "-m", "derive", "--quiet", "--spec", str(spec),
                            "--out", str(target)], check=True, capture_output=True, cwd=cwd)
            out[key] = target / robot
        yield robot, out


def forward_dynamics(count: int = STATES, names=("forward_dynamics",),
                     before: str | None = None) -> dict:
    """Section 1: ``per_state`` of ``names`` on every robot of :func:`_speed_robots`, in
    this checkout and (``before``) another one, measured by this code in this run."""
    import shutil

    if shutil.which("valgrind") is None:
        return {"skipped": "valgrind is not installed"}
    out = {"states": count, "goal_ratio": FD_GOAL, "robots": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for robot, folders in _folders(Path(tmp), before):
            out["robots"][robot] = {key: per_state(folder, list(names), count)
                                    for key, folder in folders.items()}
    return out


def fd_table(r: dict) -> list[str]:
    if "skipped" in r:
        return [f"1. forward dynamics: skipped ({r['skipped']})"]
    lines = [f"1. forward dynamics, x86 instructions per state (callgrind, batch of "
             f"{r['states']}, gcc -O2) and SX operations: shipped vs its expanded graph; "
             f"goal ratio <= {r['goal_ratio']:g}",
             f"  {'robot':<16s} {'tree':<7s} {'shipped':>9s} {'expanded':>9s} {'ratio':>6s} "
             f"{'ops shipped':>12s} {'ops expanded':>13s}"]
    for robot, per in r["robots"].items():
        for key, fns in per.items():
            m = fns["forward_dynamics"]
            lines.append(f"  {robot:<16s} {key:<7s} {m['shipped_instructions']:9.0f} "
                         f"{m['expanded_instructions']:9.0f} {m['ratio']:6.2f} "
                         f"{m['shipped_ops']:12d} {m['expanded_ops']:13d}")
    return lines


RNEA_GOAL = 1100  # UR5 inverse dynamics, x86 instructions per state
TRIG_BUILDS = {"as built": (), "2 lanes": ("-DCSO_SINCOS_NO_AVX2",),
               "scalar": ("-DCSO_SCALAR_SINCOS",)}


def trigonometry(count: int = STATES, before: str | None = None) -> dict:
    """Section 2: ``inverse_dynamics`` and ``inertia`` per state on every robot, in each
    build of ``TRIG_BUILDS`` (this checkout) and as built in ``before``."""
    import shutil

    if shutil.which("valgrind") is None:
        return {"skipped": "valgrind is not installed"}
    names = ["inverse_dynamics", "inertia"]
    out = {"states": count, "goal_ur5_rnea": RNEA_GOAL, "robots": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for robot, folders in _folders(Path(tmp), before):
            rows = {}
            for build, flags in TRIG_BUILDS.items():
                rows[f"now, {build}"] = per_state(folders["now"], names, count,
                                                  expanded=False, cflags=flags)
            if "before" in folders:
                rows["before"] = per_state(folders["before"], names, count, expanded=False)
            out["robots"][robot] = rows
    return out


def trig_table(r: dict) -> list[str]:
    if "skipped" in r:
        return [f"2. trigonometry: skipped ({r['skipped']})"]
    lines = [f"2. one sin/cos pair per joint and state from the flat API's routine: x86 "
             f"instructions per state (callgrind, batch of {r['states']}); goal UR5 RNEA "
             f"<= {r['goal_ur5_rnea']}",
             f"  {'robot':<16s} {'build':<20s} {'RNEA':>7s} {'H':>7s} {'RNEA ops':>9s}"]
    for robot, rows in r["robots"].items():
        for build, m in rows.items():
            lines.append(f"  {robot:<16s} {build:<20s} "
                         f"{m['inverse_dynamics']['shipped_instructions']:7.0f} "
                         f"{m['inertia']['shipped_instructions']:7.0f} "
                         f"{m['inverse_dynamics']['shipped_ops']:9d}")
    return lines


#: (joints, spec): a shipped robot's name, or a path from the repository root.
GROWTH_ROBOTS = ((2, "two_link_planar"), (3, "a465_planar"), (5, "tests/data/arm5_dh.toml"),
                 (6, "ur5:ur_description/urdf/ur5_robot.urdf"), (7, "tests/data/panda_dh.toml"),
                 (12, "cso_codegen/bench/data/chain12_dh.toml"))
GROWTH_FUNCTIONS = {"H": "inertia", "RNEA": "inverse_dynamics", "FD": "forward_dynamics"}


def _growth_spec(where: str) -> Path | None:
    import derive

    from .models import example_robot_data

    root = Path(__file__).resolve().parents[2]
    if where in derive.shipped_descriptions():
        return Path(derive.shipped_descriptions()[where])
    if where.startswith("ur5:"):
        erd = example_robot_data()
        path = erd / where.removeprefix("ur5:") if erd else root / "tests/data/urdf/ur5_robot.urdf"
        return path if path.is_file() else None
    path = root / where
    return path if path.is_file() else None


def growth(count: int = STATES, build_repeats: int = 1) -> dict:
    """Section 5, one row per robot of ``GROWTH_ROBOTS`` generated afresh by this
    checkout."""
    import numpy as np

    import derive

    from ..runtime.load.compiled import compiler
    from ..runtime.load.loader import load_robot
    from .models import _batch_speed, _build_seconds, _pinocchio_reference, _states, snapped_angles

    reference = _pinocchio_reference()
    out = {"states": count, "load_average": os.getloadavg()[0], "robots": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for _joints, where in GROWTH_ROBOTS:
            spec = _growth_spec(where)
            if spec is None:
                continue
            desc = derive.load_description(spec)
            t0 = _children_cpu()
            subprocess.run([sys.executable, "-m", "derive", "--quiet", "--spec", str(spec),
                            "--out", tmp], check=True, capture_output=True)
            derive_cpu = _children_cpu() - t0
            folder = Path(tmp) / desc.name
            counts = per_state(folder, list(GROWTH_FUNCTIONS.values()), count, expanded=False)
            row = {"joints": desc.dof, "derive_cpu_s": derive_cpu,
                   "model_c_kB": (folder / f"{desc.name}_model.c").stat().st_size / 1e3,
                   "gcc_s": _build_seconds(folder, compiler(), build_repeats),
                   "ops": {k: counts[v]["shipped_ops"] for k, v in GROWTH_FUNCTIONS.items()},
                   "instructions": {k: counts[v]["shipped_instructions"]
                                    for k, v in GROWTH_FUNCTIONS.items()}}
            if reference is not None:
                robot = load_robot(desc.name, backend="compiled", root=Path(tmp))
                ref = reference.Reference.from_description(snapped_angles(desc),
                                                           from_urdf=False)
                q, qd = _states(desc, count, 20061)
                tau = np.random.default_rng(20062).normal(size=q.shape)
                speed = _batch_speed(robot, ref, q, qd, tau)
                row["us_per_state"] = {k: speed[k]["generated_us"] for k in GROWTH_FUNCTIONS}
                row["pinocchio_us_per_state"] = {k: speed[k]["pinocchio_us"]
                                                 for k in GROWTH_FUNCTIONS}
            out["robots"][desc.name] = row
    return out


def growth_table(r: dict) -> list[str]:
    lines = [f"5. growth with the number of joints (batch of {r['states']}; load average "
             f"{r['load_average']:.1f}): SX ops / x86 instructions per state / µs per state "
             "(Pinocchio µs: crba, rnea, aba)",
             f"  {'robot':<16s} {'n':>2s} {'model.c kB':>10s} {'gcc s':>6s} "
             f"{'ops H/RNEA/FD':>16s} {'instr H/RNEA/FD':>19s} {'µs H/RNEA/FD':>20s} "
             f"{'Pinocchio µs':>20s}"]
    for robot, m in r["robots"].items():
        ops = "/".join(f"{m['ops'][k]}" for k in GROWTH_FUNCTIONS)
        ins = "/".join(f"{m['instructions'][k]:.0f}" for k in GROWTH_FUNCTIONS)
        us = "/".join(f"{m['us_per_state'][k]:.2f}" for k in GROWTH_FUNCTIONS) \
            if "us_per_state" in m else "-"
        pin = "/".join(f"{m['pinocchio_us_per_state'][k]:.2f}" for k in GROWTH_FUNCTIONS) \
            if "pinocchio_us_per_state" in m else "-"
        lines.append(f"  {robot:<16s} {m['joints']:2d} {m['model_c_kB']:10.0f} "
                     f"{m['gcc_s']:6.2f} {ops:>16s} {ins:>19s} {us:>20s} {pin:>20s}")
    return lines


def growth_figure(r: dict, path: Path) -> Path:
    """µs per state (ours and Pinocchio's) and SX operations against the number of
    joints, as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted(r["robots"].values(), key=lambda m: m["joints"])
    n = [m["joints"] for m in rows]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for k, style in zip(GROWTH_FUNCTIONS, ("o-", "s-", "^-")):
        if all("us_per_state" in m for m in rows):
            line, = left.plot(n, [m["us_per_state"][k] for m in rows], style, label=f"{k} (ours)")
            left.plot(n, [m["pinocchio_us_per_state"][k] for m in rows], style[0] + "--",
                      color=line.get_color(), label=f"{k} (Pinocchio)")
        right.plot(n, [m["ops"][k] for m in rows], style, label=f"{k} SX ops")
        right.plot(n, [m["instructions"][k] for m in rows], style[0] + ":",
                   label=f"{k} x86 instr/state")
    left.set(xlabel="joints", ylabel="µs per state (batch of 10k)", yscale="log",
             title="time per state")
    right.set(xlabel="joints", ylabel="count", yscale="log", title="exact counts")
    for ax in (left, right):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


SECTIONS = ("derive", "forward_dynamics", "trigonometry", "growth")


def run(quick: bool = False, before: str | None = None, sections=SECTIONS) -> dict:
    """The ``sections`` asked for; ``before``: a checkout to run beside this one where a
    section can (``derive``, ``forward_dynamics``, ``trigonometry``)."""
    makers = {"derive": lambda: derive_times(repeats=1 if quick else 3, before=before),
              "forward_dynamics": lambda: forward_dynamics(before=before),
              "trigonometry": lambda: trigonometry(before=before),
              "growth": lambda: growth(build_repeats=1 if quick else 3)}
    return {name: makers[name]() for name in sections}


def table(r: dict) -> list[str]:
    lines: list[str] = []
    for key, render in (("derive", derive_table), ("forward_dynamics", fd_table),
                        ("trigonometry", trig_table), ("growth", growth_table)):
        if key in r:
            lines += render(r[key])
    return lines
