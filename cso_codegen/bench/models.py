"""Model benchmarks: generated H, C q̇, g against Pinocchio, and the six-axis derivation.

``run()`` times, for the three-axis (``a465_planar``) and six-axis (``a465``) arms, the
generated functions over a batch of 10,000 random states called from Python through their
``.batch`` methods (one C call for the whole batch), against Pinocchio called once per
state (`tests/pinocchio_reference.time_pinocchio_batch`: `crba`, RNEA without gravity for
C q̇, `computeCoriolisMatrix`, `computeGeneralizedGravity`). ``derivation()`` times every
stage of the six-axis pipeline, description to a gcc -O2 build of the generated C.

Nothing is printed and nothing is asserted: the callers build the tables.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROBOTS = ("a465_planar", "a465")
STATES = 10_000
SEED = 20061


def _pinocchio_reference():
    """tests/pinocchio_reference.py of the source tree, or None (no Pinocchio, no tests)."""
    path = Path(__file__).resolve().parents[2] / "tests" / "pinocchio_reference.py"
    if not path.is_file() or importlib.util.find_spec("pinocchio") is None:
        return None
    spec = importlib.util.spec_from_file_location("pinocchio_reference", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("pinocchio_reference", module)
    spec.loader.exec_module(module)
    return module


def _states(desc, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    speed = np.array([j.velocity_limit for j in desc.joints])
    return (rng.uniform(-math.pi, math.pi, size=(count, desc.dof)),
            rng.uniform(-speed, speed, size=(count, desc.dof)))


def _clock(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def time_generated_batch(robot, states: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    """Seconds the generated functions take for the batch (one ``.batch`` call each).

    ``"C_qd"`` is the generated ``coriolis_velocity`` (C q̇ without forming C), ``"C"``
    the matrix alone.
    """
    q, qd = states
    return {
        "H": _clock(lambda: robot.inertia.batch(q)),
        "C_qd": _clock(lambda: robot.coriolis_velocity.batch(q, qd)),
        "C": _clock(lambda: robot.coriolis.batch(q, qd)),
        "g": _clock(lambda: robot.gravity.batch(q)),
    }


def run(robots=ROBOTS, states: int = STATES, root=None, repeats: int = 3) -> dict:
    """Batch timings per robot: best of ``repeats`` runs, seconds per batch and µs per
    state, generated (compiled C via ctypes) and Pinocchio (None when not installed)."""
    import derive
    from cso_codegen import load_robot

    reference = _pinocchio_reference()
    out = {"states": states, "repeats": repeats, "robots": {}}
    for name in robots:
        desc = derive.load_description(derive.shipped_descriptions()[name])
        robot = load_robot(name, backend="compiled", root=root)
        batch = _states(desc, states, SEED)
        robot.inertia.batch(batch[0][:10])  # load and warm up
        generated = _best(lambda r=robot, b=batch: time_generated_batch(r, b), repeats)
        pinocchio = (None if reference is None else _best(
            lambda d=desc, b=batch: reference.time_pinocchio_batch(d, b), repeats))
        entry = {"dof": desc.dof, "generated_s": generated, "pinocchio_s": pinocchio,
                 "generated_us_per_state": {k: 1e6 * v / states for k, v in generated.items()}}
        if pinocchio is not None:
            entry["pinocchio_us_per_state"] = {k: 1e6 * v / states for k, v in pinocchio.items()}
            entry["speedup"] = {k: pinocchio[k] / generated[k] for k in generated}
        out["robots"][name] = entry
    return out


def _best(measure, repeats: int) -> dict[str, float]:
    runs = [measure() for _ in range(repeats)]
    return {k: min(r[k] for r in runs) for k in runs[0]}


def derivation(robot: str = "a465", cc: str | None = None) -> dict[str, float]:
    """Seconds per stage of the whole pipeline for ``robot``, in this process:
    description, SymPy stages, CasADi functions, control law, emission, writing, and a
    ``cc -std=c99 -O2 -fPIC -shared`` build of all generated C (the runtime's flags)."""
    import derive
    from cso_codegen.codegen.emit import render_robot, write_tree
    from cso_codegen.codegen.functions import build_functions
    from cso_codegen.codegen.law import build_law
    from cso_codegen.runtime.load.compiled import CFLAGS, compiler

    stages: dict[str, float] = {}
    start = time.perf_counter()
    t0 = time.perf_counter()
    desc = derive.load_description(derive.shipped_descriptions()[robot])
    stages["load + validate description"] = time.perf_counter() - t0
    model = derive.derive_model(desc, lambda name, s: stages.__setitem__(name, s))
    t0 = time.perf_counter()
    functions = build_functions(model, desc.name)
    stages["CasADi functions"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    functions.update(build_law(model, desc.name))
    stages["control-observer law"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    files = render_robot(model, functions)
    stages["emit"] = time.perf_counter() - t0
    cc = cc or compiler()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_tree(Path(tmp), {desc.name: files})
        stages["write"] = time.perf_counter() - t0
        folder = Path(tmp) / desc.name
        if cc is not None:
            sources = sorted(str(p) for p in folder.glob("*.c"))
            t0 = time.perf_counter()
            subprocess.run([cc, *CFLAGS, "-I", str(folder), "-o",
                            os.path.join(tmp, "lib.so"), *sources, "-lm"], check=True,
                           capture_output=True)
            stages[f"{Path(cc).name} -O2 build of the generated C"] = time.perf_counter() - t0
    stages["total"] = time.perf_counter() - start
    return stages


# --- issue 11: per-robot model code size, build time, speed and agreement ---------------

#: The robots of the model-code goals: published six-axis URDFs (example-robot-data) and
#: the shipped six-axis arm. ``(name, how)``: a shipped robot name or a URDF path under
#: example-robot-data's ``robots/`` folder.
GOAL_ROBOTS = (("ur5", "ur_description/urdf/ur5_robot.urdf"),
               ("kinova", "kinova_description/robots/kinova.urdf"),
               ("a465", None),
               ("panda_dh", "tests:data/panda_dh.toml"))  # 7 axes, augmented task (test data)
GOALS = {"model_c_kB": 200.0, "gcc_s": 2.0, "batch_speedup": 3.0, "single_ratio": 1.0,
         "agreement": 1e-9}
GOALS_SEVEN = {"model_c_kB": 300.0, "gcc_s": 3.0}
#: The figures measured on the code before issue 11 (recursive dynamics, factorised J⁻¹),
#: written by ``python -m cso_codegen bench --models --baseline`` on main at 80241d6;
#: ``models_after.json`` beside it is one run of ``bench --models`` after the change.
BASELINE = Path(__file__).resolve().parent / "data" / "models_before.json"
SINGLE_CALLS = 20_000


def example_robot_data() -> Path | None:
    """example-robot-data's ``robots/`` folder (cmeel prefix of the `example-robot-data`
    package), or None when it is not installed."""
    import sysconfig

    folder = (Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"
              / "example-robot-data" / "robots")
    return folder if folder.is_dir() else None


def _median_per_call(fn, repeats: int = 9, number: int = SINGLE_CALLS // 4) -> float:
    """Median over ``repeats`` of the mean process time per call (CPU time of this
    process: on a shared machine, wall time also counts the other processes)."""
    samples = []
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(number):
            fn()
        samples.append((time.process_time() - t0) / number)
    return float(np.median(samples))


def _generate(spec: Path, out: Path) -> None:
    subprocess.run([sys.executable, "-m", "derive", "--quiet", "--spec", str(spec), "--out",
                    str(out)], check=True, capture_output=True, text=True)


def _build_seconds(folder: Path, cc: str, repeats: int = 3) -> float:
    """CPU seconds (user + system of the compiler processes) of one ``cc -O2``
    shared-library build of every generated .c, the least of ``repeats`` builds.

    The least, not the median: the work is fixed, and on a shared machine the other
    processes (and a CPU whose speed drifts over minutes) only ever add to it."""
    import resource

    from cso_codegen.runtime.load.compiled import CFLAGS

    def children() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    sources = sorted(str(p) for p in folder.glob("*.c"))
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t0 = children()
            subprocess.run([cc, *CFLAGS, "-I", str(folder), "-o", os.path.join(tmp, "l.so"),
                            *sources, "-lm"], check=True, capture_output=True)
            times.append(children() - t0)
    return float(min(times))


def snapped_angles(desc):
    """``desc`` with every joint rpy angle as :func:`derive.transforms.snap_angle` reads it."""
    import dataclasses

    from derive.transforms import snap_angle

    joints = tuple(dataclasses.replace(j, origin_rpy=tuple(snap_angle(a) for a in j.origin_rpy))
                   for j in desc.joints)
    return dataclasses.replace(desc, joints=joints,
                               tool_rpy=tuple(snap_angle(a) for a in desc.tool_rpy))


def _nonlinear_effects(robot):
    """C q̇ + g as users call it: one function when generated, else the two calls."""
    if "nonlinear_effects" in robot.functions:
        return robot.nonlinear_effects, robot.nonlinear_effects.batch
    cqd, grav = robot.coriolis_velocity, robot.gravity
    return (lambda q, qd: cqd(q, qd) + grav(q),
            lambda Q, QD: cqd.batch(Q, QD) + grav.batch(Q))


def measure_robot(desc, folder: Path, states: int = STATES) -> dict:
    """Size, build time, batch and single-call speed and Pinocchio agreement of one
    generated robot folder (``folder`` holds ``manifest.json``)."""
    from cso_codegen import load_robot
    from cso_codegen.runtime.load.compiled import compiler

    reference = _pinocchio_reference()
    cc = compiler()
    out = {"dof": desc.dof,
           "model_c_kB": (folder / f"{desc.name}_model.c").stat().st_size / 1e3,
           "gcc_s": _build_seconds(folder, cc) if cc else None}
    robot = load_robot(desc.name, backend="compiled", root=folder.parent)
    # From the description (revolute joints, nq = nv): Pinocchio's URDF parser makes a
    # URDF ``continuous`` joint a (cos, sin) pair; the dynamics are the same. Angles
    # published as right angles are given to Pinocchio snapped, as the model reads them
    # (derive.transforms): the literal robot differs by <= 5e-11 rad, which H⁻¹ amplifies
    # in forward dynamics (tests/test_constants.py compares with the literal URDF).
    ref = reference.Reference.from_description(snapped_angles(desc), from_urdf=False)
    q_all, qd_all = _states(desc, states, SEED)
    tau_all = np.random.default_rng(SEED + 1).normal(size=q_all.shape)
    D = np.diag([j.viscous_friction for j in desc.joints])
    out.update(batch=_batch_speed(robot, ref, q_all, qd_all, tau_all),
               single=_single_speed(robot, ref, q_all[0].copy(), qd_all[0].copy()),
               agreement=_agreement(robot, ref, D, q_all[:200], qd_all[:200], tau_all[:200]),
               ops=_op_counts(folder / "functions.casadi", desc.name))
    return out


def _batch_speed(robot, ref, q_all, qd_all, tau_all) -> dict:
    """µs per state of our ``.batch`` calls and of Pinocchio looping over the states."""
    import pinocchio as pin

    model, data = ref.model, ref.data
    _, nle_batch = _nonlinear_effects(robot)
    ours = {
        "H": lambda: robot.inertia.batch(q_all),
        "RNEA": lambda: robot.inverse_dynamics.batch(q_all, qd_all, tau_all),
        "NLE": lambda: nle_batch(q_all, qd_all),
        "FD": lambda: robot.forward_dynamics.batch(q_all, qd_all, tau_all),
    }
    rows = list(zip(q_all, qd_all, tau_all, strict=True))

    def loop(step):
        def run_all():
            for q, qd, a in rows:
                step(q, qd, a)
        return run_all

    theirs = {
        "H": loop(lambda q, qd, a: pin.crba(model, data, q)),
        "RNEA": loop(lambda q, qd, a: pin.rnea(model, data, q, qd, a)),
        "NLE": loop(lambda q, qd, a: pin.nonLinearEffects(model, data, q, qd)),
        "FD": loop(lambda q, qd, a: pin.aba(model, data, q, qd, a)),
    }
    ours["H"]()  # warm up
    states = len(rows)
    batch = {k: {"generated_us": 1e6 * _best_seconds(ours[k]) / states,
                 "pinocchio_us": 1e6 * _best_seconds(theirs[k]) / states} for k in ours}
    for v in batch.values():
        v["speedup"] = v["pinocchio_us"] / v["generated_us"]
    return batch


def _single_speed(robot, ref, q, qd) -> dict:
    """µs per single call from Python of H and C q̇ + g, ours and Pinocchio's."""
    import pinocchio as pin

    model, data = ref.model, ref.data
    nle, _ = _nonlinear_effects(robot)
    single = {
        "H": {"generated_us": 1e6 * _median_per_call(lambda: robot.inertia(q)),
              "pinocchio_us": 1e6 * _median_per_call(lambda: pin.crba(model, data, q))},
        "NLE": {"generated_us": 1e6 * _median_per_call(lambda: nle(q, qd)),
                "pinocchio_us": 1e6 * _median_per_call(
                    lambda: pin.nonLinearEffects(model, data, q, qd))},
    }
    for v in single.values():
        v["ratio"] = v["generated_us"] / v["pinocchio_us"]
    return single


def _agreement(robot, ref, D, Q, QD, TAU) -> dict[str, float]:
    """Largest |ours − Pinocchio| over the states, per quantity (our τ and q̈ include
    the viscous friction D q̇, which Pinocchio's models leave out)."""
    import pinocchio as pin

    model, data = ref.model, ref.data
    nle, _ = _nonlinear_effects(robot)
    H = robot.inertia.batch(Q)
    states = range(len(Q))
    agreement = {
        "H": max(np.abs(H[k] - ref.inertia(Q[k])).max() for k in states),
        "RNEA": max(np.abs(robot.inverse_dynamics(Q[k], QD[k], TAU[k]) - D @ QD[k]
                           - pin.rnea(model, data, Q[k], QD[k], TAU[k])).max()
                    for k in states),
        "NLE": max(np.abs(nle(Q[k], QD[k]) - pin.nonLinearEffects(model, data, Q[k], QD[k])
                          ).max() for k in states),
        "FD": max(np.abs(robot.forward_dynamics(Q[k], QD[k], TAU[k] + D @ QD[k])
                         - pin.aba(model, data, Q[k], QD[k], TAU[k])).max()
                  for k in states),
        "C": max(np.abs(robot.coriolis(Q[k], QD[k]) - ref.coriolis(Q[k], QD[k])).max()
                 for k in states),
    }
    return {k: float(v) for k, v in agreement.items()}


def _best_seconds(fn, repeats: int = 3) -> float:
    """Least process time of ``repeats`` runs of ``fn``."""
    def once() -> float:
        t0 = time.process_time()
        fn()
        return time.process_time() - t0
    return min(once() for _ in range(repeats))


def _op_counts(serialized: Path, robot: str) -> dict[str, int]:
    """Arithmetic operations (SX instructions that are neither inputs, outputs nor
    constants) of each SX function in the generated C, from the serialized CasADi
    functions: the exported ones and the helper that MX wrappers call (``rnea``), each once,
    as the C holds them. MX wrappers hold calls only."""
    import casadi as ca

    functions = {}
    for fn in ca.FileDeserializer(str(serialized)).unpack():
        for sx in [fn] if fn.is_a("SXFunction") else fn.find_functions():
            if sx.is_a("SXFunction"):
                functions[sx.name().removeprefix(f"{robot}_")] = sx
    skip = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER)
    return {name: sum(fn.instruction_id(k) not in skip for k in range(fn.n_instructions()))
            for name, fn in functions.items()}


def goal_robots(missing: list | None = None) -> list[tuple[object, Path]]:
    """(description, spec file) of every goal robot found on this machine; the names of
    the others, with why, are appended to ``missing``."""
    import derive

    shipped = derive.shipped_descriptions()
    erd = example_robot_data()
    out = []
    found = set()
    tests = Path(__file__).resolve().parents[2] / "tests"
    for name, where in GOAL_ROBOTS:
        if where is None:
            out.append((derive.load_description(shipped[name]), Path(shipped[name])))
        elif where.startswith("tests:"):
            path = tests / where.removeprefix("tests:")
            if path.is_file():
                out.append((derive.load_description(path), path))
        elif erd is not None and (erd / where).is_file():
            out.append((derive.load_description(erd / where), erd / where))
        if len(out) > len(found):
            found.add(name)
        elif missing is not None:
            missing.append(f"{name}: not found (example-robot-data robots: "
                           "pip install example-robot-data)")
    return out


def model_goals(states: int = STATES) -> dict:
    """``measure_robot`` for every goal robot, generated afresh by this checkout's
    `python -m derive`, beside the baseline figures (``BASELINE``) when recorded."""
    if _pinocchio_reference() is None:
        return {"skipped": "Pinocchio or the tests folder is not there"}
    results = {"states": states, "goals": GOALS, "robots": {}, "missing": []}
    with tempfile.TemporaryDirectory() as tmp:
        for desc, spec in goal_robots(results["missing"]):
            _generate(spec, Path(tmp))
            results["robots"][desc.name] = measure_robot(desc, Path(tmp) / desc.name, states)
    if BASELINE.is_file():
        results["before"] = json.loads(BASELINE.read_text())["robots"]
    return results


def _fmt(value, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def model_goals_table(r: dict) -> list[str]:
    """The goal table, per robot: before (baseline JSON), now, goal."""
    g = r["goals"]
    lines = [f"model code goals (issue 11), batch of {r['states']} states, process time; "
             f"before = {BASELINE.name}",
             f"  {'robot':<8s} {'figure':<34s} {'before':>10s} {'now':>10s}  goal"]
    before = r.get("before", {})

    def rows(m: dict):
        size = dict(g, **GOALS_SEVEN) if m.get("dof", 6) >= 7 else g
        yield "model.c, kB", m["model_c_kB"], ".0f", f"<= {size['model_c_kB']:g}"
        yield "gcc -O2 of the folder, CPU s", m["gcc_s"], ".2f", f"<= {size['gcc_s']:g}"
        for k, v in m["batch"].items():
            yield f"batch {k}, speed-up vs Pinocchio", v["speedup"], ".1f", \
                f">= {g['batch_speedup']:g}x"
        for k, v in m["batch"].items():
            yield f"batch {k}, us/state (Pinocchio)", v["generated_us"], ".3f", \
                f"({v['pinocchio_us']:.3f})"
        for k, v in m["single"].items():
            yield f"single {k}, us (Pinocchio)", v["generated_us"], ".3f", \
                f"<= {v['pinocchio_us']:.3f}"
        for k, v in m["agreement"].items():
            yield f"|ours - Pinocchio| {k}", v, ".1e", f"<= {g['agreement']:g}"

    def lookup(m: dict | None, label: str):
        if m is None:
            return None
        for name, value, _, _ in rows(m):
            if name == label:
                return value
        return None

    for robot, m in r["robots"].items():
        for label, value, spec, goal in rows(m):
            lines.append(f"  {robot:<8s} {label:<34s} "
                         f"{_fmt(lookup(before.get(robot), label), spec):>10s} "
                         f"{_fmt(value, spec):>10s}  {goal}")
        ops = m.get("ops", {})
        if ops:
            top = sorted(ops.items(), key=lambda kv: -kv[1])[:4]
            lines.append(f"  {robot:<8s} largest SX functions (ops): "
                         + ", ".join(f"{k} {v}" for k, v in top))
    lines += [f"  skipped {why}" for why in r.get("missing", [])]
    return lines
