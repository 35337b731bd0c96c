"""What a study runs: the experiment, its trajectories, the scenarios and the first guess.

**Experiment.** An experiment file if one is given. The paper's robot uses the shipped
paper experiment. Any other robot gets `default_experiment`: a well-conditioned pose
inside the middle half of every joint range where gravity takes at most 30 % of any
joint's torque at full voltage (the best conditioned of 256 seeded draws), and a quintic
x_d(t) to f(q_c + δ), with δ_j = 12 % of joint j's range (at most 0.35). The arm starts
2 mm / 0.5° off x_d(0), as in the paper. Duration 8 s, t_f = 6 s, 1 kHz.

**Trajectories.** From the experiment's x_d (start s, displacement Δ, duration t_f):
A = the experiment's own; B = s → s − 0.8 Δ in 0.6 t_f; C = s → s + Δ ∘ (0.7, −0.5, 0.6,
−0.5, …) in 0.8 t_f. A and B are tuned on. C is held out for validation. Each passes the
singularity pre-flight (Remark 1) or is shrunk toward s until it does.

**Scenarios** (`tuning_scenarios`): A and B nominal; A with the payload; A with
friction (Coulomb and viscous) ×0.5 and ×2; payload with friction ×2; encoder
resolution ×2; sample period ×2. The payload defaults to 30 % of the link masses that
the model carries as parameters (θ entries m_i). On the paper's arm that is 1.03 kg.

**First guess** (`seed_gains`). It is the experiment's gain file when it fits the robot
(the paper's gains on the paper's arm). Otherwise it is built from the model: the only
place a model enters a study, never the controller. K_p,i = ω H_ii(q_c) / tpv_i, where
H_ii is the inertia joint i sees at q_c, tpv_i its torque per volt, and ω = 100 rad/s
(the paper's gains give 80 rad/s on the shoulder of its arm). u = K_p J⁻¹ s_o is then a
velocity loop of bandwidth about ω on each joint. The task-space gains start at the
paper's values: Λ_x = Λ_z = 25, K_β = 10, K_γ = 0.08, k_d = 30, k = 0.01.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..runtime.experiment import (
    Experiment,
    ExperimentError,
    load_experiment,
    paper_experiment,
    task_angle_mask,
)
from ..runtime.gains import PAPER_GAINS, Gains, GainsError, load_gains
from ..runtime.scenarios import Scenario
from ..runtime.trajectory import QuinticTrajectory

PAPER_ROBOT = "a465_planar"
SEED_BANDWIDTH = 100.0  # rad/s, the first guess's joint velocity-loop bandwidth
PAYLOAD_SHARE = 0.3
GRAVITY_SHARE = 0.3  # of a joint's torque at full voltage, at the default pose
TRAJECTORY_B = (-0.8, 0.6)  # displacement factor, duration factor
TRAJECTORY_C_PATTERN = (0.7, -0.5, 0.6, -0.5)
TRAJECTORY_C_DURATION = 0.8


def _column(robot, key: str) -> np.ndarray:
    return np.array([float(j[key]) for j in robot.manifest["plant"]["joints"]])


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _passes_preflight(robot, trajectory: QuinticTrajectory, guess, threshold=0.05) -> bool:
    from ..runtime.preflight import check_trajectory

    t = np.linspace(0.0, trajectory.t_final, 61)
    return check_trajectory(robot, (t, trajectory.sample(t)[0]), threshold,
                            q_guess=guess).ok


def _shrunk(robot, start, delta, t_final, guess) -> QuinticTrajectory:
    """s → s + c Δ, with the largest c in 1, 0.7, 0.49, … that passes the pre-flight."""
    for step in range(8):
        c = 0.7**step
        trajectory = QuinticTrajectory(tuple(start), tuple(np.asarray(start) + c * delta),
                                       t_final)
        if _passes_preflight(robot, trajectory, guess):
            return trajectory
    raise ExperimentError(f"{robot.name}: no trajectory from {np.round(start, 4).tolist()} "
                          f"passes the singularity pre-flight")


def default_experiment(robot, gains_file: Path | None = None) -> Experiment:
    """An experiment for a robot without one (module docstring)."""
    lower, upper = _column(robot, "lower"), _column(robot, "upper")
    span = upper - lower
    rng = np.random.default_rng(0)
    candidates = lower + span * rng.uniform(0.25, 0.75, (256, robot.dof))
    conditioning = robot.conditioning.batch(candidates)[:, 0]
    capacity = _column(robot, "torque_per_volt") * _column(robot, "voltage_limit")
    load = np.max(np.abs(robot.gravity.batch(candidates)) / capacity, axis=1)
    # Where gravity takes at most GRAVITY_SHARE of any joint's torque; else the least loaded.
    score = np.where(load <= GRAVITY_SHARE, conditioning, -load)
    q_c = candidates[int(np.argmax(score))]
    mask = task_angle_mask(robot.manifest)
    start = robot.fk(q_c)
    signs = np.array([1.0 if i % 2 == 0 else -1.0 for i in range(robot.dof)])
    goal = robot.fk(q_c + signs * np.minimum(0.12 * span, 0.35))
    delta = np.where(mask, _wrap(goal - start), goal - start)
    trajectory = _shrunk(robot, start, delta, 6.0, q_c)
    offset = np.where(mask, -math.radians(0.5), 2e-3 * signs)
    return Experiment(robot=robot.name, gains_file=gains_file or PAPER_GAINS, duration=8.0,
                      sample_period=1e-3, observer_start="desired",
                      initial_pose=tuple(start + offset), joint_guess=tuple(q_c),
                      trajectory=trajectory, source=f"<default experiment of {robot.name}>")


def study_experiment(robot, experiment_file: Path | None) -> Experiment:
    if experiment_file is not None:
        return load_experiment(experiment_file, robot=robot.name)
    if robot.name == PAPER_ROBOT:
        return paper_experiment()
    return default_experiment(robot)


def trajectories(robot, experiment: Experiment) -> dict[str, QuinticTrajectory]:
    """A (the experiment's), B (tuned on too) and C (held out); module docstring."""
    base = experiment.trajectory
    start = np.asarray(base.start)
    delta = np.asarray(base.goal) - start
    pattern = np.resize(np.array(TRAJECTORY_C_PATTERN), robot.dof)
    guess = experiment.joint_guess
    return {
        "A": base,
        "B": _shrunk(robot, start, TRAJECTORY_B[0] * delta, TRAJECTORY_B[1] * base.t_final,
                     guess),
        "C": _shrunk(robot, start, pattern * delta, TRAJECTORY_C_DURATION * base.t_final,
                     guess),
    }


def default_payload(robot) -> float:
    """30 % of the link masses the model carries as parameters (θ entries m_i) [kg]."""
    masses = [float(p["value"]) for p in robot.manifest["parameters"]["theta"]
              if p["symbol"][:1] == "m" and p["symbol"][1:].isdigit()]
    return PAYLOAD_SHARE * sum(masses)


def tuning_scenarios(experiment: Experiment, paths: dict[str, QuinticTrajectory],
                     payload: float) -> list[Scenario]:
    T = experiment.sample_period
    return [
        Scenario("nominal"),
        Scenario("trajectory_B", trajectory=paths["B"]),
        Scenario("payload", payload=payload),
        Scenario("friction_x0.5", coulomb_scale=0.5, viscous_scale=0.5),
        Scenario("friction_x2", coulomb_scale=2.0, viscous_scale=2.0),
        Scenario("payload_friction_x2", payload=payload, coulomb_scale=2.0, viscous_scale=2.0),
        Scenario("encoder_x2", resolution_scale=2.0),
        Scenario("sample_period_x2", sample_period=2 * T),
    ]


def robustness_grid(payload: float, frictions=(0.5, 1.0, 2.0), payloads=None,
                    trajectory: QuinticTrajectory | None = None, prefix: str = ""
                    ) -> list[Scenario]:
    """Payload × friction (Coulomb and viscous together) grid, e.g. for validation."""
    payloads = payloads if payloads is not None else (0.0, payload / 2, payload)
    return [Scenario(f"{prefix}payload_{m:g}_friction_x{f:g}", payload=m, coulomb_scale=f,
                     viscous_scale=f, trajectory=trajectory)
            for m in payloads for f in frictions]


def seed_gains(robot, experiment: Experiment) -> tuple[Gains, str]:
    """The first guess and where it came from (module docstring)."""
    if not experiment.source.startswith("<default"):
        try:
            gains = load_gains(experiment.gains_file)
            gains.vector(robot.dof, robot.manifest["controller"]["gain_layout"])
            return gains, f"the experiment's gain file {experiment.gains_file.name}"
        except GainsError:
            pass
    q_c = np.asarray(experiment.joint_guess)
    H = np.diag(robot.inertia(q_c))
    Kp = SEED_BANDWIDTH * H / _column(robot, "torque_per_volt")
    n = robot.dof
    gains = Gains(Kp=tuple(Kp), Lambda_x=(25.0,) * n, Lambda_z=(25.0,) * n,
                  K_beta=(10.0,) * n, K_gamma=(0.08,) * n, k_d=30.0, k=0.01,
                  source="<model-based first guess>")
    return gains, (f"model-based: K_p,i = {SEED_BANDWIDTH:g} rad/s * H_ii(q_c) / "
                   f"torque_per_volt_i at q_c = {np.round(q_c, 4).tolist()}")


def with_trajectory(experiment: Experiment, trajectory: QuinticTrajectory) -> Experiment:
    """The experiment on another trajectory, starting off it by the same offset."""
    shift = np.asarray(trajectory.start) - np.asarray(experiment.trajectory.start)
    return replace(experiment, trajectory=trajectory,
                   initial_pose=tuple(np.asarray(experiment.initial_pose) + shift))
