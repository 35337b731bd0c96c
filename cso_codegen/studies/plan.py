"""What a study runs: the experiment, its trajectories, the scenarios and the first guess.

**Experiment.** An experiment file if one is given. The paper's robot uses the shipped
paper experiment. Any other robot gets the default experiment of
`runtime.default_experiment` (the one `experiment init` writes and `simulate --robot`
runs, so tuned gains are scored on the run a user sees): a well-conditioned start inside
the joint limits, a 3 s quintic move of 10 % of each joint's range, held 1 s, at 1 kHz,
from x(0) = x_d(0); errors count after 1 s.

**Trajectories.** From the experiment's x_d (start s, displacement Δ, duration t_f):
A = the experiment's own; B = s → s − 0.8 Δ in 0.6 t_f; C = s → s + Δ ∘ (0.7, −0.5, 0.6,
−0.5, …) in 0.8 t_f. A and B are tuned on. C is held out for validation. Each passes the
singularity pre-flight (Remark 1) or is shrunk toward s until it does.

**Scenarios** (`tuning_scenarios`): A and B nominal; A with the payload; A with
friction (Coulomb and viscous) ×0.5 and ×2; payload with friction ×2; encoder
resolution ×2; sample period ×2. The payload defaults to 30 % of the link masses that
the model carries as parameters (θ entries m_i). On the paper's arm that is 1.03 kg.

**First guess** (`seed_gains`). It is the experiment's gain file when it fits the robot
(the paper's gains on the paper's arm). Otherwise it is the default experiment's starting
rule (`runtime.default_experiment.starting_gains`), built from the model: the only
place a model enters a study, never the controller. K_p,i = κ H_ii(q_c) / tpv_i, where
H_ii is the inertia joint i sees at q_c, tpv_i its torque per volt, and κ = 100 rad/s
(the paper's gains give 80 rad/s on the shoulder of its arm). u = K_p J⁻¹ s_o is then a
velocity loop of bandwidth about κ on each joint. The task-space gains start at the
paper's averages: Λ_x = Λ_z = 24, K_β = 10, K_γ = 0.08, k_d = 30, k = 0.01.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..runtime.default_experiment import (
    KAPPA,
    SAMPLE_PERIOD,
    DefaultExperimentError,
    build_default_experiment,
    starting_gains,
)
from ..runtime.experiment import (
    Experiment,
    ExperimentError,
    load_experiment,
    paper_experiment,
)
from ..runtime.gains import PAPER_GAINS, Gains, GainsError, load_gains
from ..runtime.scenarios import Scenario
from ..runtime.trajectory import QuinticTrajectory

PAPER_ROBOT = "a465_planar"
PAYLOAD_SHARE = 0.3
DEFAULT_SETTLE_TIME = 1.0  # s, as `experiment init` writes it
TRAJECTORY_B = (-0.8, 0.6)  # displacement factor, duration factor
TRAJECTORY_C_PATTERN = (0.7, -0.5, 0.6, -0.5)
TRAJECTORY_C_DURATION = 0.8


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


def default_experiment(robot) -> Experiment:
    """The default experiment of `runtime.default_experiment` (the one `experiment init`
    writes and `simulate --robot` runs), as an `Experiment`."""
    try:
        default = build_default_experiment(robot)
    except DefaultExperimentError as exc:
        raise ExperimentError(str(exc)) from None
    return Experiment(robot=robot.name, gains_file=PAPER_GAINS, duration=default.duration,
                      sample_period=SAMPLE_PERIOD, observer_start="desired",
                      initial_pose=default.trajectory.start,
                      joint_guess=tuple(float(v) for v in default.q_start),
                      trajectory=default.trajectory, settle_time=DEFAULT_SETTLE_TIME,
                      source=f"<default experiment of {robot.name}>")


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
    gains = Gains(**starting_gains(robot, q_c), source="<model-based first guess>")
    return gains, (f"model-based: K_p,i = {KAPPA:g} rad/s * H_ii(q_c) / "
                   f"torque_per_volt_i at q_c = {np.round(q_c, 4).tolist()}")


def with_trajectory(experiment: Experiment, trajectory: QuinticTrajectory) -> Experiment:
    """The experiment on another trajectory, starting off it by the same offset."""
    shift = np.asarray(trajectory.start) - np.asarray(experiment.trajectory.start)
    return replace(experiment, trajectory=trajectory,
                   initial_pose=tuple(np.asarray(experiment.initial_pose) + shift))
