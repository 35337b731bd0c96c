"""The compiled closed loop (runtime/loop/closed_loop.py) against the Python loop of
`run_experiment`: same series, same metrics, for the paper's experiment and its variants.

Why 1e-9 is a bitwise requirement here: the loop is very sensitive to tiny differences.
Encoder counts flip, Coulomb friction sticks or slips, sign(s_1) switches. Moving x(0)
by 1e-15 m changes the 16 s tracking-error series by ~1e-9 m; moving it by 1e-12 m
changes it by ~0.5 mm (measured; see the plant.py docstring). So the compiled loop has
to do the Python loop's floating-point operations exactly, and the encoder reading
Q(q) has to round ties to even and keep the sign of zero as np.rint does. The tests
check every series to 1e-9 and the encoder counts for equality.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from toolchain import needs_compiler

from cso_codegen.runtime.experiment.definition import Variant, compare_variants, paper_experiment
from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory
from cso_codegen.runtime.loop.closed_loop import (
    encoder_reading,
    prepare_closed_loop,
    quintic_reference,
    run_closed_loop,
)
from cso_codegen.runtime.loop.plant import Plant
from cso_codegen.runtime.loop.run import run_experiment

ROOT = Path(__file__).resolve().parents[1]
ATOL = 1e-9


@pytest.fixture(scope="module")
def experiment():
    return paper_experiment()


def _assert_same_run(python, compiled):
    assert list(python.series) == list(compiled.series)
    for name, expected in python.series.items():
        got = compiled.series[name]
        assert got.shape == expected.shape, name
        if expected.dtype == bool:
            np.testing.assert_array_equal(got, expected, err_msg=name)
        else:
            np.testing.assert_allclose(got, expected, rtol=0, atol=ATOL, err_msg=name)
    # the controller saw the same encoder counts at every sample
    np.testing.assert_array_equal(compiled.series["q_measured"], python.series["q_measured"])
    _assert_same_metrics(python.metrics, compiled.metrics)


def _assert_same_metrics(expected, got, where="metrics"):
    assert type(expected) is type(got), where
    if isinstance(expected, dict):
        assert expected.keys() == got.keys(), where
        for key in expected:
            _assert_same_metrics(expected[key], got[key], f"{where}.{key}")
    elif isinstance(expected, list):
        assert len(expected) == len(got), where
        for i, (a, b) in enumerate(zip(expected, got)):
            _assert_same_metrics(a, b, f"{where}[{i}]")
    elif isinstance(expected, float):
        assert got == pytest.approx(expected, rel=0, abs=ATOL), where
    else:
        assert got == expected, where


@pytest.mark.parametrize("variant", [v for v in compare_variants() if v.controller == "observer"],
                         ids=lambda v: v.name)
@needs_compiler
def test_the_compiled_loop_reproduces_the_python_loop(robot, experiment, variant):
    python = run_experiment(experiment, variant, robot=robot)
    compiled = run_closed_loop(experiment, variant, robot=robot, backend="compiled")
    _assert_same_run(python, compiled)
    assert compiled.metrics["tracking_error"]["share_all_inside_band"] == \
        python.metrics["tracking_error"]["share_all_inside_band"]


@pytest.mark.parametrize("settings", [
    dict(coulomb=False, quantize=False, substeps=3),
    dict(coulomb=True, quantize=True, substeps=1),
], ids=["smooth_exact", "one_substep"])
@needs_compiler
def test_plant_settings_reach_the_compiled_loop(robot, experiment, settings):
    short = replace(experiment, duration=1.5, **settings)
    python = run_experiment(short, robot=robot)
    compiled = run_closed_loop(short, robot=robot, backend="compiled")
    _assert_same_run(python, compiled)
    if not settings["quantize"]:
        np.testing.assert_array_equal(compiled.series["q_measured"], compiled.series["q"])
    if not settings["coulomb"]:
        np.testing.assert_array_equal(compiled.series["tau_friction"], 0.0)


@needs_compiler
def test_a_given_plant_and_gains_are_used(robot, experiment):
    """What-if friction levels and other gains go in through P, not into the C."""
    short = replace(experiment, duration=1.0)
    gains = replace(experiment.gains(), Kp=6.0)
    friction = [0.5, 0.4, 0.05]

    def plant(backend):
        return Plant(robot, substeps=short.substeps, coulomb_friction=friction,
                     backend=backend)

    python = run_experiment(short, robot=robot, gains=gains, plant=plant("compiled"))
    compiled = run_closed_loop(short, robot=robot, gains=gains, plant=plant("vm"),
                               backend="compiled")
    _assert_same_run(python, compiled)
    default = run_closed_loop(short, robot=robot, backend="compiled")
    assert np.abs(default.series["u"] - compiled.series["u"]).max() > 1e-3


@needs_compiler
def test_the_virtual_machine_runs_the_same_loop(robot, experiment):
    short = replace(experiment, duration=0.25)
    compiled = run_closed_loop(short, robot=robot, backend="compiled")
    vm = run_closed_loop(short, robot=robot, backend="vm")
    _assert_same_run(compiled, vm)


@needs_compiler
def test_one_build_serves_any_duration(robot, experiment):
    run = prepare_closed_loop(experiment, robot=robot, backend="compiled")
    whole = run.loop(run.X0, run.t, run.P)
    head = run.loop(run.X0, run.t[:500], run.P)
    np.testing.assert_array_equal(head, whole[:500])
    with pytest.raises(ValueError, match="X0 needs"):
        run.loop(run.X0[:-1], run.t, run.P)


@pytest.mark.parametrize("resolution", [1.0, 2 * np.pi / 400000], ids=["unit", "encoder"])
def test_encoder_reading_is_numpy_rint(resolution):
    """Ties to even, the sign of zero, large counts: Q(q) = rint(q/r)·r for every double
    (with r = 1 the ties are exact)."""
    rng = np.random.default_rng(7)
    counts = np.concatenate([
        np.arange(-6, 7) + 0.5,
        [-0.3, -0.0, 0.0, 0.3, 0.49999999999999994, -0.49999999999999994,
         2.0**52 + 1.0, -(2.0**52) - 1.0, 4503599627370495.5],
        rng.uniform(-3e5, 3e5, 20000),
        np.round(rng.uniform(-3e5, 3e5, 2000)) + 0.5])
    q = counts * resolution
    y = ca.SX.sym("y")
    reading = ca.Function("reading", [y], [encoder_reading(y, resolution)])
    got = np.asarray(reading.map(q.size)(q.reshape(1, -1))).ravel()
    expected = np.rint(q / resolution) * resolution
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(expected))
    if resolution == 1.0:  # -5.5 … 6.5 round to the even neighbour
        np.testing.assert_array_equal(got[:13], [-6, -4, -4, -2, -2, 0, 0, 2, 2, 4, 4, 6, 6])


def test_quintic_reference_is_the_trajectory_to_the_last_bit(experiment):
    trajectory: QuinticTrajectory = experiment.trajectory
    t = np.concatenate([[-1.0, 0.0], np.arange(16001) * 1e-3, [15.0, 15.5, 40.0]])
    start = np.asarray(trajectory.start)
    ts = ca.SX.sym("t")
    fn = ca.Function("ref", [ts], list(quintic_reference(
        ts, ca.DM(start), ca.DM(np.asarray(trajectory.goal) - start), trajectory.t_final,
        trajectory.t_final**2)))
    got = [np.asarray(out).T for out in fn.map(t.size)(t.reshape(1, -1))]
    for a, b, name in zip(got, trajectory.sample(t), ("x_d", "xd_dot", "xd_ddot")):
        np.testing.assert_array_equal(a, b, err_msg=name)


def test_the_baseline_stays_on_the_python_loop(robot, experiment):
    with pytest.raises(ValueError, match="observer only"):
        run_closed_loop(experiment, Variant("bd", "backward_difference", "measured"),
                        robot=robot)


def test_the_compiled_loop_stays_on_the_run_side():
    code = ("import sys; from dataclasses import replace; "
            "from cso_codegen.runtime.loop.closed_loop import run_closed_loop; "
            "from cso_codegen.runtime.experiment.definition import paper_experiment; "
            "r = run_closed_loop(replace(paper_experiment(), duration=0.01)); "
            "assert 'sympy' not in sys.modules, 'sympy'; "
            "assert not [m for m in sys.modules if m.startswith('cso_codegen.codegen')]; "
            "print(len(r.series['t']))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.strip() == "11", out.stderr


def test_simulate_engine_compiled_writes_the_same_metrics(tmp_path):
    from cso_codegen.runtime.show.simulate import main

    short = tmp_path / "short.toml"
    data = ROOT / "cso_codegen" / "runtime" / "experiment" / "data"
    text = (data / "paper_experiment.toml").read_text()
    gains = (data / "paper_gains.toml").as_posix()
    short.write_text(text.replace("duration = 16.0", "duration = 0.5")
                     .replace('gains = "paper_gains.toml"', f'gains = "{gains}"'))
    docs = {}
    for engine in ("python", "compiled"):
        out = tmp_path / engine
        assert main(["--experiment", str(short), "--out", str(out), "--engine", engine]) == 0
        docs[engine] = json.loads((out / "metrics.json").read_text())
    assert docs["compiled"]["experiment"]["engine"] == "compiled"
    _assert_same_metrics(docs["python"]["variants"], docs["compiled"]["variants"])
