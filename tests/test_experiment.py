"""The paper's Section 4 experiment, closed in simulation with the paper's gains.

The claims checked are the paper's (Figs. 3–5 and their text): tracking and observation
errors below 1 mm or 0.5° during most of the motion, input voltages within a few volts,
neither chattering nor saturation. The plant is the shipped one (manifest numbers,
Coulomb friction on, encoder quantisation on); nothing here is tuned to pass.

Chattering is measured by the total variation of the input per second,
TV = Σ_k |u_{k+1} − u_k| / duration, per joint. The bound, 10 V/s, is what a
chattering-free input of this law can reach with margin:
- the motion itself: the voltages of Fig. 5 span about 6 V (−2 … 4 V); a signal crossing
  that range twice in the 16 s run has TV ≈ 0.75 V/s;
- the sign(s_1) term of σ̇ (16) ramps σ at ±1 per second per axis; through
  −K_p J⁻¹ K_γ σ (18) the input ramps at most K_p Σ_j |J⁻¹_ij| K_γ,j ≈ 2.3, 4.5, 3.1 V/s
  on this trajectory — even flipping at every sample it cannot add more;
- encoder steps through the observer gain k_d: ≈ 2 V/s on the wrist (its encoder is
  coarsest and J⁻¹'s wrist row largest; without quantisation its TV drops to ≈ 0.8 V/s).
The sum, ≈ 7.5 V/s, sits below 10 V/s; the backward-difference baseline, whose velocity
jumps by one encoder count per sample period, is at 55–185 V/s and must fail it.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import planar_experiment_text
from toolchain import BACKEND

from cso_codegen.runtime.experiment.definition import (
    ExperimentError,
    Variant,
    compare_variants,
    initial_joints,
    load_experiment,
    paper_experiment,
)
from cso_codegen.runtime.experiment.gains import paper_gains
from cso_codegen.runtime.loop.run import run_experiment
from cso_codegen.runtime.show.simulate import main as simulate_main

TV_BOUND = 10.0  # V/s per joint, see the module docstring
BAND = np.array([1e-3, 1e-3, math.radians(0.5)])


@pytest.fixture(scope="module")
def experiment():
    return paper_experiment()


@pytest.fixture(scope="module")
def runs(experiment):
    from cso_codegen import load_robot

    robot = load_robot(experiment.robot, backend=BACKEND)
    return {v.name: run_experiment(experiment, v, robot=robot) for v in compare_variants()}


@pytest.fixture(scope="module")
def paper_run(runs):
    return runs["observer"]


def test_the_shipped_experiment_is_section_4(experiment):
    assert experiment.robot == "a465_planar"
    np.testing.assert_allclose(experiment.initial_pose, [0.4076, 0.301, math.radians(-0.5)])
    np.testing.assert_allclose(experiment.trajectory.start, [0.406, 0.305, 0.0])
    np.testing.assert_allclose(experiment.trajectory.goal, [0.45, 0.35, math.radians(45.0)])
    assert experiment.trajectory.t_final == 15.0
    assert experiment.duration == 16.0 and experiment.sample_period == 1e-3
    assert experiment.samples == 16000
    assert experiment.observer_start == "desired"
    assert experiment.coulomb and experiment.quantize
    assert experiment.gains() == paper_gains()


def test_initial_joints_solve_the_initial_pose(robot, experiment):
    q0 = initial_joints(robot, experiment.initial_pose, experiment.joint_guess)
    np.testing.assert_allclose(robot.fk(q0), experiment.initial_pose, rtol=0, atol=1e-12)
    assert np.all(np.abs(np.degrees(q0) - [90.0, -90.0, 0.0]) < 2.0)


def test_the_run_starts_where_the_paper_starts(paper_run, experiment):
    s = paper_run.series
    assert s["t"][0] == 0.0 and s["t"][-1] == pytest.approx(16.0)
    np.testing.assert_allclose(s["x"][0], experiment.initial_pose, atol=1e-12)
    np.testing.assert_allclose(s["qd"][0], 0.0)
    # x̂(0) = x_d(0): the initial error is all observation error, z(0) = x(0) − x_d(0)
    np.testing.assert_allclose(s["z"][0], np.subtract(experiment.initial_pose,
                                                      experiment.trajectory.start), atol=3e-5)


def test_errors_bounded_and_decaying(paper_run):
    s = paper_run.series
    t, e, z = s["t"], np.abs(s["tracking_error"]), np.abs(s["z"])
    early, late = t < 2.0, t >= 2.0
    # bounded: within a few centimetres / degrees, far from singularities, inside limits
    assert np.all(e.max(axis=0) < [0.02, 0.02, math.radians(3.0)])
    assert np.all(z.max(axis=0) < [0.02, 0.02, math.radians(3.0)])
    assert paper_run.metrics["joints"]["inside_limits"]
    assert paper_run.metrics["joints"]["min_conditioning"] > 0.1
    # decaying: after the transient every axis is well below its early peak
    assert np.all(e[late].max(axis=0) < 0.5 * e[early].max(axis=0))
    assert np.all(z[late].max(axis=0) < 0.5 * z[0])


def test_after_two_seconds_inside_1_mm_and_half_a_degree(paper_run):
    late = paper_run.series["t"] >= 2.0
    peak = np.abs(paper_run.series["tracking_error"][late]).max(axis=0)
    assert np.all(peak < BAND), peak / BAND
    np.testing.assert_allclose(paper_run.metrics["tracking_error"]["max_abs_after_settle"], peak)


def test_observation_error_inside_the_band_after_two_seconds(paper_run):
    late = paper_run.series["t"] >= 2.0
    assert np.all(np.abs(paper_run.series["z"][late]).max(axis=0) < BAND)


def test_most_of_the_run_inside_1_mm_and_half_a_degree(paper_run):
    inside = np.all(np.abs(paper_run.series["tracking_error"]) < BAND, axis=1)
    assert inside.mean() >= 0.95
    assert paper_run.metrics["tracking_error"]["share_all_inside_band"] == pytest.approx(
        inside.mean())


def test_input_within_4_volts_never_saturated(paper_run):
    u = paper_run.series["u"]
    assert np.all(np.abs(u) < 4.0), (u.min(axis=0), u.max(axis=0))
    assert not paper_run.series["saturated"].any()
    assert paper_run.metrics["input"]["saturation_count"] == 0


def test_no_chattering(paper_run):
    tv = np.abs(np.diff(paper_run.series["u"], axis=0)).sum(axis=0) / 16.0
    np.testing.assert_allclose(paper_run.metrics["input"]["total_variation_per_second"], tv)
    assert np.all(tv < TV_BOUND), tv


def test_the_sign_ramp_part_of_the_bound(robot, paper_run):
    """K_p Σ_j |J⁻¹_ij| K_γ,j along the run: the rate sign(s_1) can give the input."""
    gains = paper_gains()
    J_inv = robot.jacobian_inv.batch(paper_run.series["q"][::50])
    ramp = (gains.diagonal("Kp", 3)[None, :, None] * np.abs(J_inv)
            * gains.diagonal("K_gamma", 3)[None, None, :]).sum(axis=2)
    assert np.all(ramp.max(axis=0) < 5.0)


def test_the_backward_difference_baseline_chatters(runs):
    """The paper's motivation: the same law on differenced positions fails the TV bound."""
    for name in ("backward_difference", "backward_difference_no_sd"):
        tv = np.asarray(runs[name].metrics["input"]["total_variation_per_second"])
        assert np.all(tv > 2 * TV_BOUND), (name, tv)
    observer = np.asarray(runs["observer_no_sd"].metrics["input"]["total_variation_per_second"])
    assert np.all(observer < TV_BOUND)


def test_measured_start_keeps_the_initial_offset_alive(runs, experiment):
    """x̂(0) = x(0): s(0) = Λ_x Δx(0) and s_d = s(0) e^{−kt} hold Δx ≈ Δx(0) e^{−kt}
    (k = 0.01: a 100 s time constant), so the 1 mm claim fails for the whole run — the
    reason the shipped experiment starts the observer at x_d(0)."""
    run = runs["observer_measured"]
    s = run.series
    dx0 = np.subtract(experiment.initial_pose, experiment.trajectory.start)
    for centre in (3.0, 6.0, 9.0, 12.0):
        window = np.abs(s["t"] - centre) <= 0.5
        mean = s["tracking_error"][window].mean(axis=0)
        deviation = np.abs(mean - dx0 * math.exp(-0.01 * centre))
        assert np.all(deviation < [3e-4, 3e-4, math.radians(0.1)]), (centre, deviation)
    assert run.metrics["tracking_error"]["share_all_inside_band"] < 0.05
    # without s_d the same start tracks like the default
    assert runs["observer_no_sd"].metrics["tracking_error"]["share_all_inside_band"] > 0.9


def test_variants_are_distinct(runs):
    names = [v.name for v in compare_variants()]
    assert names[0] == "observer" and len(set(names)) == len(names) == len(runs)
    assert compare_variants("measured")[1] == Variant("observer_desired", "observer", "desired")
    with pytest.raises(ValueError, match="controller"):
        Variant("x", controller="pid")


# --------------------------------------------------------------------------- files, CLI



@pytest.fixture
def experiment_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(planar_experiment_text())
    return path


@pytest.mark.parametrize("old, new, field, rule", [
    ('duration = 0.05', 'duration = -1.0', "experiment.duration", "> 0"),
    ('pose = [0.4076, 0.301, -0.5]', 'pose = [0.4076, 0.301]', "initial.pose", "3 numbers"),
    ('t_final = 15.0', 't_final = 15.0\nspeed = 2', "trajectory.speed", "unknown key"),
    ('robot = "a465_planar"', 'robot = "no_such_robot"', "experiment.robot", "no generated"),
    ('angle_unit = "deg"', 'angle_unit = "grad"', "experiment.angle_unit", "one of"),
    ('[initial]', '[start]', "[start]", "unknown table"),
])
def test_bad_experiment_files(experiment_file, old, new, field, rule):
    experiment_file.write_text(experiment_file.read_text().replace(old, new))
    with pytest.raises(ExperimentError) as err:
        load_experiment(experiment_file)
    message = str(err.value)
    assert str(experiment_file) in message and field in message and rule in message, message


def test_simulate_writes_metrics_series_and_figures(experiment_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert simulate_main(["--experiment", str(experiment_file), "--out", str(out)]) == 0
    for name in ("metrics.json", "timeseries.npz", "fig3_tracking.png", "fig4_errors.png",
                 "fig5_inputs.png"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["variants"]) == ["observer"]
    series = np.load(out / "timeseries.npz")
    assert series["observer/u"].shape == (51, 3)
    assert "observer" in capsys.readouterr().out
    assert not [p for p in out.iterdir() if p.name.startswith(".simulate-")]


def test_simulate_compare_and_observer_start(experiment_file, tmp_path):
    out = tmp_path / "cmp"
    assert simulate_main(["--experiment", str(experiment_file), "--out", str(out),
                          "--compare", "--observer-start", "measured"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["variants"]) == {v.name for v in compare_variants("measured")}
    assert doc["variants"]["observer"]["observer_start"] == "measured"
    assert (out / "backward_difference" / "fig5_inputs.png").is_file()


def test_simulate_rejects_bad_gains_with_exit_2(experiment_file, tmp_path, capsys):
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS

    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER_GAINS.read_text().replace("Kp = 8.0", "Kp = -8.0"))
    out = tmp_path / "never"
    assert simulate_main(["--experiment", str(experiment_file), "--gains", str(bad),
                          "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "gains.Kp" in err and "> 0" in err
    assert not out.exists()


def test_plant_switches_reach_the_plant(experiment):
    short = replace(experiment, duration=0.2, coulomb=False, quantize=False)
    run = run_experiment(short)
    np.testing.assert_array_equal(run.series["tau_friction"], 0.0)
    np.testing.assert_array_equal(run.series["q_measured"], run.series["q"])
