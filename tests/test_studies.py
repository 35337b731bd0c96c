"""tune and sweep: the objective, the first guess, the CLI (outputs, resume, bad input) and
the Dask engine (bit-for-bit equal to the local run; a killed worker loses no run)."""

from __future__ import annotations

import json
import math
import os
import signal
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory
from cso_codegen.runtime.load.artifacts import find_artifacts
from cso_codegen.runtime.load.compiled import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def test_pareto_front_against_brute_force():
    from cso_codegen.studies.objective import pareto_front

    rng = np.random.default_rng(5)
    points = rng.uniform(size=(60, 2))
    points[7] = points[3]  # a tie: neither dominates the other
    front = set(pareto_front(points).tolist())
    for i, p in enumerate(points):
        dominated = any((q[0] <= p[0] and q[1] <= p[1]) and (q[0] < p[0] or q[1] < p[1])
                        for q in points)
        assert (i in front) == (not dominated)
    assert {3, 7} <= front or not ({3, 7} & front)


def test_a_mostly_infeasible_generation_shrinks_the_step_and_restarts_from_the_best():
    import argparse

    import cma

    from cso_codegen.studies.tune import MAX_RESTARTS, _maybe_restart, shrunk_step

    assert shrunk_step([True] * 3 + [False] * 11, 0.4, 0, True) == pytest.approx(0.2)
    assert shrunk_step([True] * 4 + [False] * 10, 0.4, 0, True) is None  # 4 >= 14/4
    assert shrunk_step([True] * 2 + [False] * 6, 0.4, 0, True) is None  # exactly a quarter
    assert shrunk_step([False] * 14, 0.4, 0, False) is None  # nothing feasible found yet
    assert shrunk_step([False] * 14, 0.1, MAX_RESTARTS, True) is None  # restarts used up
    assert shrunk_step([False] * 14, 0.1, MAX_RESTARTS - 1, True) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="empty"):
        shrunk_step([], 0.4, 0, True)
    args = argparse.Namespace(seed=3, popsize=6)
    es = cma.CMAEvolutionStrategy(np.zeros(4), 0.4, {"seed": 3, "verbose": -9})
    theta = [0.1, -0.2, 0.3, 0.0]
    state = {"evaluations": [{"index": 0, "theta": [0.0] * 4, "J": 5.0, "feasible": True},
                             {"index": 1, "theta": theta, "J": 2.0, "feasible": True},
                             {"index": 2, "theta": [1.0] * 4, "J": 1003.0,
                              "feasible": False}]}
    lost = {"evaluations": [{**e, "feasible": False} for e in state["evaluations"]]}
    assert _maybe_restart(cma, es, args, lost, [False] * 6, print) is es  # none found yet
    assert not lost.get("calibrated") and lost["restarts"] == []  # the stage stays open
    again = _maybe_restart(cma, es, args, state, [True] + [False] * 5, print)
    assert again is not es and again.sigma == pytest.approx(0.5 * es.sigma)
    np.testing.assert_allclose(again.mean, theta)  # from the best set, not the last
    assert again.popsize == 6 and len(again.ask()) == 6
    assert state["restarts"] == [{"evaluations": 3, "from_index": 1, "feasible": 1,
                                  "population": 6, "sigma": pytest.approx(0.2)}]
    # the first stage ends at a generation that needs no restart: no restart after it
    assert _maybe_restart(cma, again, args, state, [True] * 3 + [False] * 3, print) is again
    assert state["calibrated"]
    assert _maybe_restart(cma, again, args, state, [False] * 6, print) is again
    assert len(state["restarts"]) == 1


def test_eps_has_its_own_wider_box_and_cma_keeps_to_it():
    """--tune-eps: ε = 1e-2 e^θ with θ in ±5 (6.7e-5 … 1.5), the gains in ±3; cma keeps
    every entry inside its own box and uses ε's wider one."""
    import argparse
    from types import SimpleNamespace

    import cma

    from cso_codegen.codegen.law import gain_layout
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS, load_gains
    from cso_codegen.studies.tune import BOUND, EPS_BOUND, Space, _cma_options

    robot = SimpleNamespace(dof=3, manifest={"controller": {"gain_layout": gain_layout(3)}})
    space = Space(robot, load_gains(PAPER_GAINS), tune_eps=True)
    lower, upper = space.bounds()
    assert space.dim == len(upper) == 18 and upper[:-1] == [BOUND] * 17
    assert upper[-1] == EPS_BOUND and lower == [-b for b in upper]
    for theta, eps in ((-EPS_BOUND, 1e-2 * np.exp(-EPS_BOUND)), (EPS_BOUND, 1.484)):
        vector = space.vector([0.0] * 17 + [theta])
        assert vector[space.eps_index] == pytest.approx(eps, rel=1e-3)
        assert vector[:17].tolist() == space.base[:17].tolist()
    es = cma.CMAEvolutionStrategy(np.zeros(18), 2.0, _cma_options(
        argparse.Namespace(seed=1, popsize=40), 0, space.bounds()))
    thetas = np.array(es.ask())
    assert np.all(thetas >= np.array(lower)) and np.all(thetas <= np.array(upper))
    assert np.any(np.abs(thetas[:, -1]) > BOUND)  # ε goes where a gain may not
    assert Space(robot, load_gains(PAPER_GAINS), tune_eps=False).bounds()[1] == [BOUND] * 17


def test_goal_verdict_is_the_worst_held_out_plant():
    """Error, saturation, in-band share and input variation, each on the worst held-out
    plant; every reason it is not met is named."""
    from cso_codegen.studies.tune import goal_verdict

    def row(error, share=0.97, saturation=0, tv=(10.0, 20.0)):
        return {"max_error_after_settle_mm_deg": error, "share_inside_band": share,
                "saturation_count": saturation, "tv_per_second": list(tv)}

    band, limit = [1.0, 0.5], [30.0, 30.0]
    rows = {"payload_0_friction_x1": row([5.0, 5.0], tv=(99.0, 99.0)),  # not held out
            "holdout_C_payload_0_friction_x0.7": row([0.9, 0.1], tv=(29.0, 3.0)),
            "holdout_C_payload_2_friction_x1.3": row([0.2, 0.45], share=0.96)}
    verdict = goal_verdict(rows, band, limit, 0.95)
    assert verdict["met"] and verdict["plants"] == 2 and verdict["reasons"] == []
    assert verdict["worst_error_mm_deg"] == [0.9, 0.45]
    assert verdict["least_share_inside_band"] == 0.96
    assert verdict["max_tv_per_second"] == [29.0, 20.0]
    assert not goal_verdict(rows, band, limit, 0.97)["met"]  # 96 % < 97 %
    assert goal_verdict(rows, band, [28.0, 30.0], 0.95)["reasons"] == [
        "joint 1: input variation 29 V/s over 28"]
    assert goal_verdict(rows, band)["met"]  # no TV limit, no share asked
    rows["holdout_C_payload_2_friction_x1"] = row([1.01, 0.1])  # just outside 1 mm
    assert goal_verdict(rows, band, limit, 0.95)["reasons"] == [
        "coordinate 1: 1.01 over the band 1"]
    rows["holdout_C_payload_2_friction_x1"] = row([0.5, 0.1], saturation=1)
    assert not goal_verdict(rows, band, limit, 0.95)["met"]
    rows["holdout_C_payload_2_friction_x1"] = {"failed": "non-finite"}
    assert goal_verdict(rows, band, limit, 0.95) == {
        "met": False, "failed": ["holdout_C_payload_2_friction_x1"],
        "reasons": ["holdout_C_payload_2_friction_x1: non-finite"]}


def test_identical_gain_sets_are_no_worse_than_each_other():
    """The validation's "tuned no worse" for the same gains on both sides is every
    scenario, saturated and failed ones included."""
    from cso_codegen.studies.tune import _no_worse

    rows = {"a": {"max_error_after_settle_mm_deg": [1.0, 2.0], "share_inside_band": 0.5,
                  "saturation_count": 12},
            "b": {"failed": "non-finite"},
            "c": {"max_error_after_settle_mm_deg": [0.1, 0.2], "share_inside_band": 0.99,
                  "saturation_count": 0}}
    assert _no_worse(rows, rows) == {"a": True, "b": True, "c": True}
    worse = {**rows, "c": {**rows["c"], "saturation_count": 1}}
    assert _no_worse(rows, worse)["c"] is False
    assert _no_worse(worse, rows)["c"] is True


def test_payload_gravity_of_a_robot_derived_from_a_spec_outside_the_shipped_folder():
    """The direction is the manifest's (a Panda TOML derived from tests/data/urdf has no
    file in derive/robots, and the runtime reads no description); a shipped robot keeps
    its own."""
    from types import SimpleNamespace

    from cso_codegen.runtime.experiment.scenarios import gravity_vector
    from cso_codegen.runtime.load.loader import load_robot

    shipped = load_robot("two_link_planar", backend="serialized")
    np.testing.assert_array_equal(gravity_vector(shipped), [0.0, -9.81])
    manifest = json.loads(json.dumps(shipped.manifest))
    manifest["description"]["file"] = "not_shipped_arm.toml"
    manifest["plant"]["gravity_direction"] = [1.0, 0.0, 0.0]
    other = SimpleNamespace(name="not_shipped_arm", manifest=manifest)
    np.testing.assert_array_equal(gravity_vector(other), [9.81, 0.0])


def test_actuator_demand_against_pinocchio_and_the_trajectories_fit_it(descriptions):
    """max |τ|/reach along x_d: Pinocchio's RNEA (armature, a point mass on the tool frame)
    + D q̇ + f_c sign(q̇) on the IK path, q̇ and q̈ by central differences of it."""
    import pinocchio as pin

    from cso_codegen.runtime.experiment.preflight import check_trajectory
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from tests.pinocchio_reference import Reference

    robot, desc = load_robot("a465"), descriptions["a465"]
    experiment = plan.default_experiment(robot)
    mass = 5 * plan.default_payload(robot)  # heavy, so that its terms weigh too
    # fast, so that the velocity and acceleration terms weigh as much as gravity
    trajectory = replace(experiment.trajectory, t_final=0.4)
    t = np.linspace(0.0, trajectory.t_final, 3001)
    q = check_trajectory(robot, (t, trajectory.sample(t)[0]), 0.0,
                         q_guess=experiment.joint_guess).q
    h = t[1] - t[0]
    qd, qdd = np.gradient(q, h, axis=0), np.gradient(np.gradient(q, h, axis=0), h, axis=0)
    ref = Reference.from_description(desc).with_tool_mass(mass)
    D = np.array([j.viscous_friction for j in desc.joints])
    fc = np.array([j.coulomb_friction for j in desc.joints])
    reach = np.array([j.torque_per_volt * j.voltage_limit for j in desc.joints])
    inner = slice(30, -30, 10)  # away from the one-sided differences at the ends
    expected = max(np.max(np.abs(pin.rnea(ref.model, ref.data, a, b, c) + D * b
                                 + fc * np.sign(b)) / reach)
                   for a, b, c in zip(q[inner], qd[inner], qdd[inner]))
    got = plan.actuator_demand(robot, trajectory, q[inner], mass, t[inner])
    assert got == pytest.approx(expected, rel=1e-4)
    assert plan.actuator_demand(robot, trajectory, q[inner], 0.0, t[inner]) < got
    # a scenario's friction: f_c and D scaled, each joint's own maximum
    expected_joints = np.max([np.abs(pin.rnea(ref.model, ref.data, a, b, c) + 1.5 * D * b
                                     + 3.0 * fc * np.sign(b)) / reach
                              for a, b, c in zip(q[inner], qd[inner], qdd[inner])], axis=0)
    joints = plan.actuator_demand(robot, trajectory, q[inner], mass, t[inner],
                                  coulomb_scale=3.0, viscous_scale=1.5, per_joint=True)
    assert joints == pytest.approx(expected_joints, rel=1e-4)
    # the scenarios tune warns of: each one's share and joint, inverse to the reach
    m1 = plan.default_payload(robot)
    scenarios = plan.tuning_scenarios(experiment, plan.trajectories(robot, experiment, m1), m1)
    demands = {n: (share, joint)
               for n, share, joint in plan.scenario_demands(robot, experiment, scenarios)}
    assert set(demands) == {"payload", "friction_x0.5", "friction_x2", "payload_friction_x2"}
    assert all(share < plan.ACTUATOR_SHARE for share, _ in demands.values())
    weak = load_robot("a465")
    for j in weak.manifest["plant"]["joints"]:
        j["torque_per_volt"] = float(j["torque_per_volt"]) / 10
    weak_demands = {n: (share, joint)
                    for n, share, joint in plan.scenario_demands(weak, experiment, scenarios)}
    for name, (share, joint) in demands.items():
        assert weak_demands[name] == (pytest.approx(10 * share), joint)
    # B and C of the study fit ACTUATOR_SHARE; two_link's B in 0.6 t_f would not
    two = load_robot("two_link_planar")
    exp2, m2 = plan.default_experiment(two), plan.default_payload(two)
    paths = plan.trajectories(two, exp2, m2)
    for key in ("B", "C"):
        assert plan._checked(two, paths[key], exp2.joint_guess, m2)[1] <= plan.ACTUATOR_SHARE
    start = np.asarray(exp2.trajectory.start)
    delta = np.asarray(exp2.trajectory.goal) - start
    fast = QuinticTrajectory(tuple(start), tuple(start - 0.8 * delta), 0.3)
    assert plan._checked(two, fast, exp2.joint_guess, m2)[1] > 1.0
    # a B that fast is shrunk toward the start until it fits
    fitted = plan._fitted(two, start, -0.8 * delta, [0.3], exp2.joint_guess, m2)
    assert fitted.t_final == 0.3 and fitted.goal != fast.goal
    assert plan._checked(two, fitted, exp2.joint_guess, m2)[1] <= plan.ACTUATOR_SHARE


def _run_metrics(error, share=0.99, tv=(1.0, 2.0), saturation=0, ok=True):
    if not ok:
        return {"ok": False, "reason": "non-finite value at sample 7 (t = 0.007 s)"}
    return {"ok": True, "tracking_error": {"max_abs_after_settle": list(error), "rms": [0, 0],
                                           "share_all_inside_band": share},
            "input": {"saturation_count": saturation, "total_variation_per_second": list(tv)},
            "joints": {"inside_limits": True}}


def test_objective_terms_and_constraints():
    from cso_codegen.studies.objective import Weights, objective, scenario_terms

    band, limit, ref = np.array([1e-3, 2e-3]), np.array([4.0, 8.0]), np.array([1.0, 4.0])
    a = scenario_terms(_run_metrics([0.5e-3, 1.5e-3], share=0.98, tv=(2.0, 2.0)), band,
                       limit, ref)
    assert a == {"error": 0.75, "outside": pytest.approx(0.02), "variation": 0.5,
                 "relative_variation": 2.0, "broken": []}
    b = scenario_terms(_run_metrics([0.2e-3, 0.2e-3], share=1.0, tv=(1.0, 4.0)), band, limit)
    assert "relative_variation" not in b and b["variation"] == 0.5
    value = objective([a, b])
    assert value["feasible"]
    # the in-band share enters as mean and worst: 50 (0.01 + 0.02)
    assert value["J"] == pytest.approx(np.mean([0.75, 0.2]) + 0.75 + 50 * 0.03 + 0.5 * 0.5)
    assert value["max_outside"] == pytest.approx(0.02)
    failed = scenario_terms(_run_metrics(None, ok=False), band, limit)
    assert failed["broken"] == ["failed: non-finite value at sample 7 (t = 0.007 s)"]
    with_failure = objective([a, b, failed])
    assert not with_failure["feasible"] and with_failure["J"] > 1000
    assert with_failure["mean_error"] == pytest.approx(np.mean([0.75, 0.2]))  # not averaged in
    saturated = scenario_terms(_run_metrics([0.1e-3, 0.1e-3], saturation=3), band, limit)
    assert not objective([saturated])["feasible"]
    # the smoothness limit: 3 u_max per second on every joint of every scenario
    rough = scenario_terms(_run_metrics([0.1e-3, 0.1e-3], tv=(1.0, 9.0)), band, limit)
    assert rough["broken"] == ["input variation 9 V/s on joint 2 over 8 V/s"]
    assert not objective([b, rough])["feasible"]
    # held to a share of the limit: variation stays a share of the limit itself
    held = scenario_terms(_run_metrics([0.1e-3, 0.1e-3], tv=(1.0, 7.6)), band, limit,
                          hold=0.9)
    assert held["variation"] == pytest.approx(0.95)
    assert held["broken"] == ["input variation 7.6 V/s on joint 2 over 7.2 V/s"]
    assert not objective([b, held], Weights(tv_hold=0.9))["feasible"]
    # the optional relative cap is on the nominal scenario only
    assert not objective([a, b], Weights(tv_cap=1.5))["feasible"]  # nominal: 2 > cap
    assert objective([b, a], Weights(tv_cap=1.5))["feasible"]
    assert objective([a, failed])["J"] < objective([failed, failed])["J"]
    # infeasible sets: fewer broken constraints first, then less variation over the
    # limit, then less error, whatever the error
    bad = scenario_terms(_run_metrics([40e-3, 40e-3], saturation=1), band, limit)
    one = objective([a, b, bad])  # one broken scenario with a huge error
    two = objective([a, bad, saturated])  # two broken scenarios
    assert one["J"] < two["J"]
    assert one["J"] == pytest.approx(1000 + 10 + 4 * (one["mean_error"] + one["max_error"])
                                     / (1 + one["mean_error"] + one["max_error"]))
    little = objective([a, b], Weights(tv_cap=1.9))  # nominal v = 2: 5 % over the cap
    much = objective([a, b], Weights(tv_cap=1.0))  # 100 % over
    assert little["J"] == pytest.approx(1000 + 10 + 5 * (2 / 1.9 - 1)
                                        + 4 * 1.225 / 2.225)
    assert little["J"] < much["J"] < two["J"]
    over = objective([b, rough])  # 9/8 of the limit: 12.5 % over
    assert over["J"] == pytest.approx(1000 + 10 + 5 * 0.125
                                      + 4 * (over["mean_error"] + over["max_error"])
                                      / (1 + over["mean_error"] + over["max_error"]))


def test_model_based_first_guess_against_pinocchio(descriptions):
    """K_p,i = κ s_i H_ii(q_c) / torque_per_volt_i (runtime/experiment/first_guess.py, s the
    joint scaling), H from Pinocchio's CRBA."""
    from cso_codegen.runtime.experiment.default_experiment import starting_gains
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from tests.pinocchio_reference import Reference

    robot = load_robot("rrp_arm")
    experiment = plan.default_experiment(robot)
    gains, source = plan.seed_gains(robot, experiment)
    assert source.startswith("model-based")
    q_c = np.asarray(experiment.joint_guess)
    H = Reference.from_description(descriptions["rrp_arm"], from_urdf=False).inertia(q_c)
    tpv = np.array([j.torque_per_volt for j in descriptions["rrp_arm"].joints])
    guess = starting_gains(robot, q_c, experiment.trajectory, experiment.duration)
    np.testing.assert_allclose(gains.Kp, guess.kappa * np.asarray(guess.scaling) * np.diag(H)
                               / tpv, rtol=5e-4)  # 4 digits
    # the default pose is inside the middle 60 % of every joint range
    lower, upper = (np.array([j[k] for j in robot.manifest["plant"]["joints"]])
                    for k in ("lower", "upper"))
    assert np.all(q_c >= lower + 0.2 * (upper - lower) - 1e-12)
    assert np.all(q_c <= upper - 0.2 * (upper - lower) + 1e-12)


@pytest.fixture(scope="module")
def short_experiment(tmp_path_factory):
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS
    from cso_codegen.studies.tune import experiment_toml

    folder = tmp_path_factory.mktemp("short")
    experiment = replace(paper_experiment(), duration=1.0, settle_time=0.3)
    path = folder / "short.toml"
    path.write_text(experiment_toml(experiment, str(PAPER_GAINS)))
    return path


def test_tune_writes_gains_simulate_reads_and_resume_extends(short_experiment, tmp_path,
                                                             capsys):
    from cso_codegen.runtime.experiment.definition import load_experiment
    from cso_codegen.runtime.experiment.gains import load_gains
    from cso_codegen.runtime.show.simulate import main as simulate
    from cso_codegen.studies.tune import main as tune

    out = tmp_path / "tune"
    argv = ["--robot", "a465_planar", "--experiment", str(short_experiment), "--popsize", "5",
            "--out", str(out), "--no-progress", "--threads", "2"]
    assert tune(argv + ["--budget", "6"]) == 0
    first = json.loads((out / "evaluations.json").read_text())
    assert len(first["evaluations"]) == 6
    # the one line to simulate the tuned gains, with the result of the run it scored
    printed = capsys.readouterr().out
    assert (f"simulate the tuned gains: python -m cso_codegen simulate --experiment "
            f"{short_experiment} --gains {out / 'gains.toml'}  (") in printed
    # a gain file per point of the accuracy-smoothness front, the most accurate first
    front = first["pareto"]
    assert [p["index"] for p in front] == sorted(first["pareto_indices"], key=lambda i: first[
        "evaluations"][i]["mean_error"])
    for point in front:
        assert load_gains(out / point["gains_file"]).vector(3, find_artifacts(
            "a465_planar").manifest["controller"]["gain_layout"]).tolist() == first[
            "evaluations"][point["index"]]["gain_vector"]
    for name in ("gains.toml", "convergence.png", "pareto.png", "tuned_vs_start.png",
                 "experiment_holdout.toml", "state.json"):
        assert (out / name).is_file(), name
    gains = load_gains(out / "gains.toml")
    best = first["evaluations"][first["best_index"]]
    layout = find_artifacts("a465_planar").manifest["controller"]["gain_layout"]
    assert gains.vector(3, layout).tolist() == best["gain_vector"]  # the very gains scored
    assert first["evaluations"][0]["scenarios"]["nominal"]["metrics"]["ok"]
    assert load_experiment(out / "experiment_holdout.toml").trajectory != \
        load_experiment(short_experiment).trajectory
    assert simulate(["--experiment", str(short_experiment), "--gains", str(out / "gains.toml"),
                     "--out", str(tmp_path / "sim"), "--engine", "compiled",
                     "--skip-preflight"]) == 0
    assert tune(argv + ["--budget", "11", "--resume"]) == 0
    second = json.loads((out / "evaluations.json").read_text())
    assert len(second["evaluations"]) == 11
    assert second["evaluations"][:6] == first["evaluations"]
    assert tune(argv + ["--budget", "16", "--resume", "--tv-cap", "3"]) == 2


def test_hold_lengthens_the_tuning_runs_not_the_validation(short_experiment, tmp_path):
    """--hold S: the tuning runs last S s longer (their metrics differ: more samples, the
    share inside the band changes); the validation and the goal run the experiment as it
    is (the same numbers as without --hold)."""
    from cso_codegen.studies.tune import main as tune

    docs = []
    for hold in ("0", "0.4"):
        out = tmp_path / hold
        assert tune(["--robot", "a465_planar", "--experiment", str(short_experiment),
                     "--budget", "1", "--hold", hold, "--out", str(out), "--no-progress",
                     "--threads", "2"]) == 0
        docs.append(json.loads((out / "evaluations.json").read_text()))
    plain, held = (d["evaluations"][0]["scenarios"]["nominal"]["metrics"] for d in docs)
    assert (plain["tracking_error"]["share_all_inside_band"]
            != held["tracking_error"]["share_all_inside_band"])
    assert docs[0]["validation"] == docs[1]["validation"]
    assert ("tune --robot a465_planar --budget 1 --hold 0.4`"
            in (tmp_path / "0.4/gains.toml").read_text())


@pytest.mark.parametrize("argv, needle", [
    (["--budget", "0"], "--budget"),
    (["--sigma", "-1"], "--sigma"),
    (["--hold", "-1"], "--hold"),
    (["--popsize", "1"], "--popsize"),
    (["--tv-cap", "0"], "--tv-cap"),
    (["--seed", "-1"], "--seed: must be an integer in [0, 2^32), got -1"),
    (["--hold", "1e9"], "--hold: must be a number of seconds in [0, 60], got 1000000000.0"),
    (["--payload", "-2"], "payload"),
    (["--robot", "no_such_robot"], "no_such_robot"),
    (["--validate", "/no/such/gains.toml"], "/no/such/gains.toml: cannot read"),
])
def test_tune_bad_input_exits_2(argv, needle, capsys):
    from cso_codegen.studies.tune import main as tune

    full = ["--robot", "a465_planar", "--no-progress"] + argv
    assert tune(full) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.parametrize("argv, needle", [
    (["--grid", "Kq=1:2:3"], "unknown parameter 'Kq'"),
    (["--grid", "Kp=5:2:3"], "--grid Kp: range 5:2 is empty"),
    (["--grid", "payload=-1:1:3"], "payload: must be a finite number >= 0"),
    (["--grid", "Kp[7]=1:2:2"], "Kp[7]"),
    (["--sample", "coulomb_scale=0:2:log", "--samples", "3"], "coulomb_scale: a log range"),
    (["--sample", "payload=0:1", "--samples", "0"], "--samples: a budget of at least 1"),
    (["--robustness", "0"], "--robustness"),
    (["--grid", "Kp=1:2:2", "--scheduler", "tcp://127.0.0.1:9"], "tcp://127.0.0.1:9"),
])
def test_sweep_bad_input_exits_2(argv, needle, capsys, tmp_path):
    from cso_codegen.studies.sweep import main as sweep

    assert sweep(["--robot", "a465_planar", "--out", str(tmp_path)] + argv) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "runs.csv").exists()



def test_an_out_that_is_a_file_is_exit_2_before_any_run(tmp_path, capsys):
    from cso_codegen.studies.sweep import main as sweep
    from cso_codegen.studies.tune import main as tune

    plain = tmp_path / "a_file"
    plain.write_text("not a folder\n")
    for main, argv in ((tune, ["--budget", "2", "--popsize", "2", "--no-progress"]),
                       (sweep, ["--grid", "Kp=4:24:2"])):
        assert main(["--robot", "a465_planar", "--out", str(plain)] + argv) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --out {plain}: ") and "runs" not in err, err
    assert plain.read_text() == "not a folder\n"

def test_sweep_grid_writes_a_row_per_run(short_experiment, tmp_path):
    import csv

    from cso_codegen.studies.sweep import main as sweep

    out = tmp_path / "sweep"
    assert sweep(["--robot", "a465_planar", "--experiment", str(short_experiment),
                  "--grid", "Kp=6:14:3", "--grid", "friction_scale=0.5,2", "--out",
                  str(out), "--threads", "2"]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [(float(r["Kp"]), float(r["friction_scale"])) for r in rows] == [
        (6.0, 0.5), (6.0, 2.0), (10.0, 0.5), (10.0, 2.0), (14.0, 0.5), (14.0, 2.0)]
    assert all(r["ok"] == "True" for r in rows)
    errors = [float(r["error_after_settle"]) for r in rows]
    assert len(set(errors)) == 6  # every point is a different run
    assert (out / "heatmap_error_after_settle.png").is_file()
    report = json.loads((out / "report.json").read_text())
    assert report["distribution"]["runs"] == 6 and report["distribution"]["failed"] == 0


def test_dask_equals_local_bit_for_bit_and_a_killed_worker_loses_no_run(short_experiment,
                                                                         tmp_path):
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import paper_gains
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.studies.engine import DaskEngine, LocalEngine, RunSpec, Study

    experiment = replace(paper_experiment(), duration=2.0)
    study = Study("a465_planar", experiment)
    base = paper_gains().vector(3, find_artifacts("a465_planar").manifest["controller"]
                                ["gain_layout"])
    specs = []
    for i in range(16):
        vector = base.copy()
        vector[:3] *= 0.6 + 0.05 * i
        specs.append(RunSpec(100 + i, tuple(vector),
                             Scenario(f"s{i}", payload=0.03 * i, coulomb_scale=0.5 + 0.05 * i)))
    vector = base.copy()
    vector[15] = 1e300  # one run that goes non-finite
    specs.append(RunSpec(999, tuple(vector), Scenario("diverges")))
    local = LocalEngine(threads=2).evaluate(study, specs)
    assert not local[999]["ok"] and "non-finite" in local[999]["reason"]
    engine = DaskEngine(None, workers=2, chunk=1)
    try:
        assert engine.evaluate(study, specs) == local
        killed = []

        def kill_one_worker(eng, done):
            if not killed:
                victim = sorted(eng.client.scheduler_info()["workers"])[0]
                pid = eng.client.run(os.getpid, workers=[victim])[victim]
                os.kill(pid, signal.SIGKILL)  # the worker process this test started
                killed.append((victim, done))

        again = engine.evaluate(study, specs, on_chunk=kill_one_worker)
        assert killed and killed[0][1] < len(specs)
        assert sorted(again) == sorted(s.id for s in specs)
        assert again == local
        # the sweep command on that cluster (--scheduler) writes the local table
        from cso_codegen.studies.sweep import main as sweep

        argv = ["--robot", "a465_planar", "--experiment", str(short_experiment),
                "--grid", "Kp=6:10:3", "--grid", "payload=0,0.5"]
        assert sweep(argv + ["--out", str(tmp_path / "local")]) == 0
        assert sweep(argv + ["--out", str(tmp_path / "dask"), "--scheduler",
                             engine.address]) == 0
        assert ((tmp_path / "dask" / "runs.csv").read_text()
                == (tmp_path / "local" / "runs.csv").read_text())
    finally:
        engine.close()


def test_shipped_tuned_gains_beat_the_papers_on_its_experiment():
    """The README row: data/a465_planar_tuned_gains.toml on the paper's 16 s experiment."""
    from cso_codegen.runtime.experiment.gains import DATA, load_gains
    from cso_codegen.runtime.loop.closed_loop import run_closed_loop

    paper = run_closed_loop().metrics
    tuned = run_closed_loop(gains=load_gains(DATA / "a465_planar_tuned_gains.toml")).metrics
    late = np.asarray(tuned["tracking_error"]["max_abs_after_settle"]) * [1e3, 1e3, 180 / np.pi]
    assert np.all(late <= [0.20, 0.40, 0.12])
    assert tuned["tracking_error"]["share_all_inside_band"] >= 0.985
    assert tuned["input"]["saturation_count"] == 0
    # smooth by the goal's measure: at most 3 u_max (30 V/s) per second on every joint
    assert np.all(np.asarray(tuned["input"]["total_variation_per_second"]) <= 30.0)
    assert np.all(np.asarray(tuned["tracking_error"]["max_abs_after_settle"])
                  < np.asarray(paper["tracking_error"]["max_abs_after_settle"]))


#: published arms whose tuned gains ship too: the description each is derived from
PUBLISHED_SPECS = {"ur5": "ur5_robot.urdf", "panda_augmented": "panda_augmented.toml"}
TUNED = sorted(p.name.removesuffix("_tuned_gains.toml")
               for p in (Path(__file__).parents[1] / "cso_codegen/runtime/experiment/data")
               .glob("*_tuned_gains.toml"))


@pytest.fixture(scope="module")
def published_generated(tmp_path_factory):
    from cso_codegen.codegen.emit import write_tree
    from derive.__main__ import _Clock, generate

    specs = [Path(__file__).parent / "data/urdf" / PUBLISHED_SPECS[name]
             for name in TUNED if name in PUBLISHED_SPECS]
    out = tmp_path_factory.mktemp("published")
    if specs:
        write_tree(out, generate(specs, _Clock(quiet=True)))
    return out


@pytest.mark.parametrize("name", TUNED)
def test_shipped_tuned_gains_meet_the_goal_on_the_held_out_trajectory(
        name, published_generated, tmp_path, monkeypatch):
    """The README table: data/<robot>_tuned_gains.toml on the held-out trajectory C with
    payload 0…30 % of the link masses × friction ×0.7…×1.3: every coordinate within
    1 mm / 0.5° after settling, no saturation, at least 95 % in band (98.5 % on the
    paper's arm), every input's variation at most 30 V/s, and longer inside the band
    than the first guess."""
    from cso_codegen.runtime.experiment.default_experiment import (
        FINGERPRINT_LINE,
        plant_fingerprint,
    )
    from cso_codegen.runtime.experiment.gains import DATA
    from cso_codegen.runtime.load.artifacts import find_artifacts
    from cso_codegen.studies.tune import main as tune

    if name in PUBLISHED_SPECS:
        monkeypatch.setenv("CSO_GENERATED_DIR", str(published_generated))
    # tuned on the plant the robot has now (else simulate --robot would pass it over)
    fingerprint = plant_fingerprint(find_artifacts(name).manifest)
    assert (f"{FINGERPRINT_LINE} {fingerprint}"
            in (DATA / f"{name}_tuned_gains.toml").read_text())
    assert tune(["--robot", name, "--validate", str(DATA / f"{name}_tuned_gains.toml"),
                 "--out", str(tmp_path), "--threads", "2", "--no-progress"]) == 0
    goal = json.loads((tmp_path / "validation.json").read_text())["validation"]["goal"]
    assert goal["tuned"]["met"], goal["tuned"]
    assert goal["tuned"]["saturation_count"] == 0 and goal["tuned"]["plants"] == 9
    if "least_share_inside_band" in goal["start"]:
        assert (goal["tuned"]["least_share_inside_band"]
                > goal["start"]["least_share_inside_band"])



def test_tune_refuses_an_out_holding_a_run_unless_resume_or_force(short_experiment, tmp_path,
                                                                  capsys):
    """Issue 26, point 3: a second `tune` into the same --out replaced a 201-evaluation run
    with a 9-evaluation one, and a user's gains.toml. Now: refused (exit 2, nothing
    touched) unless --resume extends the run or --force replaces it."""
    from cso_codegen.studies.tune import main as tune

    out = tmp_path / "tune"
    out.mkdir()
    mine = out / "gains.toml"
    mine.write_text("# the user's own gains\n")
    argv = ["--robot", "a465_planar", "--experiment", str(short_experiment), "--popsize", "4",
            "--out", str(out), "--no-progress", "--threads", "2", "--budget", "4"]
    assert tune(argv) == 2
    err = capsys.readouterr().err
    assert f"error: --out {out}: holds the results of a run (gains.toml)" in err
    assert mine.read_text() == "# the user's own gains\n" and len(list(out.iterdir())) == 1
    assert tune(argv + ["--force"]) == 0
    first = (out / "evaluations.json").read_text()
    assert tune(argv) == 2  # the run now there is kept too
    assert (out / "evaluations.json").read_text() == first
    assert tune(argv[:-1] + ["8", "--resume"]) == 0
    # 1 + 4 + 4: the last generation runs whole (--help says so)
    assert len(json.loads((out / "evaluations.json").read_text())["evaluations"]) == 9
    assert not [p.name for p in out.iterdir() if ".tmp-" in p.name]  # atomic writes


def _evaluation(index, J, feasible, shares, late=None):
    """An evaluation record as tune keeps it: per scenario, the batch metrics."""
    late = late or {}
    return {"index": index, "J": J, "feasible": feasible, "scenarios": {
        name: {"terms": {}, "metrics": {"ok": True, "tracking_error": {
            "share_all_inside_band": share,
            "max_abs_after_settle": late.get(name, [2e-4, 3e-4, 1e-3])}}}
        for name, share in shares.items()}}


def test_the_budget_extends_while_the_best_set_misses_the_goal_on_the_tuning_plants():
    """`tuning_goal_unmet`: the best feasible set by J (never a better infeasible one), on
    nominal, trajectory B and payload only (the plants inside the held-out range): its
    error after settling inside the band and its in-band share at the goal's."""
    from cso_codegen.studies.tune import tuning_goal_unmet

    band = np.array([1e-3, 1e-3, math.radians(0.5)])
    good = {"nominal": 0.99, "trajectory_B": 0.97, "payload": 0.96, "friction_x2": 0.5}
    assert tuning_goal_unmet([], 0.95, band) == ["no feasible gain set yet"]
    assert tuning_goal_unmet([_evaluation(0, 1.0, False, good)], 0.95, band) \
        == ["no feasible gain set yet"]
    # with none feasible, the reason names what the best-ranked set breaks, per scenario
    worse, best = _evaluation(0, 1020.0, False, good), _evaluation(1, 1010.0, False, good)
    worse["scenarios"]["nominal"]["terms"]["broken"] = ["left the joint limits"]
    best["scenarios"]["payload"]["terms"]["broken"] = ["saturated in 3 joint samples"]
    assert tuning_goal_unmet([worse, best], 0.95, band) == [
        "no feasible gain set yet (the best set breaks payload: saturated in 3 joint samples)"]
    assert tuning_goal_unmet([_evaluation(0, 1.0, True, good)], 0.95, band) == []
    # friction ×2 is outside the held-out range: its 50 % does not count; 98.5 % does
    assert tuning_goal_unmet([_evaluation(0, 1.0, True, good)], 0.985, band) == [
        "trajectory_B: 97.0 % in band, under 98.5 %", "payload: 96.0 % in band, under 98.5 %"]
    sagging = dict(good, payload=0.867)
    history = [_evaluation(0, 2.0, True, good), _evaluation(1, 1.0, True, sagging),
               _evaluation(2, 0.5, False, good)]
    assert tuning_goal_unmet(history, 0.95, band) == ["payload: 86.7 % in band, under 95.0 %"]
    out = _evaluation(0, 1.0, True, good, late={"nominal": [2e-4, 1.2e-3, 1e-3]})
    assert tuning_goal_unmet([out], 0.95, band) == ["nominal: coordinate 2 out of the band"]


def test_the_search_stops_early_only_with_a_margin_over_the_goal():
    """The extension asks the tuning plants for more than the goal: a fifth of the
    out-of-band allowance is kept for the held-out trajectory, so a set at 95.5 % on the
    payload plant does not stop the search (the Panda's held-out share was 0.3 points
    under its tuning share)."""
    from cso_codegen.studies.tune import early_stop_share, goal_share, tuning_goal_unmet

    assert goal_share("panda_augmented") == 0.95 and goal_share("a465_planar") == 0.985
    assert early_stop_share("panda_augmented") == pytest.approx(0.96)
    assert early_stop_share("a465_planar") == pytest.approx(0.988)
    band = np.array([1e-3, 1e-3, math.radians(0.5)])
    close = {"nominal": 0.99, "trajectory_B": 0.97, "payload": 0.955}
    best = [_evaluation(0, 1.0, True, close)]
    assert tuning_goal_unmet(best, goal_share("ur5"), band) == []
    assert tuning_goal_unmet(best, early_stop_share("ur5"), band) == [
        "payload: 95.5 % in band, under 96.0 %"]


def test_the_search_is_separable_cma_es():
    """CMA-ES runs with a diagonal covariance (cma's CMA_diagonal): it samples without
    correlations and adapts one step per log-gain, shortest where the objective is
    steepest (weights 1, 10, 100 on three of six log-gains)."""
    import argparse

    import cma

    from cso_codegen.studies.tune import _cma_options

    options = _cma_options(argparse.Namespace(seed=3, popsize=None), 0, (-3.0, 3.0))
    assert options["CMA_diagonal"] is True
    es = cma.CMAEvolutionStrategy(np.zeros(6), 0.4, options)
    weights = np.array([1.0, 10.0, 100.0, 1.0, 1.0, 1.0])
    for _ in range(30):
        thetas = es.ask()
        es.tell(thetas, [float(np.sum(weights * (np.asarray(t) - 0.3) ** 2)) for t in thetas])
    assert type(es.sm).__name__ != "GaussFullSampler" and np.ndim(es.C) == 0
    steps = np.asarray(es.stds)
    assert steps[2] < steps[1] < min(steps[[0, 3, 4, 5]])


@pytest.fixture(scope="module")
def short_six_axis(tmp_path_factory):
    """The six-axis A465's default experiment, 0.5 s long, with its first guess as a file."""
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from cso_codegen.studies.tune import experiment_toml, gains_toml

    robot = load_robot("a465", backend="compiled")
    experiment = replace(plan.study_experiment(robot, None), duration=0.5, settle_time=0.2)
    seed, _ = plan.seed_gains(robot, experiment)
    folder = tmp_path_factory.mktemp("six")
    (folder / "seed.toml").write_text(gains_toml(seed, "first guess"))
    path = folder / "short.toml"
    path.write_text(experiment_toml(experiment, "seed.toml"))
    return path


def test_grouped_stage_then_every_gain_and_resume_replays_both(short_six_axis, tmp_path,
                                                               monkeypatch):
    """An arm of four joints or more is first tuned with one log-gain per gain name (θ equal
    within a name), then over every log-gain from the best set so far. A run stopped in
    the full search and resumed (cma rebuilt from the records: the grouped stage, its end,
    the full search) makes the very evaluations of the run that never stopped."""
    from cso_codegen.studies import tune as tune_module

    monkeypatch.setattr(tune_module, "GROUPED_PER_GROUP", 2)  # the stage ends at 15 sets
    argv = ["--robot", "a465", "--experiment", str(short_six_axis), "--popsize", "4",
            "--no-progress", "--threads", "2"]
    assert tune_module.main(argv + ["--budget", "25", "--out", str(tmp_path / "a")]) == 0
    whole = json.loads((tmp_path / "a" / "evaluations.json").read_text())
    for budget, extra in (("21", []), ("25", ["--resume"])):
        assert tune_module.main(argv + ["--budget", budget, "--out", str(tmp_path / "b"),
                                        *extra]) == 0
    pieces = json.loads((tmp_path / "b" / "evaluations.json").read_text())
    assert [(e["theta"], e["J"]) for e in pieces["evaluations"]] == [
        (e["theta"], e["J"]) for e in whole["evaluations"]]
    stages = [g.get("stage") for g in whole["generations"]]
    assert stages == ["grouped"] * 4 + [None] * 2  # 5, 9, 13, 17 | 21, 25
    layout = find_artifacts("a465").manifest["controller"]["gain_layout"]
    names = [e for e in layout if e["name"] != "sign_eps"]
    for k, e in enumerate(whole["evaluations"][1:], start=1):
        theta = np.asarray(e["theta"])
        runs, start = [], 0
        for entry in names:
            runs.append(theta[start:start + entry["size"]])
            start += entry["size"]
        constant = all(np.all(r == r[0]) for r in runs)
        assert constant == (k < 17), k  # grouped: one value per name; then free


@pytest.mark.parametrize("tune_eps", [False, True])
def test_grouped_space_one_log_gain_per_name(tune_eps):
    """The grouped stage's space: φ has one entry per gain name (ε last when tuned), θ =
    expand(φ) gives every entry of a name its φ, and φ reads back from θ; its box is the
    full one's per name. Only arms of four joints or more have the stage."""
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from cso_codegen.studies.tune import BOUND, EPS_BOUND, Space

    robot = load_robot("a465", backend="compiled")
    seed, _ = plan.seed_gains(robot, plan.study_experiment(robot, None))
    space = Space(robot, seed, tune_eps)
    assert space.grouped and space.grouped_dim == 7 + tune_eps
    phi = np.arange(1.0, space.grouped_dim + 1)
    theta = space.expand(phi)
    assert theta.size == space.dim == 5 * 6 + 2 + tune_eps
    assert theta.tolist() == [1.0] * 6 + [2.0] * 6 + [3.0] * 6 + [4.0] * 6 + [5.0] * 6 + [
        6.0, 7.0] + [8.0] * tune_eps
    assert space.phi(theta).tolist() == phi.tolist()
    lower, upper = space.grouped_bounds()
    assert upper == [BOUND] * 7 + [EPS_BOUND] * tune_eps and lower == [-u for u in upper]
    small = load_robot("a465_planar", backend="compiled")
    small_seed, _ = plan.seed_gains(small, plan.study_experiment(small, None))
    assert not Space(small, small_seed, False).grouped


def test_the_payload_is_tuned_on_both_trajectories_and_stops_the_search_on_both():
    """The goal's hardest plants carry the payload on a path never tuned on: the tuner
    carries it on A and on B (the Kinova arm, with the payload on A alone: 0.29 mm there,
    1.10 mm on the held-out C), and the early stop asks the goal of both."""
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.studies import plan
    from cso_codegen.studies.tune import tuning_goal_unmet

    robot = load_robot("a465_planar")
    experiment = plan.study_experiment(robot, None)
    mass = plan.default_payload(robot)
    paths = plan.trajectories(robot, experiment, mass)
    scenarios = {s.name: s for s in plan.tuning_scenarios(experiment, paths, mass)}
    assert scenarios["payload"].payload == scenarios["payload_B"].payload == mass
    assert scenarios["payload"].trajectory is None
    assert scenarios["payload_B"].trajectory == paths["B"]
    band = np.array([1e-3, 1e-3, math.radians(0.5)])
    only_b_sags = {"nominal": 0.99, "trajectory_B": 0.99, "payload": 0.99, "payload_B": 0.93}
    assert tuning_goal_unmet([_evaluation(0, 1.0, True, only_b_sags)], 0.96, band) == [
        "payload_B: 93.0 % in band, under 96.0 %"]
