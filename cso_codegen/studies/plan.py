"""What a study runs: the experiment, its trajectories, the scenarios and the first guess.

**Experiment.** An experiment file if one is given. The paper's robot uses the shipped
paper experiment. Any other robot gets the default experiment of
`runtime.default_experiment` (the one `experiment init` writes and `simulate --robot`
runs, so tuned gains are scored on the run a user sees): a well-conditioned start inside
the joint limits, a 3 s quintic move of 10 % of each joint's range, held 1 s, at 1 kHz,
from x(0) = x_d(0); errors count after 1 s.

**Trajectories.** From the experiment's x_d (start s, displacement Δ, duration t_f):
A = the experiment's own; B = s → s − 0.8 Δ in 0.6 t_f; C = s → s + Δ ∘ (0.7, −0.5, 0.6,
−0.5, …) in 0.8 t_f. A and B are tuned on. C is held out for validation. B and C must
pass the singularity pre-flight (Remark 1) and need at most ``ACTUATOR_SHARE`` (70 %) of
every actuator's reach with the payload (`actuator_demand`: the inverse dynamics along
x_d); otherwise they are slowed (B to 0.8 and 1.0 t_f, C to 1.0 t_f), then shrunk toward
s (0.7, 0.49, … of the displacement) until they do. A trajectory the motors cannot
follow would saturate with any gains: the two-link arm's B in 0.6 t_f needed 112 %.

**Scenarios** (`tuning_scenarios`): A and B nominal; A and B with the payload; A with
friction (Coulomb and viscous) ×0.5 and ×2; payload with friction ×2; encoder
resolution ×2; sample period ×2. The payload defaults to 30 % of the link masses that
the model carries as parameters (θ entries m_i). On the paper's arm that is 1.03 kg.

**First guess** (`seed_gains`). It is the experiment's gain file when it fits the robot
(the paper's gains on the paper's arm). Otherwise it is the default experiment's starting
first guess (`runtime.first_guess`), built from the model at q_c: the only place a
model enters a study, never the controller. It derives the bandwidths from the sampled
closed loop (its modes stable at T) and from the encoder (one count and the encoder's
noise held to shares of u_max and of the smoothness goal); docs/FIRST_GUESS.md.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..runtime.experiment import scenarios
from ..runtime.experiment.default_experiment import (
    SAMPLE_PERIOD,
    DefaultExperimentError,
    build_default_experiment,
    starting_gains,
)
from ..runtime.experiment.definition import (
    Experiment,
    ExperimentError,
    load_experiment,
    paper_experiment,
)
from ..runtime.experiment.gains import PAPER_GAINS, Gains, GainsError, load_gains
from ..runtime.experiment.scenarios import PAYLOAD_SHARE, Scenario  # noqa: F401 (re-exported)
from ..runtime.experiment.trajectory import QuinticTrajectory

PAPER_ROBOT = "a465_planar"
DEFAULT_SETTLE_TIME = 1.0  # s, as `experiment init` writes it
TRAJECTORY_B_DISPLACEMENT = -0.8
TRAJECTORY_B_DURATIONS = (0.6, 0.8, 1.0)  # of t_f, tried in turn
TRAJECTORY_C_PATTERN = (0.7, -0.5, 0.6, -0.5)
TRAJECTORY_C_DURATIONS = (0.8, 1.0)
ACTUATOR_SHARE = 0.7  # of each actuator's reach a trajectory B or C may need


def actuator_demand(robot, trajectory: QuinticTrajectory, q: np.ndarray, payload: float,
                    t: np.ndarray | None = None, coulomb_scale: float = 1.0,
                    viscous_scale: float = 1.0, per_joint: bool = False):
    """max over samples and joints of |τ_i| / reach_i along x_d(t), reach_i = torque per
    volt × voltage limit. τ = H q̈ + C q̇ + D q̇ + g (the generated ``inverse_dynamics``)
    + f_c sign(q̇) + J_pᵀ m (p̈_d − g⃗) (the payload as a point mass at the tool), on
    the inverse-kinematics path ``q`` (one row per time of ``t``; default evenly from
    0 to t_f) with q̇ = J⁻¹ ẋ_d, q̈ = J⁻¹ (ẍ_d − J̇ q̇); f_c and D scaled by
    ``coulomb_scale`` and ``viscous_scale`` (a scenario's). ``per_joint``: the maximum
    of each joint instead. The model only designs the study here, as in the first
    guess; the controller never sees it."""
    from ..runtime.experiment.scenarios import gravity_vector
    from ..runtime.experiment.task import position_count

    joints = robot.manifest["plant"]["joints"]
    reach = np.array([float(j["torque_per_volt"]) * float(j["voltage_limit"]) for j in joints])
    coulomb = coulomb_scale * np.array([float(j["coulomb_friction"]) for j in joints])
    extra_viscous = (viscous_scale - 1.0) * np.array([float(j["viscous_friction"])
                                                      for j in joints])
    k = position_count(robot.manifest)
    g_vec = gravity_vector(robot) if payload > 0 else np.zeros(k)
    t = np.linspace(0.0, trajectory.t_final, len(q)) if t is None else t
    _, xd, xdd = trajectory.sample(t)
    worst = np.zeros(len(joints))
    for qi, vi, ai in zip(q, xd, xdd):
        J_inv = np.asarray(robot.jacobian_inv(qi))
        qd = J_inv @ vi
        qdd = J_inv @ (ai - np.asarray(robot.jacobian_dot(qi, qd)) @ qd)
        tau = (np.asarray(robot.inverse_dynamics(qi, qd, qdd)).ravel() + coulomb * np.sign(qd)
               + extra_viscous * qd)
        if payload > 0:
            tau = tau + np.asarray(robot.jacobian(qi))[:k].T @ (payload * (ai[:k] - g_vec))
        worst = np.maximum(worst, np.abs(tau) / reach)
    return worst if per_joint else float(np.max(worst))


def scenario_demands(robot, experiment: Experiment, scenarios) -> list[tuple[str, float, str]]:
    """(scenario, share, joint) for each tuning scenario on the experiment's trajectory
    that changes the payload or the friction: the largest |τ_i| / reach_i along the move
    with perfect tracking (`actuator_demand`), and the joint that needs it. Over
    ``ACTUATOR_SHARE``, saturation there may leave no gain set feasible; `tune` warns."""
    changed = [s for s in scenarios if s.trajectory is None and (
        s.payload > 0 or s.coulomb_scale != 1.0 or s.viscous_scale != 1.0)]
    if not changed:
        return []
    base = experiment.trajectory
    q = _ik_path(robot, base, experiment.joint_guess, 0.0)
    if q is None:
        return []
    names = [j["name"] for j in robot.manifest["plant"]["joints"]]
    out = []
    for s in changed:
        shares = actuator_demand(robot, base, q, s.payload, None,
                                 s.coulomb_scale, s.viscous_scale, per_joint=True)
        i = int(np.argmax(shares))
        out.append((s.name, float(shares[i]), names[i]))
    return out


def _ik_path(robot, trajectory: QuinticTrajectory, guess, threshold: float):
    """The pre-flight's joint path of ``trajectory`` at 61 even times from 0 to t_f, or
    None where it does not pass."""
    from ..runtime.experiment.preflight import check_trajectory

    t = np.linspace(0.0, trajectory.t_final, 61)
    report = check_trajectory(robot, (t, trajectory.sample(t)[0]), threshold, q_guess=guess)
    return np.asarray(report.q) if report.ok else None


def _checked(robot, trajectory: QuinticTrajectory, guess, payload, threshold=0.05):
    """(passes the pre-flight, actuator demand) of one candidate trajectory."""
    q = _ik_path(robot, trajectory, guess, threshold)
    if q is None:
        return False, math.inf
    return True, actuator_demand(robot, trajectory, q, payload)


def _fitted(robot, start, delta, durations, guess, payload) -> QuinticTrajectory:
    """s → s + c Δ in T: the first of (c = 1, T in ``durations``), then (c = 0.7, 0.49, …,
    T = the last duration) that passes the pre-flight and needs at most
    ``ACTUATOR_SHARE`` of every actuator's reach with the payload; if none needs so
    little, the least demanding one that passes the pre-flight."""
    candidates = [(1.0, T) for T in durations] + [(0.7**k, durations[-1]) for k in range(1, 8)]
    passing = []
    for c, T in candidates:
        trajectory = QuinticTrajectory(tuple(start), tuple(np.asarray(start) + c * delta), T)
        ok, demand = _checked(robot, trajectory, guess, payload)
        if ok and demand <= ACTUATOR_SHARE:
            return trajectory
        if ok:
            passing.append((demand, trajectory))
    if passing:
        return min(passing, key=lambda item: item[0])[1]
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
    """The experiment a study runs: the file given, else the paper's for its arm, else the
    robot's default experiment."""
    if experiment_file is not None:
        return load_experiment(experiment_file, robot=robot.name)
    if robot.name == PAPER_ROBOT:
        return paper_experiment()
    return default_experiment(robot)


def trajectories(robot, experiment: Experiment, payload: float = 0.0
                 ) -> dict[str, QuinticTrajectory]:
    """A (the experiment's), B (tuned on too) and C (held out); module docstring."""
    base = experiment.trajectory
    start = np.asarray(base.start)
    delta = np.asarray(base.goal) - start
    pattern = np.resize(np.array(TRAJECTORY_C_PATTERN), robot.dof)
    guess = experiment.joint_guess
    return {
        "A": base,
        "B": _fitted(robot, start, TRAJECTORY_B_DISPLACEMENT * delta,
                     [f * base.t_final for f in TRAJECTORY_B_DURATIONS], guess, payload),
        "C": _fitted(robot, start, pattern * delta,
                     [f * base.t_final for f in TRAJECTORY_C_DURATIONS], guess, payload),
    }


def default_payload(robot) -> float:
    """30 % of the link masses the model carries as parameters (θ entries m_i) [kg]
    (`runtime.experiment.scenarios.default_payload`)."""
    return scenarios.default_payload(robot)


def tuning_scenarios(experiment: Experiment, paths: dict[str, QuinticTrajectory],
                     payload: float) -> list[Scenario]:
    """The nine tuning scenarios: trajectories A and B, payload on A and on B, Coulomb and
    viscous friction ×0.5 and ×2, payload with friction ×2, encoder ×2, sample period ×2.
    The payload on B: the goal's hardest plants carry the payload on a path never tuned
    on, and with the payload on A alone the gains could fit that one path (the Kinova
    arm: 0.29 mm after settling with the payload on A, 1.10 mm on the held-out C; with B
    too, 0.72 mm on C)."""
    T = experiment.sample_period
    return [
        Scenario("nominal"),
        Scenario("trajectory_B", trajectory=paths["B"]),
        Scenario("payload", payload=payload),
        Scenario("payload_B", payload=payload, trajectory=paths["B"]),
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
    guess = starting_gains(robot, q_c, experiment.trajectory, experiment.duration,
                           experiment.sample_period)
    gains = Gains(**guess.gains, source="<model-based first guess>")
    return gains, (f"model-based (runtime/experiment/first_guess.py) at q_c = "
                   f"{np.round(q_c, 4).tolist()}: {guess.summary()[0]}")


def with_trajectory(experiment: Experiment, trajectory: QuinticTrajectory) -> Experiment:
    """The experiment on another trajectory, starting off it by the same offset."""
    shift = np.asarray(trajectory.start) - np.asarray(experiment.trajectory.start)
    return replace(experiment, trajectory=trajectory,
                   initial_pose=tuple(np.asarray(experiment.initial_pose) + shift))
