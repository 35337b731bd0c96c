"""A default experiment for any generated robot, built from the robot itself.

`python -m cso_codegen experiment init --robot NAME` writes it as two editable TOML
files (experiment and gains, the format of ``data/paper_experiment.toml``);
`python -m cso_codegen simulate --robot NAME` without ``--experiment`` runs it.

- **Start pose q₀**: inside the joint limits and well away from singularities. Joint
  configurations are drawn (fixed seed) in the middle 60 % of each joint's range (±π for
  unlimited ones) and scored with the pre-flight's measures: the smallest of the
  conditioning of J, of the geometric task rows and of the representation measure, and
  the distance of the wrapping angles to ±π. The best one whose move passes the
  pre-flight (threshold ``PREFLIGHT_THRESHOLD``) is taken, among those where holding
  the arm against gravity takes at most half of each actuator's reach (torque per volt
  times the voltage limit) along the whole move (the model only seeds the experiment).
- **Move**: q₁ = q₀ + 10 % of each joint's range, with alternating signs; x_d is the
  rest-to-rest quintic from f(q₀) to f(q₁) in ``T_FINAL`` s, held for one more second.
  The arm starts at rest on the reference: x(0) = x_d(0).
- **Plant**: the description's, as the manifest states it (torque per volt, voltage
  limit, encoder counts, rotor inertia, friction per joint); written into the
  experiment file as comments, since a URDF cannot give all of them.
- **Gains** (a first guess until a tuner is run): `runtime.first_guess` derives them
  from the sampled closed loop at q₀: H(q₀), the torque per volt, the voltage limit, the
  encoder resolution, the sample period and the move's joint path (its modes stable
  at T, one encoder count and the encoder's noise held to shares of u_max and of the
  smoothness goal). The inertia H(q₀) only seeds this first guess; it never enters the
  controller.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .first_guess import FirstGuess, first_guess, joint_path
from .gains import DATA, GainsError, load_gains
from .preflight import check_trajectory, joint_limits, singularity_measures, wrap
from .scenarios import default_payload
from .task import task_names, wrapping_angles
from .trajectory import QuinticTrajectory

PREFLIGHT_THRESHOLD = 0.05
T_FINAL = 3.0
HOLD = 1.0
SAMPLE_PERIOD = 0.001
MOVE_SHARE = 0.10
CANDIDATES = 400
MAX_GRAVITY_LOAD = 0.5


class DefaultExperimentError(ValueError):
    """No start pose and move of the robot passes the pre-flight."""


@dataclass(frozen=True)
class DefaultExperiment:
    """The pieces of a default experiment (SI units)."""

    robot: str
    q_start: np.ndarray
    q_goal: np.ndarray
    trajectory: QuinticTrajectory
    duration: float
    guess: FirstGuess
    score: float  # the smallest singularity measure along the move

    @property
    def gains(self) -> dict:
        return self.guess.gains


def _ranges(robot) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = joint_limits(robot)
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(finite, lower, -math.pi), np.where(finite, upper, math.pi)


def gravity_load(robot, q: np.ndarray) -> np.ndarray:
    """max_i |g_i(q)| / (torque per volt · voltage limit)_i per row: the share of the
    actuators' reach that holding the arm against gravity takes."""
    joints = robot.manifest["plant"]["joints"]
    reach = np.array([float(j["torque_per_volt"]) * float(j["voltage_limit"]) for j in joints])
    return np.max(np.abs(robot.gravity.batch(q)) / reach, axis=1)


def _scores(robot, q: np.ndarray) -> np.ndarray:
    """min(conditioning, kinematic, representation, branch distance / π) per row; 0
    where gravity alone takes more than ``MAX_GRAVITY_LOAD`` of an actuator's reach."""
    conditioning, kinematic, representation = singularity_measures(robot, q)
    score = np.minimum(np.minimum(conditioning, kinematic), representation)
    wrapping = wrapping_angles(robot.manifest)
    if wrapping:
        x = robot.fk.batch(q)
        branch = (math.pi - np.abs(wrap(x[:, wrapping]))).min(axis=1) / math.pi
        score = np.minimum(score, branch)
    score = np.where(gravity_load(robot, q) > MAX_GRAVITY_LOAD, 0.0, score)
    return np.where(np.isfinite(score), score, 0.0)


def starting_gains(robot, q0: np.ndarray, trajectory: QuinticTrajectory, duration: float,
                   sample_period: float = SAMPLE_PERIOD, q_path: np.ndarray | None = None
                   ) -> FirstGuess:
    """The first guess (`runtime.first_guess`) at ``q0`` for the move ``trajectory``
    (held until ``duration``); ``q_path`` (rows at times 0 … t_final) is its joint path
    if known, else found by the pre-flight's inverse kinematics from ``q0``."""
    t = np.linspace(0.0, trajectory.t_final, 61)
    if q_path is None:
        q_path = check_trajectory(robot, (t, trajectory.sample(t)[0]), 0.0, q_guess=q0).q
    path = joint_path(np.asarray(q_path), t, sample_period, duration)
    return first_guess(robot, q0, path, sample_period, duration, payload=default_payload(robot))


def build_default_experiment(robot) -> DefaultExperiment:
    """Start pose, move and gains for ``robot`` (a loaded generated robot)."""
    lower, upper = _ranges(robot)
    mid, span = (lower + upper) / 2, upper - lower
    rng = np.random.default_rng(0)
    q = mid + (rng.random((CANDIDATES, robot.dof)) - 0.5) * 0.6 * span
    q = np.vstack([mid, q])
    signs = np.where(np.arange(robot.dof) % 2 == 0, 1.0, -1.0)
    t = np.linspace(0.0, T_FINAL, 61)
    scores = _scores(robot, q)
    for k in np.argsort(-scores)[:20]:
        q0 = q[k]
        q1 = np.clip(q0 + MOVE_SHARE * span * signs, lower + 0.1 * span, upper - 0.1 * span)
        trajectory = QuinticTrajectory(tuple(robot.fk(q0)), tuple(robot.fk(q1)), T_FINAL)
        report = check_trajectory(robot, (t, trajectory.sample(t)[0]), PREFLIGHT_THRESHOLD,
                                  q_guess=q0)
        if report.ok and gravity_load(robot, report.q).max() <= MAX_GRAVITY_LOAD:
            score = float(np.min(np.minimum(report.conditioning, report.representation)))
            guess = starting_gains(robot, q0, trajectory, T_FINAL + HOLD, q_path=report.q)
            return DefaultExperiment(robot.name, q0, q1, trajectory, T_FINAL + HOLD,
                                     guess, score)
    raise DefaultExperimentError(
        f"{robot.name}: no start pose inside the joint limits whose default move passes the "
        f"pre-flight at threshold {PREFLIGHT_THRESHOLD} (tried the 20 best of "
        f"{CANDIDATES + 1}); write an experiment file by hand")


def _numbers(values) -> str:
    values = np.asarray(values, dtype=float)
    return "[" + ", ".join(f"{v:.10g}" for v in values) + "]"


def _gain_value(value) -> str:
    return _numbers(value) if isinstance(value, list) else f"{value:g}"


#: units of a joint's plant numbers: (effort, position) for revolute and prismatic joints
_JOINT_UNITS = {True: ("N m", "rad"), False: ("N", "m")}


def _plant_line(j: dict) -> str:
    """One joint's plant numbers with their units (a prismatic joint's are N and m)."""
    effort, position = _JOINT_UNITS[j.get("type", "revolute") != "prismatic"]
    inertia = "kg m^2" if position == "rad" else "kg"
    encoder = j.get("sources", {}).get("encoder_counts")
    return (f"#   {j['name']}: torque_per_volt {j['torque_per_volt']:g} {effort}/V, "
            f"voltage_limit {j['voltage_limit']:g} V, encoder_counts {j['encoder_counts']} "
            f"({j['encoder_resolution']:.3g} {position} per count"
            f"{f'; {encoder}' if encoder else ''}), "
            f"rotor_inertia {j['rotor_inertia']:g} {inertia}, viscous "
            f"{j['viscous_friction']:g} {effort} s/{position}, coulomb "
            f"{j['coulomb_friction']:g} {effort}")


def _comment_lines(robot, default: DefaultExperiment) -> list[str]:
    """The experiment file's head: what was chosen, and the plant it runs."""
    joints = robot.manifest["plant"]["joints"]
    massless = [j["name"] for j in joints if float(j["rotor_inertia"]) == 0.0]
    return [
        f"# Default experiment for {robot.name}, built from the robot itself",
        "# (python -m cso_codegen experiment init; rules: "
        "cso_codegen/runtime/experiment/default_experiment.py).",
        f"# Task x = [{', '.join(task_names(robot.manifest))}]; SI units (m, rad).",
        f"# Start q0 inside the joint limits, best singularity measure; move: q1 = q0 + "
        f"{MOVE_SHARE:.0%} of each joint's range (alternating signs),",
        f"# x_d from f(q0) to f(q1) in {T_FINAL:g} s (smallest measure along it "
        f"{default.score:.3g}).",
        "# Plant: from the description (defaults a URDF cannot give are the reader's, "
        "see the description's sources):",
        *[_plant_line(j) for j in joints],
        *([f"# warning: rotor_inertia 0 on {', '.join(massless)}: a published URDF has no "
           "motor data, and the starting gains were seen to diverge on such light, "
           "undamped joints (give the reflected rotor inertia in the description)"]
          if massless else []),
    ]


def experiment_files(robot, default: DefaultExperiment, gains_name: str) -> tuple[str, str]:
    """(experiment TOML, gains TOML) texts; SI units (rad: prismatic joints' guesses
    are in m, which an ``angle_unit = "deg"`` file would scale)."""
    traj = default.trajectory
    experiment = "\n".join(_comment_lines(robot, default) + [
        "",
        "[experiment]",
        f'robot = "{robot.name}"',
        f'gains = "{gains_name}"',
        f"duration = {default.duration:g}",
        f"sample_period = {SAMPLE_PERIOD:g}",
        'observer_start = "desired"',
        'angle_unit = "rad"',
        "",
        "[initial]",
        f"pose = {_numbers(traj.start)}",
        f"joint_guess = {_numbers(default.q_start)}",
        "",
        "[trajectory]",
        f"start = {_numbers(traj.start)}",
        f"goal = {_numbers(traj.goal)}",
        f"t_final = {traj.t_final:g}",
        "",
        "[plant]\ncoulomb = true\nsubsteps = 1\nquantize = true",
        "",
        "[metrics]\nsettle_time = 1.0\nposition_band = 0.001",
        f"orientation_band = {math.radians(0.5):.6g}",
        ""])
    gains = "\n".join([
        f"# Starting gains for {robot.name} (no tuner run yet): the",
        *[f"# {line}" for line in default.guess.summary()],
        "",
        "[gains]",
        *[f"{k} = {_gain_value(v)}" for k, v in default.gains.items()],
        ""])
    return experiment, gains


def plant_fingerprint(manifest: dict) -> str:
    """16 hex digits of sha256 over what a tuning run depends on besides the gains: the
    manifest's plant (its numbers, not their sources), parameters and task. A tuned gain
    file records it; a file tuned on another plant (another description, or the same
    one read with other defaults) is not taken for this robot."""
    plant = dict(manifest["plant"], joints=[
        {k: v for k, v in j.items() if k != "sources"} for j in manifest["plant"]["joints"]])
    text = json.dumps([plant, manifest["parameters"], manifest["task"]], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


FINGERPRINT_LINE = "plant fingerprint"


def shipped_tuned_gains(robot) -> Path | None:
    """``data/<robot>_tuned_gains.toml`` if it ships, was tuned on this robot's plant
    (`plant_fingerprint` in its header) and fits the robot's gain layout; else None."""
    path = DATA / f"{robot.name}_tuned_gains.toml"
    if not path.is_file():
        return None
    if f"{FINGERPRINT_LINE} {plant_fingerprint(robot.manifest)}" not in path.read_text():
        return None
    try:
        load_gains(path).vector(robot.dof, robot.manifest["controller"]["gain_layout"])
    except GainsError:
        return None
    return path


def write_default_experiment(robot, folder: Path) -> tuple[Path, Path]:
    """Write ``<robot>_experiment.toml`` and ``<robot>_gains.toml`` into ``folder``: the
    gains are the shipped tuned ones when they fit (`shipped_tuned_gains`; the file's
    first line says which), else the first guess."""
    default = build_default_experiment(robot)
    gains_name = f"{robot.name}_gains.toml"
    experiment, gains = experiment_files(robot, default, gains_name)
    tuned = shipped_tuned_gains(robot)
    if tuned is not None:
        gains = (f"# The shipped tuned gains for {robot.name}: a copy of {tuned}\n"
                 + tuned.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    paths = folder / f"{robot.name}_experiment.toml", folder / gains_name
    paths[0].write_text(experiment)
    paths[1].write_text(gains)
    return paths


def gains_origin(gains_path: Path) -> str:
    """What a gain file written by `write_default_experiment` holds, in a few words."""
    first = gains_path.read_text().split("\n", 1)[0]
    if first.startswith("# The shipped tuned gains"):
        return first[2:]
    return "the first guess (no tuned gains ship for this robot's plant; `tune` finds some)"


def main(argv: list[str] | None = None) -> int:
    """`python -m cso_codegen experiment init --robot NAME [--out DIR]`."""
    from ..load.artifacts import ArtifactError, add_generated_option, use_generated
    from ..load.loader import load_robot

    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen experiment",
        description="init: write a default experiment (start pose away from singularities, "
                    "a stated move, the plant of the description, starting gains) for a "
                    "generated robot as editable TOML files.")
    parser.add_argument("action", choices=("init",))
    parser.add_argument("--robot", required=True, metavar="NAME", help="generated robot")
    parser.add_argument("--out", type=Path, default=Path("."), metavar="DIR",
                        help="folder for <robot>_experiment.toml and <robot>_gains.toml "
                             "(default: .)")
    add_generated_option(parser)
    args = parser.parse_args(argv)
    try:
        use_generated(args.generated)
        robot = load_robot(args.robot, backend="serialized")  # no compile for a few calls
        paths = write_default_experiment(robot, args.out)
    except (ArtifactError, DefaultExperimentError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"wrote {paths[0]} and {paths[1]} (gains: {gains_origin(paths[1])})")
    print(paths[0].read_text().split("\n\n")[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
