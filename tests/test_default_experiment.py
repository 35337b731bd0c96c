"""A default experiment for any robot: `experiment init` and `simulate --robot` alone.

The start pose must lie inside the joint limits and clear of every singularity the
pre-flight measures, the move must pass the pre-flight, the file must load as an
experiment, the plant data must be stated, and the starting gains must follow the
documented rule K_p,i = κ H_ii(q₀) / (torque per volt)_i (H from Pinocchio here) of
`runtime.first_guess`.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from generated_robots import artifacts_root, load_shipped

from cso_codegen.runtime.experiment.default_experiment import (
    PREFLIGHT_THRESHOLD,
    build_default_experiment,
    write_default_experiment,
)
from cso_codegen.runtime.experiment.definition import load_experiment
from cso_codegen.runtime.experiment.preflight import joint_limits, singularity_measures


@pytest.fixture(scope="module", params=["a465", "rrp_arm"])
def shipped(request):
    return load_shipped(request.param, backend="serialized")


def test_start_pose_inside_limits_and_clear_of_singularities(shipped):
    desc, robot = shipped
    default = build_default_experiment(robot)
    lower, upper = joint_limits(robot)
    span = upper - lower
    assert np.all(default.q_start > lower + 0.1 * span)
    assert np.all(default.q_start < upper - 0.1 * span)
    measures = np.array(singularity_measures(robot, default.q_start[None, :]))[:, 0]
    assert measures.min() > PREFLIGHT_THRESHOLD, measures
    assert default.score > PREFLIGHT_THRESHOLD
    np.testing.assert_allclose(default.trajectory.start, robot.fk(default.q_start), atol=0)
    np.testing.assert_allclose(default.trajectory.goal, robot.fk(default.q_goal), atol=0)


def test_starting_gains_follow_the_rule(shipped):
    pin_ref = pytest.importorskip("pinocchio_reference")
    desc, robot = shipped
    default = build_default_experiment(robot)
    H = pin_ref.Reference.from_description(desc).inertia(default.q_start)
    tpv = np.array([j.torque_per_volt for j in desc.joints])
    m = np.asarray(default.guess.scaling) * np.diag(H)  # K_p,i = κ m_i / b_i, m_i = s_i H_ii
    np.testing.assert_allclose(default.gains["Kp"], default.guess.kappa * m / tpv, rtol=1e-3)
    assert len(default.guess.scaling) == robot.dof and min(default.guess.scaling) > 0


def test_init_writes_an_experiment_that_loads(shipped, tmp_path, monkeypatch):
    desc, robot = shipped
    monkeypatch.setenv("CSO_GENERATED_DIR", str(artifacts_root(desc)))
    path, gains_path = write_default_experiment(robot, tmp_path)
    experiment = load_experiment(path)
    default = build_default_experiment(robot)
    np.testing.assert_allclose(experiment.joint_guess, default.q_start, rtol=1e-9)
    np.testing.assert_allclose(experiment.trajectory.goal, default.trajectory.goal, rtol=1e-9)
    text = path.read_text()
    for joint in desc.joints:  # the plant the URDF may not give is stated, in its units
        effort, position = ("N m", "rad") if joint.revolute else ("N", "m")
        assert f"{joint.name}: torque_per_volt {joint.torque_per_volt:g} {effort}/V" in text
        assert (f"encoder_counts {joint.encoder_counts} "
                f"({joint.encoder_resolution:.3g} {position} per count") in text
        source = dict(joint.sources).get("encoder_counts")
        assert source is None or f"per count; {source})" in text
        assert f"viscous {joint.viscous_friction:g} {effort} s/{position}" in text
    from cso_codegen.runtime.experiment.default_experiment import shipped_tuned_gains
    from cso_codegen.runtime.experiment.gains import load_gains

    tuned = shipped_tuned_gains(robot)  # the shipped tuned gains where they fit, else the guess
    expected = (load_gains(tuned).diagonal("Kp", robot.dof).tolist() if tuned is not None
                else default.gains["Kp"])
    assert experiment.gains().diagonal("Kp", robot.dof).tolist() == expected


def test_command_line_init_and_simulate(tmp_path):
    """`experiment init --robot rrp_arm` and `simulate --robot rrp_arm` with no file."""
    desc, _ = load_shipped("rrp_arm", backend="serialized")
    env = {"CSO_GENERATED_DIR": str(artifacts_root(desc))}
    import os

    env = {**os.environ, **env}
    run = [sys.executable, "-m", "cso_codegen"]
    init = subprocess.run(run + ["experiment", "init", "--robot", "rrp_arm", "--out",
                                 str(tmp_path / "init")], capture_output=True, text=True,
                          env=env)
    assert init.returncode == 0, init.stderr
    assert (tmp_path / "init" / "rrp_arm_experiment.toml").is_file()
    out = tmp_path / "sim"
    sim = subprocess.run(run + ["simulate", "--robot", "rrp_arm", "--out", str(out)],
                         capture_output=True, text=True, env=env)
    assert sim.returncode == 0, sim.stderr
    assert "no --experiment: the default experiment of rrp_arm" in sim.stdout
    assert "torque_per_volt" in sim.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    final = np.abs(metrics["variants"]["observer"]["metrics"]["tracking_error"]["final"])
    assert np.all(final < 1e-3)
    bad = subprocess.run(run + ["experiment", "init", "--robot", "no_such_robot"],
                         capture_output=True, text=True, env=env)
    assert bad.returncode == 2 and "no generated artifacts for robot 'no_such_robot'" in (
        bad.stderr)


def test_start_and_move_leave_the_actuators_room_against_gravity():
    """two_link_planar: its best-conditioned poses stretch the arm sideways, where
    gravity takes more than half of the ±30 N m; the default keeps the load at most half
    of it."""
    from cso_codegen.runtime.experiment.default_experiment import MAX_GRAVITY_LOAD, gravity_load

    _, robot = load_shipped("two_link_planar", backend="serialized")
    default = build_default_experiment(robot)
    t = np.linspace(0.0, default.trajectory.t_final, 31)
    from cso_codegen.runtime.experiment.preflight import check_trajectory

    report = check_trajectory(robot, (t, default.trajectory.sample(t)[0]), 0.02,
                              q_guess=default.q_start)
    assert report.ok
    assert gravity_load(robot, report.q).max() <= MAX_GRAVITY_LOAD


def test_init_into_a_folder_that_cannot_be_made_is_exit_2_naming_it(tmp_path, capsys):
    from cso_codegen.runtime.experiment.default_experiment import main

    plain = tmp_path / "a_file"
    plain.write_text("not a folder\n")
    assert main(["init", "--robot", "a465_planar", "--out", str(plain)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --out {plain}: ") and "Traceback" not in err
    assert plain.read_text() == "not a folder\n"


def test_init_takes_the_shipped_tuned_gains_only_for_the_plant_they_were_tuned_on(
        tmp_path, monkeypatch):
    """A tuned file ships as data/<robot>_tuned_gains.toml with the plant fingerprint of
    the run that tuned it: experiment init (and simulate --robot) copy it and say so; a
    file tuned on another plant, or one that does not fit the gain layout, is passed
    over for the first guess."""
    from cso_codegen.runtime.experiment import default_experiment as de

    desc, robot = load_shipped("rrp_arm", backend="serialized")
    monkeypatch.setenv("CSO_GENERATED_DIR", str(artifacts_root(desc)))
    data = tmp_path / "data"
    data.mkdir()
    monkeypatch.setattr(de, "DATA", data)
    gains = ("[gains]\nKp = [1.5, 2.5, 3.5]\nLambda_x = 7.0\nLambda_z = 8.0\nK_beta = 9.0\n"
             "K_gamma = 0.1\nk_d = 20.0\nk = 0.02\nsign_eps = 0.0\n")
    tuned = data / "rrp_arm_tuned_gains.toml"
    tuned.write_text(f"# {de.FINGERPRINT_LINE} {de.plant_fingerprint(robot.manifest)}\n"
                     + gains)
    path, gains_path = write_default_experiment(robot, tmp_path / "a")
    assert de.gains_origin(gains_path).startswith("The shipped tuned gains for rrp_arm")
    assert load_experiment(path).gains().diagonal("Kp", 3).tolist() == [1.5, 2.5, 3.5]
    first_guess = build_default_experiment(robot).gains["Kp"]
    for text in (f"# {de.FINGERPRINT_LINE} 0123456789abcdef\n" + gains,  # another plant
                 f"# {de.FINGERPRINT_LINE} {de.plant_fingerprint(robot.manifest)}\n"
                 + gains.replace("[1.5, 2.5, 3.5]", "[1.5, 2.5]")):  # another layout
        tuned.write_text(text)
        path, gains_path = write_default_experiment(robot, tmp_path / "b")
        assert de.gains_origin(gains_path).startswith("the first guess")
        assert load_experiment(path).gains().diagonal("Kp", 3).tolist() == first_guess
    # the fingerprint follows the plant: another encoder is another plant
    manifest = json.loads(json.dumps(robot.manifest))
    manifest["plant"]["joints"][0]["encoder_counts"] = 4096
    assert de.plant_fingerprint(manifest) != de.plant_fingerprint(robot.manifest)
    # ... and a reworded source is not
    manifest = json.loads(json.dumps(robot.manifest))
    manifest["plant"]["joints"][0]["sources"]["encoder_counts"] = "reworded"
    assert de.plant_fingerprint(manifest) == de.plant_fingerprint(robot.manifest)
