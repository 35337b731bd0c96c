"""Own-arm benchmark: published URDFs through the whole pipeline, refereed by Pinocchio.

For each robot of tests/data/urdf/ (vendored, unedited published files and their TOML
wrappers): its DOF, the derive time (load + validate, SymPy, CasADi functions and
control law, emission: `derive.__main__.generate` in this process), the size of the
generated C (``*.c`` and ``*.h``), the first-load compile time (the runtime's
``cc -O2`` build into an empty cache, then one call) and the largest difference from
Pinocchio reading the same URDF (locked joints removed by `buildReducedModel`) over
random states within the limits: H, C q̇ + g, g, tool position and the Jacobian's
position rows. Times are medians of ``repeats`` runs in this invocation.

Nothing is printed and nothing is asserted: `python -m cso_codegen bench` prints
:func:`table` and writes the JSON.
"""

from __future__ import annotations

import math
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[2] / "tests" / "data" / "urdf"
#: robot name -> description file in DATA
ROBOTS = {"twodofs": "twodofs.toml", "so100_position": "so100_position.toml",
          "so100": "so100.toml", "ur5": "ur5_robot.urdf", "panda_locked": "panda_locked.toml",
          "panda_augmented": "panda_augmented.toml"}
STATES = 200
SEED = 20061


def _max_errors(desc, robot, reference, count: int) -> dict[str, float]:
    """max |ours − Pinocchio| per quantity over ``count`` random states."""
    rng = np.random.default_rng(SEED)
    low = np.array([max(j.lower, -math.pi) for j in desc.joints])
    high = np.array([min(j.upper, math.pi) for j in desc.joints])
    speed = np.array([j.velocity_limit for j in desc.joints])
    q = rng.uniform(low, high, (count, desc.dof))
    qd = rng.uniform(-speed, speed, (count, desc.dof))
    ref = reference.Reference.from_description(desc)
    H, g = robot.inertia.batch(q), robot.gravity.batch(q)
    cqd_g = robot.coriolis_velocity.batch(q, qd) + g
    x, J = robot.fk.batch(q), robot.jacobian.batch(q)
    rows = 2 if desc.task.startswith("planar") else 3
    theirs = {
        "H": np.stack([ref.inertia(v) for v in q]),
        "C_qd_g": np.stack([ref.coriolis_gravity(v, w) for v, w in zip(q, qd, strict=True)]),
        "g": np.stack([ref.gravity(v) for v in q]),
        "tool_position": np.stack([ref.tool_placement(v).translation[:rows] for v in q]),
        "jacobian_position_rows": np.stack([ref.tool_jacobian(v)[:rows] for v in q]),
    }
    ours = {"H": H, "C_qd_g": cqd_g, "g": g, "tool_position": x[:, :rows],
            "jacobian_position_rows": J[:, :rows]}
    return {k: float(np.abs(ours[k].reshape(theirs[k].shape) - theirs[k]).max())
            for k in theirs}


def _first_load(name: str, root: Path) -> float:
    """Seconds to load the compiled backend from an empty cache and make one call."""
    from cso_codegen import load_robot
    from cso_codegen.runtime.load.compiled import ENV_CACHE

    saved = os.environ.get(ENV_CACHE)
    with tempfile.TemporaryDirectory() as cache:
        os.environ[ENV_CACHE] = cache
        try:
            t0 = time.perf_counter()
            robot = load_robot(name, backend="compiled", root=root)
            robot.inertia(np.zeros(robot.dof))
            return time.perf_counter() - t0
        finally:
            if saved is None:
                os.environ.pop(ENV_CACHE, None)
            else:
                os.environ[ENV_CACHE] = saved


def run(robots: dict[str, str] = ROBOTS, repeats: int = 3, states: int = STATES) -> dict:
    """One entry per robot; ``{"skipped": why}`` without the test data, Pinocchio or cc."""
    import importlib.util

    from cso_codegen import load_robot
    from cso_codegen.bench.models import _pinocchio_reference
    from cso_codegen.codegen.emit import write_tree
    from cso_codegen.runtime.load.compiled import compiler
    from derive import load_description
    from derive.__main__ import _Clock, generate

    if not DATA.is_dir():
        return {"skipped": "no tests/data/urdf (not a source checkout)"}
    reference = _pinocchio_reference()
    if reference is None or importlib.util.find_spec("pinocchio") is None:
        return {"skipped": "no Pinocchio"}
    if compiler() is None:
        return {"skipped": "no C compiler"}
    out = {"states": states, "repeats": repeats, "robots": {}}
    for name, spec in robots.items():
        path = DATA / spec
        desc = load_description(path)
        derive_s, compile_s = [], []
        with tempfile.TemporaryDirectory() as tmp:
            for _ in range(repeats):
                t0 = time.perf_counter()
                artifacts = generate([path], _Clock(quiet=True))
                derive_s.append(time.perf_counter() - t0)
            write_tree(Path(tmp), artifacts)
            for _ in range(repeats):
                compile_s.append(_first_load(name, Path(tmp)))
            files = artifacts[name]
            c_bytes = sum(len(v) for k, v in files.items() if k.endswith((".c", ".h")))
            robot = load_robot(name, backend="compiled", root=Path(tmp))
            errors = _max_errors(desc, robot, reference, states)
        out["robots"][name] = {
            "file": spec, "dof": desc.dof, "task": desc.task, "tool_link": desc.tool_link,
            "locked": [n for n, _ in desc.locked],
            "derive_s": statistics.median(derive_s),
            "generated_c_bytes": c_bytes,
            "first_load_compile_s": statistics.median(compile_s),
            "max_error_vs_pinocchio": errors,
            "max_error": max(errors.values()),
        }
    return out


def table(r: dict) -> list[str]:
    """The printed table of :func:`run`'s result."""
    lines = [f"own arms: published URDFs, median of {r['repeats']}; max |error| vs Pinocchio "
             f"over {r['states']} states (H, C qd + g, g, tool position, J position rows)",
             f"  {'robot':<16s} {'dof':>3s} {'derive s':>9s} {'C kB':>7s} {'compile s':>10s} "
             f"{'max error':>10s}  locked"]
    for name, m in r["robots"].items():
        lines.append(f"  {name:<16s} {m['dof']:3d} {m['derive_s']:9.2f} "
                     f"{m['generated_c_bytes'] / 1024:7.0f} {m['first_load_compile_s']:10.2f} "
                     f"{m['max_error']:10.1e}  {', '.join(m['locked']) or '-'}")
    return lines
