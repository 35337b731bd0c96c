"""The Python runtime guards like the C API (issue "Own arm" 5; "Trust" 8, 9):
ControlObserver refuses non-finite inputs, gains and results and a singular J(q) with
an error naming it, and keeps its state; simulate exits non-zero on a diverged run and
writes strict JSON; derive refuses a robot whose J is singular everywhere."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cso_codegen import load_robot
from cso_codegen.runtime.experiment.gains import paper_gains
from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory
from cso_codegen.runtime.load.compiled import compiler
from cso_codegen.runtime.loop.control_observer import ControlObserver, ControlObserverError

ROOT = Path(__file__).resolve().parents[1]
T = 1e-3
BACKENDS = ["serialized"] + (["compiled"] if compiler() else [])
Q0 = np.radians([90.0, -90.0, 0.0]) + np.array([0.003, -0.006, -0.009])
TRAJ = QuinticTrajectory((0.406, 0.305, 0.0), (0.45, 0.35, np.radians(45.0)), 0.2)


def reference(t):
    x_d, xd, xdd = TRAJ.sample(np.array([t]))
    return x_d[0], xd[0], xdd[0]


@pytest.fixture(scope="module", params=BACKENDS)
def robot(request):
    return load_robot("a465_planar", backend=request.param)


def started(robot, **gains):
    g = replace(paper_gains(), Kp=(6.0, 8.0, 11.0), **gains)
    ctrl = ControlObserver(robot, g, T, observer_start="measured")
    ctrl.reset(Q0, reference(0.0))
    ctrl.step(0.0, Q0, reference(0.0))  # in motion: s, σ and the state are not zero
    return ctrl


@pytest.mark.parametrize("name, index", [("q", 1), ("x_d", 2), ("xd_dot", 0),
                                         ("xd_ddot", 1), ("t", 0)])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_input_is_named_and_changes_nothing(robot, name, index, bad):
    ctrl = started(robot)
    state = ctrl.state.copy()
    x_before = np.array(ctrl.x, copy=True)
    t = T
    q = Q0 + 1e-4
    x_d, xd, xdd = (np.array(a) for a in reference(t))
    values = {"q": q, "x_d": x_d, "xd_dot": xd, "xd_ddot": xdd}
    if name == "t":
        t = bad
    else:
        values[name][index] = bad
    label = "t" if name == "t" else f"{name}[{index}]"
    with pytest.raises(ControlObserverError, match=re.escape(f"{label} is {bad!r}; it must "
                                                             f"be finite")):
        ctrl.step(t, values["q"], (values["x_d"], values["xd_dot"], values["xd_ddot"]))
    np.testing.assert_array_equal(ctrl.state, state)
    np.testing.assert_array_equal(ctrl.x, x_before)
    tau = ctrl.step(T, Q0 + 1e-4, reference(T))  # and it still works afterwards
    assert np.all(np.isfinite(tau))


def test_init_refuses_non_finite_q0_and_reference(robot):
    ctrl = ControlObserver(robot, paper_gains(), T)
    with pytest.raises(ControlObserverError, match=r"q0\[2\] is nan"):
        ctrl.reset(np.array([1.5, -1.5, np.nan]), reference(0.0))
    assert ctrl.state is None
    x_d, xd, xdd = (np.array(a) for a in reference(0.0))
    xd[0] = np.inf
    with pytest.raises(ControlObserverError, match=r"xd_dot\(0\)\[0\] is inf"):
        ctrl.reset(Q0, (x_d, xd, xdd))
    assert ctrl.state is None


def test_non_finite_gains_are_refused(robot):
    vector = paper_gains().vector(3, robot.manifest["controller"]["gain_layout"])
    vector[4] = np.nan
    with pytest.raises(ControlObserverError, match=r"gains\[4\] is nan"):
        ControlObserver(robot, vector, T)


def test_a_non_finite_result_is_refused_and_changes_nothing(robot):
    """Λ_x = 1e200: the state overflows within two samples (issue "Trust" 9)."""
    ctrl = ControlObserver(robot, replace(paper_gains(), Lambda_x=(1e200, 30.0, 24.0)), T)
    ctrl.reset(Q0, reference(0.0))
    with pytest.raises(ControlObserverError, match=r"\(result, from finite inputs.*\): "
                                                   r"\w+\[\d\] is -?inf"):
        for k in range(5):
            state = ctrl.state.copy()
            ctrl.step(k * T, Q0, reference(k * T))
    np.testing.assert_array_equal(ctrl.state, state)


def test_a_singular_jacobian_is_refused(robot):
    """The elbow stretched out (q2 = 0): J is singular, the conditioning 0."""
    ctrl = started(robot)
    state = ctrl.state.copy()
    with pytest.raises(ControlObserverError, match=r"J\(q\) is singular or too close to it "
                                                   r"\(conditioning .*, below 1e-06\)"):
        ctrl.step(T, np.array([0.3, 0.0, 0.2]), reference(T))
    np.testing.assert_array_equal(ctrl.state, state)
    near = ControlObserver(robot, paper_gains(), T, min_conditioning=0.5)
    near.reset(Q0, reference(0.0))
    with pytest.raises(ControlObserverError, match=r"below 0.5\)"):
        near.step(0.0, np.array([0.3, 0.05, 0.2]), reference(0.0))


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_simulate_exits_non_zero_on_a_diverged_run(tmp_path, engine):
    """Λ_x = 1e200 exited 0 and wrote NaN into metrics.json. Now: exit 3, when and
    what went non-finite (the compiled loop has no per-step guard: its series are
    checked), and only finite samples written."""
    if engine == "compiled" and not compiler():
        pytest.skip("no C compiler")
    gains = ROOT / "tests" / "corpus" / "gains" / "lambda_x_1e200.toml"
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "cso_codegen", "simulate", "--gains",
                             str(gains), "--engine", engine, "--skip-preflight", "--out",
                             str(out)], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert result.returncode == 3, result.stdout + result.stderr
    pattern = (r"error: observer: diverged(: ControlObserver.step)? at t = 0.00\d+ s.*"
               r"(xhat_dot|state)\[\d\] is -?inf")
    assert re.search(pattern, result.stderr), result.stderr
    if (out / "metrics.json").exists():  # strict JSON: the samples before it only
        assert "diverged" in json.loads((out / "metrics.json").read_text())


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_a_diverged_run_leaves_the_run_up_to_its_last_finite_sample(tmp_path, engine):
    """Λ_z = 3000 on the shoulder (T Λ_z = 3: the observer's Euler step is unstable) grows
    for a second, then goes non-finite. simulate exits 3, names what left its range
    first, and writes metrics.json (with 'diverged'), timeseries.npz and the figures of
    the samples before it, every one finite."""
    if engine == "compiled" and not compiler():
        pytest.skip("no C compiler")
    text = (ROOT / "cso_codegen" / "runtime" / "experiment" / "data"
            / "paper_gains.toml").read_text()
    gains = tmp_path / "gains.toml"
    gains.write_text(re.sub(r"(?m)^Lambda_z = .*$", "Lambda_z = [3000.0, 30.0, 24.0]", text))
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "cso_codegen", "simulate", "--gains",
                             str(gains), "--engine", engine, "--skip-preflight", "--out",
                             str(out)], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert result.returncode == 3, result.stdout + result.stderr
    assert "first out of range: controller: commanded input of joint 1" in result.stderr
    doc = json.loads((out / "metrics.json").read_text())
    diverged = doc["diverged"]
    assert diverged["first_out_of_range"]["part"] == "controller"
    assert 1000 <= diverged["samples_kept"] <= 1012
    series = np.load(out / "timeseries.npz")
    assert series["observer/u"].shape[0] == diverged["samples_kept"]
    assert all(np.isfinite(series[k]).all() for k in series.files)
    for figure in ("fig3_tracking.png", "fig4_errors.png", "fig5_inputs.png"):
        assert (out / figure).is_file()


def test_derive_refuses_a_robot_singular_everywhere(tmp_path):
    """Three joints about one vertical axis: the tool never moves vertically, J has rank
    2 at every q (derive exited 0, J^-1 was all zeros)."""
    robots = ROOT / "derive" / "robots"
    urdf = (robots / "rrp_arm.urdf").read_text()
    urdf = urdf.replace('<origin xyz="0 0 0.15" rpy="1.5707963267948966 0 0"/>',
                        '<origin xyz="0.15 0 0" rpy="0 0 0"/>')
    urdf = urdf.replace('<joint name="extend" type="prismatic">',
                        '<joint name="extend" type="revolute">')
    urdf = urdf.replace('<axis xyz="1 0 0"/>\n    <limit lower="0.0" upper="0.3"',
                        '<axis xyz="0 0 1"/>\n    <limit lower="-1.3" upper="1.3"')
    assert urdf.count('<axis xyz="0 0 1"/>') == 3
    (tmp_path / "rrp_arm.urdf").write_text(urdf)
    spec = tmp_path / "flat_arm.toml"
    spec.write_text((robots / "rrp_arm.toml").read_text().replace('name = "rrp_arm"',
                                                                  'name = "flat_arm"'))
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "derive", "--quiet", "--spec", str(spec),
                             "--out", str(out)], cwd=ROOT, capture_output=True, text=True,
                            timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert result.returncode == 2, result.stdout + result.stderr
    assert (f"error: {spec}: joints: the task Jacobian J(q) is singular at all 32 "
            f"configurations sampled inside the joint limits") in result.stderr
    assert "Traceback" not in result.stderr and not out.exists()


def test_the_metrics_table_stays_readable_for_absurd_inputs():
    """Kp = 1e300 gave a finite run (the amplifiers saturate) whose table printed the
    commanded input as a 300-digit number: large values are printed in 3 digits."""
    from types import SimpleNamespace

    from cso_codegen.runtime.show.simulate import metrics_table

    three = [0.001, 0.002, 0.003]
    metrics = {"tracking_error": {"rms": three, "max_abs_after_settle": three,
                                  "share_all_inside_band": 0.5},
               "observation_error": {"max_abs_after_settle": three},
               "input": {"min": [-3.6e306, -1.0, 0.0], "max": [3.7e306, 1.0, 2.0],
                         "saturation_count": 48003,
                         "total_variation_per_second": [1.2e307, 2.5, 3.0]}}
    row = metrics_table([SimpleNamespace(variant=SimpleNamespace(name="observer"),
                                         metrics=metrics)],
                        np.array([False, False, True])).splitlines()[2]
    assert "-3.6e+306..3.7e+306" in row and "1.2e+307" in row, row
    assert len(row) < 160, row
    assert " 2.50   3.00" in row  # ordinary values keep their fixed-point form


def test_the_metrics_table_names_the_settle_time_and_each_coordinates_unit():
    """The header says after which time the maxima are taken (the experiment's, 1 s on a
    default experiment) and mm or ° per task coordinate (six here)."""
    from types import SimpleNamespace

    from cso_codegen.runtime.show.simulate import metrics_table

    six = [0.001] * 6
    metrics = {"tracking_error": {"rms": six, "max_abs_after_settle": six,
                                  "share_all_inside_band": 1.0},
               "observation_error": {"max_abs_after_settle": six},
               "input": {"min": [-1.0] * 6, "max": [1.0] * 6, "saturation_count": 0,
                         "total_variation_per_second": [1.0] * 6}}
    head = metrics_table([SimpleNamespace(variant=SimpleNamespace(name="observer"),
                                          metrics=metrics)],
                         np.array([False] * 3 + [True] * 3), 1.0).splitlines()[0]
    assert "max Δx t≥1s [mm mm mm ° ° °]" in head and "t≥2s" not in head, head
