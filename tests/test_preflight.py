"""Singularity pre-flight (Remark 1): trajectories near singularities are refused in time.

The six-axis A465 has a wrist singularity (q5 = 0), a representation singularity of its
ZYZ angles (tool axis vertical) and a reach limit; the planar arm an elbow singularity.
Each is crossed by a desired trajectory here, and the check must refuse it naming a time
and pose where it happens; a trajectory that keeps clear is accepted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import planar_experiment_text
from generated_robots import artifacts_root, load_shipped

from cso_codegen.runtime.experiment.preflight import (
    PreflightError,
    check_trajectory,
    main,
    solve_ik,
)
from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory

WORK_POSE = np.radians([10, 20, -30, 20, -50, 30])  # wrist bent, tool axis tilted


@pytest.fixture(scope="module")
def a465():
    return load_shipped("a465")


@pytest.fixture(scope="module")
def planar():
    return load_shipped("a465_planar")


def samples(trajectory: QuinticTrajectory, count: int = 201):
    t = np.linspace(0.0, trajectory.t_final, count)
    return t, trajectory.sample(t)[0]


def between(robot, qa, qb, t_final=2.0):
    return QuinticTrajectory(tuple(robot.fk(qa)), tuple(robot.fk(qb)), t_final)


def test_clear_trajectory_is_accepted(a465):
    _, robot = a465
    x = robot.fk(WORK_POSE)
    goal = x + np.array([0.05, 0.06, -0.05, math.radians(15), math.radians(10),
                         math.radians(-15)])
    report = check_trajectory(robot, samples(QuinticTrajectory(tuple(x), tuple(goal), 3.0)),
                              0.02, q_guess=WORK_POSE)
    assert report.ok, report.message
    assert report.message.startswith("accepted")
    assert report.residual.max() < 1e-9
    for q, x_d in zip(report.q[::20], report.x_d[::20]):
        np.testing.assert_allclose(robot.fk(q), x_d, atol=1e-9)
    assert report.conditioning.min() > 0.1 and report.representation.min() > 0.4


def test_wrist_singularity_is_refused_naming_time_and_pose(a465):
    _, robot = a465
    qa, qb = WORK_POSE.copy(), WORK_POSE.copy()
    qa[4], qb[4] = math.radians(-30), math.radians(30)  # the wrist passes q5 = 0
    report = check_trajectory(robot, samples(between(robot, qa, qb)), 0.02, q_guess=qa)
    assert not report.ok
    first = report.problems[0]
    assert "kinematic singularity" in first and "at t = " in first and "pose x_d = [" in first
    k = report.worst
    assert 0.8 < report.t[k] < 1.2  # mid-way, where q5 crosses 0
    assert abs(report.q[k, 4]) < 0.05
    assert report.representation[k] > 0.5  # not the representation's fault


def test_representation_singularity_is_refused(a465):
    _, robot = a465
    x = robot.fk(WORK_POSE)
    goal = x.copy()
    goal[4] = math.radians(2.0)  # ZYZ theta -> 0: the tool axis turns vertical
    report = check_trajectory(robot, samples(QuinticTrajectory(tuple(x), tuple(goal), 2.0)),
                              0.05, q_guess=WORK_POSE)
    assert not report.ok
    assert any("representation singularity" in p for p in report.problems)
    assert report.representation.min() < 0.05 < report.kinematic[report.worst]


def test_out_of_reach_is_refused(a465):
    _, robot = a465
    x = robot.fk(WORK_POSE)
    goal = x + np.array([0.6, 0, 0, 0, 0, 0])
    report = check_trajectory(robot, samples(QuinticTrajectory(tuple(x), tuple(goal), 2.0)),
                              0.02, q_guess=WORK_POSE)
    assert not report.ok and "not reachable" in report.problems[0]


def test_branch_cut_is_refused(a465):
    _, robot = a465
    x = robot.fk(WORK_POSE)
    goal = x.copy()
    goal[5] = math.pi - 0.02  # psi up to its branch cut at +-pi
    report = check_trajectory(robot, samples(QuinticTrajectory(tuple(x), tuple(goal), 2.0)),
                              0.02, q_guess=WORK_POSE)
    assert any("branch cut" in p for p in report.problems), report.problems[:3]


def test_planar_paper_trajectory_accepted_and_elbow_singularity_refused(planar):
    _, robot = planar
    guess = np.radians([90.0, -90.0, 0.0])
    paper = QuinticTrajectory((0.406, 0.305, 0.0), (0.45, 0.35, math.radians(45)), 15.0)
    report = check_trajectory(robot, samples(paper), 0.05, q_guess=guess)
    assert report.ok, report.message
    stretched = QuinticTrajectory((0.406, 0.305, 0.0), (0.604, 0.35, 0.0), 5.0)  # elbow straight
    report = check_trajectory(robot, samples(stretched), 0.05, q_guess=guess)
    assert not report.ok
    assert "kinematic singularity" in report.problems[0]
    assert 3.5 < report.t[report.worst] <= 5.0


def test_inverse_kinematics_solves_fk(a465, planar):
    for _, robot in (a465, planar):
        rng = np.random.default_rng(7)
        for _ in range(10):
            q = rng.uniform(-1.0, 1.0, robot.dof)
            if float(robot.conditioning(q)[0]) < 0.05:
                continue
            solved, residual = solve_ik(robot, robot.fk(q), q + rng.normal(scale=0.05,
                                                                        size=robot.dof))
            assert residual < 1e-10
            np.testing.assert_allclose(robot.fk(solved), robot.fk(q), atol=1e-10)


def test_bad_samples_are_rejected(a465):
    _, robot = a465
    with pytest.raises(PreflightError, match="shape"):
        check_trajectory(robot, (np.zeros(3), np.zeros((3, 5))), 0.02)
    with pytest.raises(PreflightError, match="threshold"):
        check_trajectory(robot, (np.zeros(1), np.zeros((1, 6))), 1.5)


def test_command_line(a465, capsys):
    desc, robot = a465
    root = str(artifacts_root(desc))
    x = robot.fk(WORK_POSE)
    start = [*x[:3], *np.degrees(x[3:])]
    guess = list(np.degrees(WORK_POSE))
    common = ["--robot", "a465", "--generated", root, "--angle-unit", "deg", "--t-final", "3",
              "--samples", "101", "--guess", *map(str, guess)]
    good = [start[0] + 0.05, *start[1:]]
    assert main([*common, "--start", *map(str, start), "--goal", *map(str, good)]) == 0
    assert capsys.readouterr().out.startswith("accepted")
    far = [start[0] + 0.6, *start[1:]]
    assert main([*common, "--start", *map(str, start), "--goal", *map(str, far)]) == 1
    out = capsys.readouterr().out
    assert out.startswith("refused: at t = ") and "not reachable" in out
    assert main([*common, "--start", "0.1", "--goal", *map(str, far)]) == 2
    assert "error:" in capsys.readouterr().err


# The paper's trajectory keeps a conditioning of 0.23 or more: it cannot tell a default
# threshold of 0 from 0.02. This one comes to 0.0166 (0.01658) at its goal (elbow nearly straight;
# measured), so the default refuses it and a threshold of 0.01 accepts it.
NEAR_SINGULAR = ["--start", "0.406", "0.305", "0", "--goal", "0.6052", "0.35", "0",
                 "--t-final", "2", "--guess", "1.5707963", "-1.5707963", "0"]


def test_the_default_threshold_refuses_what_a_lower_one_accepts(planar, capsys):
    desc, robot = planar
    common = ["--robot", "a465_planar", "--generated", str(artifacts_root(desc)),
              *NEAR_SINGULAR]
    assert main(common) == 1
    out = capsys.readouterr().out
    assert "kinematic singularity" in out and "threshold 0.02" in out
    assert main([*common, "--threshold", "0.01"]) == 0
    assert "smallest conditioning 0.0165" in capsys.readouterr().out


def test_simulate_refuses_it_at_its_default_threshold(tmp_path, capsys):
    from cso_codegen.runtime.show.simulate import main as simulate

    experiment = tmp_path / "near_singular.toml"
    experiment.write_text(planar_experiment_text(duration=2.0, goal="[0.6052, 0.35, 0.0]",
                                                 t_final=2.0))
    out = tmp_path / "sim"
    assert simulate(["--experiment", str(experiment), "--out", str(out)]) == 1
    assert "pre-flight (Remark 1): refused" in capsys.readouterr().out
    assert not out.exists()


def test_one_default_threshold_for_the_preflight_the_simulation_and_the_c_demo():
    """cso_codegen/thresholds.py holds it; both CLIs default to it and print it, and the
    generated demo and bare-metal example refuse a step below it."""
    from pathlib import Path

    from cso_codegen.runtime.experiment import preflight
    from cso_codegen.runtime.show import simulate
    from cso_codegen.thresholds import SINGULARITY_THRESHOLD

    for parser, option in ((preflight._parser(), "threshold"),
                           (simulate._parser(), "preflight_threshold")):
        assert parser.get_default(option) == SINGULARITY_THRESHOLD
        assert f"default {SINGULARITY_THRESHOLD:g})" in " ".join(parser.format_help().split())
    folder = Path(__file__).resolve().parents[1] / "generated" / "a465_planar"
    for source in (folder / "demo" / "a465_planar_demo.c",
                   folder / "target" / "a465_planar_baremetal.c"):
        assert (f"gains.min_conditioning = A465_PLANAR_CSO_REAL({SINGULARITY_THRESHOLD!r});"
                in source.read_text()), source


def _inequalities(text: str):
    import re

    number = r"(-?[0-9.]+(?:e[-+]?[0-9]+)?)"
    for a, op, b in re.findall(number + r" (<|>=) " + number, text):
        yield float(a), op, float(b)


def test_refusals_name_the_failing_part_with_true_inequalities(a465):
    """Near the ZYZ singularity J_A's conditioning drops below the threshold before the
    representation measure does (T⁻¹ grows as 1/sin²ϑ): such a sample is not called a
    kinematic singularity, and every printed inequality holds."""
    _, robot = a465
    x = robot.fk(WORK_POSE)
    goal = x.copy()
    goal[4] = math.radians(2.0)
    report = check_trajectory(robot, samples(QuinticTrajectory(tuple(x), tuple(goal), 2.0)),
                              0.02, q_guess=WORK_POSE)
    first = next(p for p in report.problems if "conditioning" in p or "singularity" in p)
    k = int(np.argmax(report.conditioning < 0.02))
    assert report.kinematic[k] >= 0.02 and report.representation[k] >= 0.02
    assert "kinematic singularity" not in first and "representation" in first, first
    checked = 0
    for problem in report.problems:
        for a, op, b in _inequalities(problem):
            assert (a < b) if op == "<" else (a >= b), problem
            checked += 1
    assert checked >= 3  # the first singular sample states three
