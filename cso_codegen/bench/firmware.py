"""How fast the firmware controller step is: `run()` for `python -m cso_codegen bench`.

For the generated ``<robot>_cso_step`` (double, and single precision when the
robot has a float kernel), built with ``cc -std=c99 -O2`` on this machine:

- ``ns_per_step``: median over repeats of the mean wall time per step of a C loop
  (``ns_per_step_best``: the fastest repeat; wall times move with the machine's load);
- ``instructions_per_step``: ``valgrind --tool=callgrind`` with collection toggled on
  inside the step only (the step and everything it calls), divided by the steps run;
- ``breakdown``: the same instructions per step split by function (self cost), which is
  what says where the time goes (CasADi's kernel arithmetic, the joint sin/cos, the
  wrapper's checks, libm);
- ``cortex_m4f``: .text/.data/.bss of the controller objects for an
  ``arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os`` build;
- ``target``: the float step on an emulated Cortex-M4F (QEMU ``mps2-an386``), for
  a465_planar and the six-axis a465, at -Os and -O2: Thumb-2 instructions per step
  (exact, from QEMU's instruction trace; and calibrated, from SysTick under
  ``-icount shift=0``, which includes the call's argument setup), the instruction mix and
  a cycle estimate from it (model in :func:`cso_codegen.codegen.target_m4f.cycle_estimate`),
  .text/.data/.bss, and the stack of one step (painted in emulation, and gcc's
  ``-fstack-usage`` of the step function), each against its guard (``TARGET_GUARDS``).

Prints nothing; returns a dict. A tool that is missing yields a ``skipped`` entry.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from ..codegen import target_m4f
from ..runtime.load.artifacts import ArtifactError, Artifacts, find_artifacts
from ..runtime.load.compiled import compiler

# Regression guards, not goals: the x86-64 double step as measured when the x86 goal of
# 500 instructions was retired (below the floor of the CasADi-printed graph), and the
# Cortex-M4F figures of the float step (-Os and -O2 alike).
X86_GUARD = {"instructions_per_step": 1040}
TARGET_ROBOTS = ("a465_planar", "a465")
# Measured (QEMU trace, -Os / -O2): a465_planar 741 / 791 instructions, 360 / 336 B of
# stack, 5,629 / 6,799 B of .text; a465 1,943 / 2,145, 584 / 592 B, 9,989 / 13,191 B.
# text: +1 KiB for sin_cos's own reduction beyond its range (no libm sinf/cosf), 2 copies
TARGET_GUARDS = {"a465_planar": {"instructions": 850, "stack": 768, "text": 9216},
                 "a465": {"instructions": 2250, "stack": 1024, "text": 16384}}
TARGET_OPTS = ("-Os", "-O2")
ARM_FLAGS = (*target_m4f.ARM_CFLAGS, "-Os")
_ANNOTATE_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.+?)\s*$")


def _artifacts(robot: str, root, workdir: Path) -> tuple[Artifacts, str]:
    """The generated robot and where it comes from (reported in the results): ``root``'s,
    or regenerated into ``workdir`` when it is not there or has no firmware API yet."""
    try:
        art = find_artifacts(robot, root)
    except ArtifactError as exc:
        why = str(exc)
    else:
        if "firmware" in art.manifest:
            return art, str(art.folder)
        why = f"{art.folder} has no firmware API"
    out = workdir / "generated"
    subprocess.run([sys.executable, "-m", "derive", "--robot", robot, "--out", str(out),
                    "--quiet"], check=True, capture_output=True,
                   cwd=Path(__file__).resolve().parents[2])
    return find_artifacts(robot, out), f"regenerated in a temporary folder ({why})"


def _gains_and_pose(art: Artifacts) -> tuple[dict, list[float]]:
    """The paper's gains and joint guess for its robot; unit gains and joints off mid-range
    else."""
    n = int(art.manifest["dof"])
    layout = art.manifest["controller"]["gain_layout"]
    joints = art.manifest["plant"]["joints"]
    # Mid-range is singular for many arms (a wrist at 0): 15 % of the range off it,
    # alternating in sign (conditioning 0.18 on the a465).
    q = [0.5 * (j["lower"] + j["upper"]) + 0.15 * (j["upper"] - j["lower"]) * (-1) ** i
         for i, j in enumerate(joints)]
    values = {e["name"]: [1.0] * e["size"] for e in layout}
    values.update(k=[0.01], sign_eps=[0.0])
    from ..runtime.experiment.definition import paper_experiment

    experiment = paper_experiment()
    if experiment.robot == art.robot:
        vector = experiment.gains().vector(n, layout)
        values = {e["name"]: [float(v) for v in vector[e["offset"]:e["offset"] + e["size"]]]
                  for e in layout}
        q = list(experiment.joint_guess)
    return ({k: [repr(float(v)) for v in vals] for k, vals in values.items()},
            [repr(float(v)) for v in q])


def _harness(art: Artifacts, steps: int, repeats: int) -> str:
    import jinja2

    from ..codegen.emit import templates_dir

    fw = art.manifest["firmware"]
    gain_values, q = _gains_and_pose(art)
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates_dir())),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    return env.get_template("firmware_bench.c.j2").render(
        robot=art.robot, api=fw["api"], files={"header": fw["header"]},
        dof=int(art.manifest["dof"]), gains=art.manifest["controller"]["gain_layout"],
        gain_values=gain_values, q=q, steps=steps, repeats=repeats)


def _callgrind(exe: Path, symbol: str, steps: int, tmp: Path) -> dict:
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        return {"skipped": "valgrind is not installed"}
    out = tmp / f"callgrind.{exe.name}"
    subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}",
                    f"--toggle-collect={symbol}", str(exe), "count", str(steps)],
                   check=True, capture_output=True)
    totals = None
    for line in out.read_text().splitlines():
        if line.startswith(("totals:", "summary:")):
            totals = int(line.split()[1])
    breakdown = {}
    annotate = shutil.which("callgrind_annotate")
    if annotate:
        text = subprocess.run([annotate, "--threshold=100", "--inclusive=no", str(out)],
                              check=True, capture_output=True, text=True).stdout
        for line in text.splitlines():
            match = _ANNOTATE_LINE.match(line)
            if match and "PROGRAM TOTALS" not in line:
                name = match.group(2).split(":")[-1].split(" [")[0]
                breakdown[name] = breakdown.get(name, 0.0) + int(
                    match.group(1).replace(",", "")) / steps
    return {"instructions_per_step": (totals or 0) / steps,
            "breakdown": dict(sorted(breakdown.items(), key=lambda kv: -kv[1]))}


def _group(name: str) -> str:
    """Which part of the step a function of the callgrind breakdown belongs to."""
    if "kernel" in name or "casadi" in name:
        return "CasADi kernel (cso_step_kernel arithmetic)"
    if "trig" in name or "sin_cos" in name:
        return "joint sin/cos (sin_cos, the wrapper's polynomial)"
    if "cso_step" in name or name in ("all_finite", "classify_inputs", "fail"):
        return "wrapper (checks, wiring, state copy)"
    return "libm (sin/cos/exp/...)"


def _dominant(breakdown: dict) -> str:
    """One line: shares of the kernel, the joint trig, the wrapper and libm in the step."""
    total = sum(breakdown.values()) or 1.0
    groups: dict[str, float] = {}
    for name, count in breakdown.items():
        group = _group(name)
        groups[group] = groups.get(group, 0.0) + count
    return ", ".join(f"{k}: {100 * v / total:.0f} %" for k, v in
                     sorted(groups.items(), key=lambda kv: -kv[1]))


def kernel_graph(art: Artifacts) -> dict:
    """Operations of the step kernel's SX graph (the work CasADi's C has to do), by kind.

    ``arithmetic`` counts every operation that computes a value (+, ×, sqrt, a
    comparison …); ``constants``, ``inputs`` and ``outputs`` the loads and stores.
    Dividing the kernel's measured instructions by the total says how much the printed
    C costs per operation of the graph.
    """
    import casadi as ca

    symbol = art.manifest["firmware"]["kernels"]["double"]["step"]["symbol"]
    functions = ca.FileDeserializer(str(art.path("functions.casadi"))).unpack()
    fn = next(f for f in functions if f.name() == symbol)
    ids = [fn.instruction_id(k) for k in range(fn.n_instructions())]
    counts = {"inputs": ids.count(ca.OP_INPUT), "outputs": ids.count(ca.OP_OUTPUT),
              "constants": ids.count(ca.OP_CONST)}
    counts["arithmetic"] = len(ids) - sum(counts.values())
    return {"symbol": symbol, **counts}


def _arm_sizes(art: Artifacts, tmp: Path) -> dict:
    gcc, size = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-size")
    fw = art.manifest["firmware"]
    if gcc is None or size is None:
        return {"skipped": "arm-none-eabi-gcc is not installed"}
    if not fw["sources"]["single"]:
        return {"skipped": f"no single-precision kernel: {fw['single_precision']}"}
    name = art.robot.upper()
    objects = []
    for src in fw["sources"]["single"]:
        obj = tmp / (Path(src).stem + ".arm.o")
        subprocess.run([gcc, *ARM_FLAGS, f"-D{name}_CSO_SINGLE", "-I", str(art.folder), "-c",
                        str(art.path(src)), "-o", str(obj)], check=True, capture_output=True)
        objects.append(obj)
    text = subprocess.run([size, *map(str, objects)], check=True, capture_output=True,
                          text=True).stdout.splitlines()[1:]
    per = {Path(line.split()[-1]).name: dict(zip(("text", "data", "bss"),
                                                 map(int, line.split()[:3])))
           for line in text}
    total = {k: sum(v[k] for v in per.values()) for k in ("text", "data", "bss")}
    return {"flags": " ".join(ARM_FLAGS), "objects": per, "total": total,
            "guard": {"text": TARGET_GUARDS.get(art.robot, {}).get("text"),
                      "data_plus_bss": 0}}


def _object_sizes(art: Artifacts, opt: str, tmp: Path) -> tuple[dict, dict]:
    """(.text/.data/.bss summed over the float firmware objects, -fstack-usage by function)."""
    gcc, size = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-size")
    objects, usage = [], {}
    for src in art.manifest["firmware"]["sources"]["single"]:
        obj = tmp / f"{Path(src).stem}{opt}.o"
        subprocess.run([gcc, *target_m4f.ARM_CFLAGS, opt, "-fstack-usage",
                        f"-D{art.robot.upper()}_CSO_SINGLE", "-I", str(art.folder), "-c",
                        str(art.path(src)), "-o", str(obj)], check=True, capture_output=True)
        objects.append(obj)
        for line in obj.with_suffix(".su").read_text().splitlines():
            where, nbytes, _kind = line.split("\t")
            usage[where.rsplit(":", 1)[-1]] = int(nbytes)
    rows = subprocess.run([size, *map(str, objects)], check=True, capture_output=True,
                          text=True).stdout.splitlines()[1:]
    total = {k: sum(int(r.split()[i]) for r in rows) for i, k in enumerate(("text", "data",
                                                                              "bss"))}
    return total, usage


def bench_replay(art: Artifacts, steps: int) -> target_m4f.Replay:
    """The x86 harness's gains and joint guess (the paper's, or defaults), q[0] moving by
    1e-7 rad a sample, the reference at rest at f(q(0)), observer started at x_d."""
    from .. import load_robot

    gain_values, q = _gains_and_pose(art)
    layout = art.manifest["controller"]["gain_layout"]
    gains = [float(v) for e in layout for v in gain_values[e["name"]]]
    q0 = [float(v) for v in q]
    fk = load_robot(art.robot, backend="compiled", root=art.folder.parent).fk
    x_d = [float(v) for v in fk(q0)]
    return target_m4f.Replay(
        q=[[q0[0] + 1e-7 * (k + 1), *q0[1:]] for k in range(steps)], gains=gains,
        sample_period=1e-3, min_conditioning=0.0, start=x_d, goal=x_d, t_final=1.0)


def target_figures(art: Artifacts, steps: int = 500, traced: int = 20) -> dict:
    """The float step of ``art`` on the emulated Cortex-M4F, at -Os and -O2 (see above)."""
    symbol = art.manifest["firmware"]["api"]["step"]
    out = {"guard": TARGET_GUARDS.get(art.robot)}
    with target_m4f.temp_folder() as name:
        tmp = Path(name)
        target_m4f.write_support(tmp, art.manifest)
        harness = target_m4f.write_replay(tmp, art.manifest, bench_replay(art, steps))
        short = tmp / "short"
        short.mkdir()
        target_m4f.write_support(short, art.manifest)
        traced_harness = target_m4f.write_replay(short, art.manifest,
                                                 bench_replay(art, traced))
        for opt in TARGET_OPTS:
            elf = target_m4f.build_image(tmp, art.folder, art.manifest, harness, opt,
                                         f"bench{opt}")
            run = target_m4f.parse_replay(target_m4f.run_image(elf, "-icount", "shift=0"),
                                          steps)
            elf_short = target_m4f.build_image(short, art.folder, art.manifest,
                                               traced_harness, opt, f"trace{opt}")
            exact = target_m4f.cycle_estimate(
                target_m4f.exact_steps(elf_short, symbol, short), elf_short)
            sizes, usage = _object_sizes(art, opt, tmp)
            out[opt] = {"instructions_exact": exact["instructions"],
                        "instructions_calibrated": run.instructions,
                        "instructions_per_tick": run.calibration,
                        "steps": {"calibrated": steps, "exact": traced},
                        "mix": exact["mix"], "cycles": exact["cycles"],
                        "cycle_model": exact["model"], "sizes": sizes,
                        "stack_painted": run.stack,
                        "stack_usage_step_frame": usage.get(symbol),
                        "stack_usage": usage}
    return out


def target_section(root) -> dict:
    """:func:`target_figures` of every robot of ``TARGET_ROBOTS``, or why not."""
    missing = target_m4f.missing_tools()
    if missing:
        return {"skipped": missing}
    robots, sources = {}, {}
    with tempfile.TemporaryDirectory() as tmp_name:
        for robot in TARGET_ROBOTS:
            art, sources[robot] = _artifacts(robot, root, Path(tmp_name))
            robots[robot] = target_figures(art)
    return {"machine": "QEMU mps2-an386 (Cortex-M4F), float build",
            "flags": " ".join(target_m4f.ARM_CFLAGS), "robots": robots, "artifacts": sources,
            "method": "exact: QEMU -singlestep -d exec trace, from the step's first "
                      "instruction until control is back in main; calibrated: SysTick "
                      "under -icount shift=0 (40 instructions a tick, checked against a "
                      "loop of known length), mean over the steps, includes the call"}


# --- every core (cso_codegen/codegen/targets.py) ----------------------------------------

CORE_ROWS = ("cortex-m3", "cortex-m4f", "cortex-m7", "cortex-m7 double", "cortex-m33",
             "rv32imafc", "rv32imafdc double")
# Regression guards of the per-core figures (instructions per step, bytes of stack and of
# .text), above the figures measured at -Os and -O2 (README, "On every core"); the text
# guards of the float rows +1 KiB for sin_cos's own large-argument reduction, the M7
# double's for the double firmware's own atan2 and exp (issue 23).
CORE_GUARDS = {
    "cortex-m3": {"a465_planar": {"instructions": 15500, "stack": 768, "text": 11264},
                  "a465": {"instructions": 60000, "stack": 1024, "text": 21504}},
    "cortex-m4f": {"a465_planar": {"instructions": 850, "stack": 768, "text": 9216},
                   "a465": {"instructions": 2250, "stack": 1024, "text": 16384}},
    "cortex-m7": {"a465_planar": {"instructions": 850, "stack": 768, "text": 9216},
                  "a465": {"instructions": 2250, "stack": 1024, "text": 16384}},
    "cortex-m7 double": {"a465_planar": {"instructions": 1150, "stack": 1024, "text": 12288},
                         "a465": {"instructions": 3100, "stack": 1536, "text": 20480}},
    "cortex-m33": {"a465_planar": {"instructions": 850, "stack": 768, "text": 9216},
                   "a465": {"instructions": 2250, "stack": 1024, "text": 16384}},
    "rv32imafc": {"a465_planar": {"instructions": 1300, "stack": 768, "text": 11264},
                  "a465": {"instructions": 3100, "stack": 1024, "text": 19456}},
    # measured 1,366 / 3,599 instructions at -Os, 1,451 / 3,797 at -O2
    "rv32imafdc double": {"a465_planar": {"instructions": 1600, "stack": 768, "text": 12288},
                          "a465": {"instructions": 4200, "stack": 1536, "text": 20480}},
}


def core_figures(art: Artifacts, core, precision: str = "single", steps: int = 500,
                 traced: int = 20, opts=TARGET_OPTS) -> dict:
    """The step of ``art`` on ``core`` (a ``targets.Core``) at -Os and -O2: instructions
    (exact from a trace of ``traced`` steps, and calibrated over ``steps``), instruction
    mix, a cycle estimate, .text/.data/.bss of the firmware objects, painted stack."""
    from ..codegen import targets

    symbol = art.manifest["firmware"]["api"]["step"]
    out = {}
    with targets.temp_folder() as name:
        tmp = Path(name)
        short = tmp / "short"
        short.mkdir()
        for folder in (tmp, short):
            targets.write_support(folder, art.manifest, core)
        harness = targets.write_replay(tmp, art.manifest, bench_replay(art, steps), precision)
        traced_harness = targets.write_replay(short, art.manifest, bench_replay(art, traced),
                                              precision)
        for opt in opts:
            elf = targets.build_image(core, tmp, art.folder, art.manifest, harness, opt,
                                      f"bench{opt}", precision)
            run = targets.parse_replay(targets.run_image(core, elf), steps)
            elf_short = elf if traced == steps else targets.build_image(
                core, short, art.folder, art.manifest, traced_harness, opt, f"trace{opt}",
                precision)
            exact = targets.cycle_estimate(
                core, targets.exact_steps(core, elf_short, symbol, short), elf_short)
            objects = []
            for src in targets.firmware_sources(art.folder, art.manifest, precision):
                obj = tmp / f"{src.stem}{opt}.o"
                targets._run([core.prefix + "gcc", "-std=c99", *core.cflags,
                              "-fno-math-errno", opt, *targets._define(art.manifest, precision),
                              "-I", str(art.folder), "-c", str(src), "-o", str(obj)], "gcc")
                objects.append(obj)
            out[opt] = {"instructions_exact": exact["instructions"],
                        "instructions_calibrated": run.instructions,
                        "instructions_per_tick": run.calibration,
                        "steps": {"calibrated": steps, "exact": traced},
                        "mix": exact["mix"], "cycles": exact["cycles"],
                        "cycle_model": exact["model"], "sizes": targets.sizes(core, objects),
                        "stack_painted": run.stack,
                        "soft_float_helpers": targets.soft_float_helpers(core, elf)}
    return out


def cores_section(root=None, robots=TARGET_ROBOTS) -> dict:
    """:func:`core_figures` of every row of ``CORE_ROWS`` and robot, or why not."""
    from ..codegen import targets

    rows = {}
    with tempfile.TemporaryDirectory() as tmp_name:
        arts = {robot: _artifacts(robot, root, Path(tmp_name))[0] for robot in robots}
        for row in CORE_ROWS:
            core = targets.CORES[row.split()[0]]
            missing = targets.missing_tools(core)
            if missing:
                rows[row] = {"skipped": missing}
                continue
            precision = "double" if row.endswith("double") else "single"
            rows[row] = {"machine": " ".join(core.machine[:2] + core.machine[2:4]
                                             if core.arch == "riscv" else core.machine[:2]),
                         "flags": " ".join(core.cflags), "precision": precision,
                         "guard": CORE_GUARDS[row],
                         "robots": {robot: core_figures(art, core, precision)
                                    for robot, art in arts.items()}}
    return rows


def core_table(section: dict) -> str:
    """The per-core table of :func:`cores_section`, as the README prints it."""
    lines = [f"{'core (QEMU board)':<30} {'robot':<12} {'opt':<4} {'instr/step':>10} "
             f"{'cycles/step (est.)':>19} {'.text B':>8} {'stack B':>8} {'.data+.bss':>10}"]
    for row, entry in section.items():
        if "skipped" in entry:
            lines.append(f"{row:<30} skipped: {entry['skipped']}")
            continue
        label = f"{row} ({entry['machine'].split()[1]})"
        for robot, figures in entry["robots"].items():
            for opt in TARGET_OPTS:
                f = figures[opt]
                low, high = f["cycles"]
                cycles = f"{low:,.0f}" if round(low) == round(high) else \
                    f"{low:,.0f}-{high:,.0f}"
                lines.append(f"{label:<30} {robot:<12} {opt:<4} "
                             f"{f['instructions_exact']:>10,.0f} {cycles:>19} "
                             f"{f['sizes']['text']:>8,} {f['stack_painted']:>8} "
                             f"{f['sizes']['data'] + f['sizes']['bss']:>10}")
    return "\n".join(lines)


def _measure(art: Artifacts, precision: str, cc: str, harness: Path, tmp: Path,
             callgrind_steps: int) -> dict:
    fw = art.manifest["firmware"]
    sources = fw["sources"][precision]
    if not sources:
        return {"skipped": f"no {precision} kernel: {fw['single_precision']}"}
    exe = tmp / f"bench_{precision}"
    flags = ["-std=c99", "-O2"] + ([f"-D{art.robot.upper()}_CSO_SINGLE"]
                                   if precision == "single" else [])
    subprocess.run([cc, *flags, "-I", str(art.folder), "-o", str(exe), str(harness),
                    *[str(art.path(s)) for s in sources], "-lm"], check=True,
                   capture_output=True)
    timed = subprocess.run([str(exe), "time"], check=True, capture_output=True, text=True)
    median, best = (float(v) for v in timed.stdout.split()[:2])
    result = {"flags": " ".join(flags), "ns_per_step": median, "ns_per_step_best": best}
    counted = _callgrind(exe, fw["api"]["step"], callgrind_steps, tmp)
    result.update(counted)
    if "breakdown" in counted:
        result["dominated_by"] = _dominant(counted["breakdown"])
    return result


def run(robot: str = "a465_planar", root=None, steps: int = 20000, repeats: int = 9,
        callgrind_steps: int = 2000, target: bool = True) -> dict:
    """Timings, instruction counts and Cortex-M4F sizes of the firmware step (see above)."""
    cc = compiler()
    if cc is None:
        return {"skipped": "no C compiler"}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        art, source = _artifacts(robot, root, tmp)
        harness = tmp / "bench_firmware.c"
        harness.write_text(_harness(art, steps, repeats))
        results = {"robot": art.robot, "compiler": cc, "step": art.manifest["firmware"]["api"]
                   ["step"], "x86_guard": X86_GUARD, "artifacts": source}
        for precision in ("double", "single"):
            results[precision] = _measure(art, precision, cc, harness, tmp, callgrind_steps)
        results["cortex_m4f"] = _arm_sizes(art, tmp)
        results["kernel_graph"] = kernel_graph(art)
    if target:
        results["target"] = target_section(root)
    return results


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description="The firmware step on every emulated core.")
    parser.add_argument("--cores", action="store_true", help="print the per-core table")
    parser.add_argument("--generated", default=None, help="folder of generated robots")
    parser.add_argument("--json", default=None, help="also write the figures as JSON")
    args = parser.parse_args()
    section = cores_section(args.generated)
    print(core_table(section))
    if args.json:
        Path(args.json).write_text(json.dumps(section, indent=1))
