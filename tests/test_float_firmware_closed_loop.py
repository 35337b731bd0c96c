"""The float firmware held against the double firmware along a closed-loop run (issue 26,
point 13): the six-axis float build with atan2's arguments swapped in
``<robot>_float_math.h`` moved τ by up to 446 V, and the only six-axis float test
compared two builds that both carried the mutant.

The closed loop is the Python runtime's (the double law on the simulated plant, the
robot's default experiment, its shipped tuned gains with a boundary layer ε = 0.05 so
that the law is continuous and a float rounding cannot flip a sign); its measured q and
references are replayed into the double and the single-precision firmware, built from a
generation of this tree (a mutant of the templates shows here, not only in --check).
The bound is stated per robot: the largest |τ_single − τ_double| measured, with margin.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from toolchain import needs_compiler

ROOT = Path(__file__).resolve().parents[1]
# robot: (run in s, bound on |τ_f32 − τ_f64| in V). Measured on this tree: a465 5.4e-4 V,
# a465_planar 4.1e-4 V; the a465 with atan2's arguments swapped: 111 V.
CASES = {"a465": (0.6, 0.002), "a465_planar": (0.6, 0.002)}
EPS = 0.05


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    from derive import shipped_descriptions
    from derive.__main__ import _Clock, generate

    root = tmp_path_factory.mktemp("fresh_fw")
    shipped = shipped_descriptions()
    for robot, files in generate([shipped[r] for r in CASES], _Clock(quiet=True)).items():
        for rel, data in files.items():
            (root / robot / rel).parent.mkdir(parents=True, exist_ok=True)
            (root / robot / rel).write_bytes(data)
    return root


def closed_loop(name: str, seconds: float):
    """(t, measured q, x_d, ẋ_d, ẍ_d, gain vector, T) of a Python closed-loop run."""
    from generated_robots import load_shipped

    from cso_codegen.runtime.experiment.gains import load_gains
    from cso_codegen.runtime.loop.run import run_experiment
    from cso_codegen.studies import plan

    _, robot = load_shipped(name)
    experiment = replace(plan.study_experiment(robot, None), duration=seconds)
    gains = replace(load_gains(ROOT / "cso_codegen" / "runtime" / "experiment" / "data"
                               / f"{name}_tuned_gains.toml"), sign_eps=EPS)
    result = run_experiment(experiment, robot=robot, gains=gains)
    s = result.series
    layout = robot.manifest["controller"]["gain_layout"]
    return (s["t"], s["q_measured"], s["x_d"], s["xd_dot"], s["xd_ddot"],
            gains.vector(robot.dof, layout), experiment.sample_period)


def replay(api, run) -> np.ndarray:
    t, qm, x_d, xd_dot, xd_ddot, vector, T = run
    g = api.gains(vector, T, 0.0)
    st, out = api.State(), api.Output()
    ref = api.reference(x_d[0], xd_dot[0], xd_ddot[0])
    assert api.init(st, g, api.vec(qm[0]), ref, 0) == 0
    taus = []
    for k in range(len(t)):
        ref = api.reference(x_d[k], xd_dot[k], xd_ddot[k])
        assert api.step(st, g, api.vec(qm[k]), ref, out) == 0, k
        taus.append(api.outputs(out)["tau"])
    return np.array(taus)


@needs_compiler
@pytest.mark.parametrize("name", list(CASES))
def test_float_firmware_follows_the_double_along_a_closed_loop_run(fresh, name, tmp_path):
    from test_firmware import shared_api

    seconds, bound = CASES[name]
    run = closed_loop(name, seconds)
    double = replay(shared_api(fresh / name, "double", tmp_path), run)
    single = replay(shared_api(fresh / name, "single", tmp_path), run)
    assert np.all(np.isfinite(double)) and np.ptp(double, axis=0).max() > 0.01  # it moves
    worst = float(np.max(np.abs(single - double)))
    assert worst <= bound, f"{name}: |tau_f32 - tau_f64| up to {worst:.3g} V (bound {bound})"
