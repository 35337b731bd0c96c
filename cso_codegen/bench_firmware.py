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
  ``arm-none-eabi-gcc -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -Os`` build.

Prints nothing; returns a dict. A tool that is missing yields a ``skipped`` entry.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .runtime.artifacts import ArtifactError, Artifacts, find_artifacts
from .runtime.compiled import compiler

GOALS = {"instructions_per_step": 500, "ns_per_step": 40.0}
ARM_FLAGS = ("-std=c99", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
             "-Os")
_ANNOTATE_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.+?)\s*$")


def _artifacts(robot: str, root, workdir: Path) -> Artifacts:
    """The generated robot; regenerated into ``workdir`` when it has no firmware API yet."""
    try:
        art = find_artifacts(robot, root)
        if "firmware" in art.manifest:
            return art
    except ArtifactError:
        pass
    out = workdir / "generated"
    subprocess.run([sys.executable, "-m", "derive", "--robot", robot, "--out", str(out),
                    "--quiet"], check=True, capture_output=True,
                   cwd=Path(__file__).resolve().parents[1])
    return find_artifacts(robot, out)


def _gains_and_pose(art: Artifacts) -> tuple[dict, list[float]]:
    """The paper's gains and joint guess for its robot; unit gains and mid-range joints else."""
    n = int(art.manifest["dof"])
    layout = art.manifest["controller"]["gain_layout"]
    joints = art.manifest["plant"]["joints"]
    q = [0.5 * (j["lower"] + j["upper"]) for j in joints]
    values = {e["name"]: [1.0] * e["size"] for e in layout}
    values.update(k=[0.01], sign_eps=[0.0])
    try:
        from .runtime.experiment import paper_experiment

        experiment = paper_experiment()
        if experiment.robot == art.robot:
            vector = experiment.gains().vector(n, layout)
            values = {e["name"]: [float(v) for v in vector[e["offset"]:e["offset"] + e["size"]]]
                      for e in layout}
            q = list(experiment.joint_guess)
    except Exception:  # noqa: BLE001 - any other robot or a missing file: the defaults
        pass
    return ({k: [repr(float(v)) for v in vals] for k, vals in values.items()},
            [repr(float(v)) for v in q])


def _harness(art: Artifacts, steps: int, repeats: int) -> str:
    import jinja2

    from .codegen.emit import templates_dir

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
            "goal": {"text": 8192, "data_plus_bss": 1024}}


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
        callgrind_steps: int = 2000) -> dict:
    """Timings, instruction counts and Cortex-M4F sizes of the firmware step (see above)."""
    cc = compiler()
    if cc is None:
        return {"skipped": "no C compiler"}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        art = _artifacts(robot, root, tmp)
        harness = tmp / "bench_firmware.c"
        harness.write_text(_harness(art, steps, repeats))
        results = {"robot": art.robot, "compiler": cc, "step": art.manifest["firmware"]["api"]
                   ["step"], "goal": GOALS}
        for precision in ("double", "single"):
            results[precision] = _measure(art, precision, cc, harness, tmp, callgrind_steps)
        results["cortex_m4f"] = _arm_sizes(art, tmp)
        results["kernel_graph"] = kernel_graph(art)
    return results
