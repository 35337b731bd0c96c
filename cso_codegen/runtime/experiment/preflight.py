"""Singularity pre-flight (Remark 1): check a desired Cartesian trajectory before it runs.

The control-observer law needs J⁻¹(q) along the whole motion (Assumption 1), and
Remark 1 asks for x_d to stay inside a singularity-free region. The law itself never
solves inverse kinematics; this check does, offline and for itself only: at every sample
of x_d(t) it finds q with f(q) = x_d by damped least squares on the generated ``fk`` and
``jacobian`` (warm-started from the previous sample), and evaluates there

- the conditioning n / (|J_A|_F |J_A⁻¹|_F) of the analytical Jacobian, which vanishes at
  kinematic singularities and at those of the orientation representation alike;
- for general chains, the two apart (the generated ``singularity`` function): the
  conditioning of the geometric Jacobian's task rows, and the representation's own
  measure (sin ϑ for ZYZ, cos(pitch) for roll-pitch-yaw);
- the distance of the wrapping orientation angles to their branch cut at ±π, where
  x = f(q) jumps by 2π (a trajectory through it is not continuous in x);
- joint limits, and whether x_d is reachable at all.

A trajectory closer than ``threshold`` to a singularity (or its angles closer than
``branch_margin`` to ±π, or out of reach, or past a joint limit) is refused, with a
message naming the first time and pose where it happens.

Run side only: reads the generated artifacts, imports neither SymPy nor the build side.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...thresholds import SINGULARITY_THRESHOLD
from ..load.artifacts import add_generated_option, use_generated
from .task import task_angle_mask, wrapping_angles

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2
# The smallest conditioning of x_d(t) a run accepts by default (Remark 1): the one
# default of `check-trajectory --threshold` and `simulate --preflight-threshold`, and
# the C demo's min_conditioning (cso_codegen/thresholds.py, shared with the codegen side).
DEFAULT_THRESHOLD = SINGULARITY_THRESHOLD


class PreflightError(ValueError):
    """The check could not be run as asked (bad trajectory samples, unknown robot)."""


@dataclass
class PreflightReport:
    """Outcome of :func:`check_trajectory`; ``ok`` False means the trajectory is refused."""

    robot: str
    threshold: float
    t: np.ndarray  # (N,) sample times
    x_d: np.ndarray  # (N, n) desired poses
    q: np.ndarray  # (N, n) inverse kinematics (offline, for this check only)
    residual: np.ndarray  # (N,) |x_d - f(q)|_inf after the IK
    conditioning: np.ndarray  # (N,) of J_A
    kinematic: np.ndarray  # (N,) geometric-Jacobian conditioning (= conditioning if n/a)
    representation: np.ndarray  # (N,) representation measure (1 if none)
    branch_distance: np.ndarray  # (N,) min over wrapping angles of pi - |phi| (inf if none)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def worst(self) -> int:
        """Index of the sample with the smallest conditioning."""
        return int(np.argmin(self.conditioning))

    @property
    def message(self) -> str:
        k = self.worst
        summary = (f"{self.robot}: {len(self.t)} samples, t = {self.t[0]:g} .. "
                   f"{self.t[-1]:g} s; smallest conditioning {self.conditioning[k]:.4g} "
                   f"at t = {self.t[k]:.3f} s (kinematic {self.kinematic[k]:.4g}, "
                   f"representation {self.representation[k]:.4g}); threshold "
                   f"{self.threshold:g}")
        if self.ok:
            return f"accepted: {summary}"
        return "refused: " + self.problems[0] + "\n  " + summary + (
            f"\n  ({len(self.problems) - 1} more problem(s))" if len(self.problems) > 1
            else "")


def _pose(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in x) + "]"


def wrap(angle):
    """Angles to [-π, π)."""
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


def task_error(wrapping: Sequence[int], x_d: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x_d − x with the wrapping angles' errors wrapped (the IK must not chase 2π jumps
    of atan2); φ of a planar arm and joint coordinates are continuous, never wrapped."""
    e = np.asarray(x_d, dtype=float) - np.asarray(x, dtype=float)
    idx = list(wrapping)
    if idx:
        e[idx] = wrap(e[idx])
    return e


def solve_ik(robot, x_d: np.ndarray, q0: np.ndarray, *, tol: float = 1e-10,
             iterations: int = 100, damping: float = 1e-3) -> tuple[np.ndarray, float]:
    """q with f(q) ≈ x_d by damped least squares from q0; returns (q, residual)."""
    wrapping = wrapping_angles(robot.manifest)
    q = np.array(q0, dtype=float)
    for _ in range(iterations):
        e = task_error(wrapping, x_d, robot.fk(q))
        residual = float(np.max(np.abs(e)))
        if residual < tol:
            return q, residual
        J = robot.jacobian(q)
        if not np.all(np.isfinite(J)):
            # exactly on a representation singularity: J_A is not finite; nudge off it
            q = q + 1e-7
            continue
        step = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(len(e)), e)
        q = q + step
    e = task_error(wrapping, x_d, robot.fk(q))
    return q, float(np.max(np.abs(e)))


def _as_samples(trajectory_samples, n: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        t, x_d = trajectory_samples
    except (TypeError, ValueError):
        raise PreflightError("trajectory_samples must be a pair (t, x_d): times (N,) and "
                             "poses (N, n)") from None
    t = np.asarray(t, dtype=float).ravel()
    x_d = np.asarray(x_d, dtype=float)
    if x_d.ndim == 1:
        x_d = x_d.reshape(1, -1)
    if x_d.shape != (t.size, n):
        raise PreflightError(f"x_d has shape {x_d.shape}; expected ({t.size}, {n}) for "
                             f"{t.size} times and {n} task coordinates")
    if t.size == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(x_d))):
        raise PreflightError("trajectory samples must be finite and not empty")
    return t, x_d


def joint_limits(robot) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of every joint, from the manifest's plant data."""
    joints = robot.manifest["plant"]["joints"]
    return (np.array([float(j["lower"]) for j in joints]),
            np.array([float(j["upper"]) for j in joints]))


def singularity_measures(robot, q_all: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Conditioning of J_A, of the geometric task rows, and the representation measure."""
    conditioning = robot.conditioning.batch(q_all)[:, 0]
    if "singularity" in robot.functions:
        kinematic, representation = (a[:, 0] for a in robot.singularity.batch(q_all))
        return conditioning, kinematic, representation
    return conditioning, conditioning.copy(), np.ones(len(q_all))


def _singularity(report: PreflightReport, k: int) -> str | None:
    """The failing part of the conditioning at sample k, as true inequalities."""
    thr = report.threshold
    kin, rep, cond = report.kinematic[k], report.representation[k], report.conditioning[k]
    parts = []
    if not kin >= thr:
        parts.append(f"kinematic singularity (conditioning of the geometric Jacobian's "
                     f"task rows {kin:.4g} < {thr:g})")
    if not rep >= thr:
        parts.append(f"representation singularity (measure {rep:.4g} < {thr:g}; for ZYZ "
                     f"the tool z axis, for RPY the tool x axis is near vertical)")
    if not parts and not cond >= thr:
        cause = ("the orientation representation: T(phi)^-1 in J_A grows as 1/measure^2 "
                 "near its singularity" if rep < 1.0 else "the task Jacobian")
        parts.append(f"ill-conditioned analytical Jacobian (conditioning {cond:.4g} < "
                     f"{thr:g}, while the geometric part's {kin:.4g} >= {thr:g} and the "
                     f"representation measure {rep:.4g} >= {thr:g}: {cause})")
    return " and ".join(parts) if parts else None


def _problem(report: PreflightReport, k: int, lower: np.ndarray, upper: np.ndarray,
             ik_tolerance: float, branch_margin: float) -> str | None:
    """What is wrong at sample k, first cause only; None if nothing is."""
    where = f"at t = {report.t[k]:.3f} s, pose x_d = {_pose(report.x_d[k])}"
    q = report.q[k]
    if report.residual[k] > ik_tolerance:
        return f"{where}: not reachable (inverse kinematics residual {report.residual[k]:.3g})"
    singular = _singularity(report, k)
    if singular is not None:
        return f"{where}: {singular} at q = {_pose(q)} rad"
    if report.branch_distance[k] < branch_margin:
        return (f"{where}: an orientation angle is {report.branch_distance[k]:.3g} rad "
                f"from its branch cut at +-pi (x jumps by 2 pi there)")
    bad = [i + 1 for i in range(len(q)) if not lower[i] - 1e-9 <= q[i] <= upper[i] + 1e-9]
    if bad:
        return f"{where}: joint(s) {bad} past their limits at q = {_pose(q)}"
    return None


def check_trajectory(robot, trajectory_samples, threshold: float, *,
                     q_guess: Sequence[float] | None = None, branch_margin: float = 0.1,
                     ik_tolerance: float = 1e-8) -> PreflightReport:
    """Evaluate a desired trajectory ``(t, x_d)`` on ``robot`` (a loaded generated robot).

    ``threshold``: the smallest conditioning (of J_A, and of the geometric Jacobian and
    the representation measure where the robot has them) a sample may have.
    ``q_guess``: where the inverse kinematics starts for the first sample (default: the
    middle of the joint limits, or 0 for unlimited joints). ``branch_margin`` [rad]: how
    close a wrapping angle may come to ±π.
    """
    if not (math.isfinite(threshold) and 0.0 <= threshold < 1.0):
        raise PreflightError(f"threshold must be in [0, 1), got {threshold!r}")
    n = robot.dof
    t, x_d = _as_samples(trajectory_samples, n)
    lower, upper = joint_limits(robot)
    if q_guess is None:
        q_guess = np.where(np.isfinite(lower) & np.isfinite(upper), (lower + upper) / 2, 0.0)
    q_now = np.asarray(q_guess, dtype=float).reshape(n)
    q_all, residual = np.empty((t.size, n)), np.empty(t.size)
    for k in range(t.size):
        q_now, residual[k] = solve_ik(robot, x_d[k], q_now)
        q_all[k] = q_now
    wrapping = wrapping_angles(robot.manifest)
    branch = (math.pi - np.abs(wrap(x_d[:, wrapping]))).min(axis=1) if wrapping else (
        np.full(t.size, math.inf))
    report = PreflightReport(robot.name, float(threshold), t, x_d, q_all, residual,
                             *singularity_measures(robot, q_all), branch)
    for k in range(t.size):
        problem = _problem(report, k, lower, upper, ik_tolerance, branch_margin)
        if problem is not None:
            report.problems.append(problem)
    return report


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen check-trajectory",
        description="Singularity pre-flight (Remark 1): sample a rest-to-rest quintic "
                    "x_d(t) from START to GOAL (or an experiment file's trajectory), solve "
                    "the inverse kinematics offline along it and refuse it if it comes "
                    "closer than THRESHOLD to a kinematic or representation singularity. "
                    "Exit status 0 accepted, 1 refused, 2 bad input.")
    parser.add_argument("--robot", help="generated robot name (e.g. a465)")
    parser.add_argument("--experiment", metavar="FILE",
                        help="an experiment TOML: robot, trajectory and joint guess from it")
    parser.add_argument("--start", type=float, nargs="+", help="x_d(0), task units")
    parser.add_argument("--goal", type=float, nargs="+", help="x_d(t_final), task units")
    parser.add_argument("--t-final", type=float, default=None, help="duration [s]")
    parser.add_argument("--angle-unit", choices=("rad", "deg"), default="rad",
                        help="unit of the angle coordinates of --start/--goal/--guess")
    parser.add_argument("--guess", type=float, nargs="+",
                        help="joint positions to start the inverse kinematics from")
    parser.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                        help=f"smallest acceptable conditioning (default "
                             f"{DEFAULT_THRESHOLD:g})")
    parser.add_argument("--samples", type=int, default=301,
                        help="number of samples of x_d(t) (default 301)")
    add_generated_option(parser)
    return parser


def _checked_guess(guess, robot, angle_unit: str):
    """--guess as radians: one finite value per joint (None stays None)."""
    if guess is None:
        return None
    if len(guess) != robot.dof:
        raise PreflightError(f"--guess: {robot.name} has {robot.dof} joints, got "
                             f"{len(guess)} values")
    if not all(math.isfinite(g) for g in guess):
        raise PreflightError(f"--guess: must be finite numbers, got {guess}")
    return [g * math.pi / 180 for g in guess] if angle_unit == "deg" else list(guess)


def _check_start_reachable(experiment, robot) -> None:
    """The experiment's x(0) must have a joint solution (the run starts there)."""
    from .definition import ExperimentError, initial_joints

    try:
        initial_joints(robot, experiment.initial_pose, experiment.joint_guess)
    except ExperimentError as exc:
        raise PreflightError(f"{experiment.source}: initial.pose: x(0) cannot be reached: "
                             f"{exc}") from None


def main(argv: list[str] | None = None) -> int:
    """``python -m cso_codegen check-trajectory``: 0 accepted, 1 refused, 2 bad input."""
    from ..load.loader import load_robot
    from .trajectory import QuinticTrajectory

    parser = _parser()
    args = parser.parse_args(argv)
    try:
        use_generated(args.generated)
        guess = args.guess
        if args.experiment:
            from .definition import load_experiment

            experiment = load_experiment(args.experiment)
            robot = load_robot(experiment.robot)
            trajectory = experiment.trajectory
            guess = _checked_guess(guess, robot, args.angle_unit)
            _check_start_reachable(experiment, robot)
            guess = guess if guess is not None else experiment.joint_guess
        else:
            if not (args.robot and args.start and args.goal and args.t_final is not None):
                parser.error("give --experiment, or --robot, --start, --goal and --t-final")
            if not (math.isfinite(args.t_final) and args.t_final > 0):
                raise PreflightError(f"--t-final: must be a finite duration > 0 s, got "
                                     f"{args.t_final!r}")
            robot = load_robot(args.robot)
            for name in ("start", "goal"):
                values = getattr(args, name)
                if not all(math.isfinite(v) for v in values):
                    raise PreflightError(f"--{name}: must be finite numbers, got {values}")
            for name in ("start", "goal"):
                if len(getattr(args, name)) != robot.dof:
                    raise PreflightError(f"--{name}: {robot.name} has {robot.dof} task "
                                         f"coordinates, got {len(getattr(args, name))}")
            scale = np.ones(robot.dof)
            if args.angle_unit == "deg":
                scale[task_angle_mask(robot.manifest)] = math.pi / 180
            trajectory = QuinticTrajectory(tuple(np.array(args.start) * scale),
                                           tuple(np.array(args.goal) * scale), args.t_final)
            guess = _checked_guess(guess, robot, args.angle_unit)
        if args.samples < 2:
            raise PreflightError(f"--samples must be at least 2, got {args.samples}")
        t = np.linspace(0.0, trajectory.t_final, args.samples)
        x_d = trajectory.sample(t)[0]
        report = check_trajectory(robot, (t, x_d), args.threshold, q_guess=guess)
    except (PreflightError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(report.message)
    return EXIT_OK if report.ok else EXIT_REFUSED


if __name__ == "__main__":
    sys.exit(main())
