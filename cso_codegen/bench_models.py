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
    path = Path(__file__).resolve().parents[1] / "tests" / "pinocchio_reference.py"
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
    from cso_codegen.runtime.compiled import CFLAGS, compiler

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
