"""What one run is: the paper's Section 4 experiment as a file, and the variants.

An experiment file (``data/paper_experiment.toml`` is the paper's) names the robot, the
gains, the initial pose x(0), the desired quintic x_d(t), the duration and sample period,
the plant switches and the metric bands (`load_experiment`). q(0) is solved from x(0)
offline by Newton steps on f(q) from ``joint_guess`` (`initial_joints`: setup, not
control); the arm starts at rest. The loop that runs it is in ``runtime/loop/``.

Variants (`compare_variants`): the observer with either reading of x̂(0), the observer
without s_d, and the backward-difference baseline with and without s_d.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..load.artifacts import ArtifactError, find_artifacts
from .gains import DATA, Gains, load_gains, read_toml_text
from .task import task_angle_mask
from .trajectory import QuinticTrajectory

PAPER_EXPERIMENT = DATA / "paper_experiment.toml"
ANGLE_UNITS = {"deg": math.pi / 180.0, "rad": 1.0}
CONTROLLERS = ("observer", "backward_difference")
OBSERVER_STARTS = ("desired", "measured")  # x̂(0) = x_d(0) or x(0) (Remark 3)
MAX_SAMPLES = 2_000_000  # duration / sample_period
MAX_SUBSTEPS = 1000      # plant sub-steps per sample


class ExperimentError(ValueError):
    """An experiment file breaks a rule; the message names the file, the field and the rule."""


@dataclass(frozen=True)
class Variant:
    """Which controller runs: the observer or the backward-difference baseline."""

    name: str
    controller: str = "observer"
    observer_start: str = "desired"
    with_sd: bool = True

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"variant {self.name}: controller must be one of "
                             f"{', '.join(CONTROLLERS)}, got {self.controller!r}")
        if self.observer_start not in OBSERVER_STARTS:
            raise ValueError(f"variant {self.name}: observer_start must be one of "
                             f"{', '.join(OBSERVER_STARTS)}, got {self.observer_start!r}")

    @property
    def label(self) -> str:
        if self.controller == "backward_difference":
            text = "backward-difference velocity (x̂ = x, z = 0)"
        else:
            text = f"observer, x̂(0) = {'x_d(0)' if self.observer_start == 'desired' else 'x(0)'}"
        return text if self.with_sd else f"{text}, without s_d"


def compare_variants(observer_start: str = "desired") -> tuple[Variant, ...]:
    """The variants of ``--compare``; the first is the default run.

    Without s_d only differs from the observer when s(0) ≠ 0, i.e. when x̂(0) = x(0), so
    that variant starts the observer at the measured pose. The baseline has x̂ = x, which
    is the measured start too; it runs with s_d (the same law) and without.
    """
    other = "measured" if observer_start == "desired" else "desired"
    return (
        Variant("observer", "observer", observer_start),
        Variant(f"observer_{other}", "observer", other),
        Variant("observer_no_sd", "observer", "measured", with_sd=False),
        Variant("backward_difference", "backward_difference", "measured"),
        Variant("backward_difference_no_sd", "backward_difference", "measured",
                with_sd=False),
    )


@dataclass(frozen=True)
class Experiment:
    """One experiment, SI units throughout (angles in rad)."""

    robot: str
    gains_file: Path
    duration: float
    sample_period: float
    observer_start: str
    initial_pose: tuple[float, ...]
    joint_guess: tuple[float, ...]
    trajectory: QuinticTrajectory
    coulomb: bool = True
    substeps: int = 1
    quantize: bool = True
    settle_time: float = 2.0
    position_band: float = 1e-3
    orientation_band: float = math.radians(0.5)
    source: str = "<experiment>"

    @property
    def samples(self) -> int:
        return int(round(self.duration / self.sample_period))

    def gains(self) -> Gains:
        """The experiment's gain file, read and validated."""
        return load_gains(self.gains_file)


class _Reader:
    """Typed access to one table of an experiment file, with messages for people."""

    def __init__(self, doc: dict, table: str, source: str, required: bool = True):
        self.source, self.table = source, table
        if table not in doc and not required:
            doc = {table: {}}
        if table not in doc:
            raise ExperimentError(f"{source}: [{table}]: missing table")
        if not isinstance(doc[table], dict):
            raise ExperimentError(f"{source}: [{table}]: must be a table")
        self.data = doc[table]

    def fail(self, key: str, rule: str):
        raise ExperimentError(f"{self.source}: {self.table}.{key}: {rule}")

    def check_keys(self, allowed: tuple[str, ...]) -> None:
        for key in self.data:
            if key not in allowed:
                self.fail(key, f"unknown key (known: {', '.join(allowed)})")

    def raw(self, key: str, default=None):
        if key not in self.data:
            if default is None:
                self.fail(key, "missing (required)")
            return default
        return self.data[key]

    def number(self, key: str, default=None, positive=True) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {value!r}")
        if not math.isfinite(value) or (positive and value <= 0):
            self.fail(key, f"must be a finite number{' > 0' if positive else ''}, got {value!r}")
        return float(value)

    def flag(self, key: str, default: bool) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {value!r}")
        return value

    def vector(self, key: str, n: int) -> np.ndarray:
        value = self.raw(key)
        if not isinstance(value, list) or len(value) != n:
            self.fail(key, f"must be a list of {n} numbers, got {value!r}")
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                self.fail(f"{key}[{i}]", f"must be a finite number, got {v!r}")
        return np.array(value, dtype=float)

    def choice(self, key: str, options, default=None) -> str:
        value = self.raw(key, default)
        if value not in options:
            self.fail(key, f"must be one of {', '.join(options)}, got {value!r}")
        return value


def _read_document(path: Path) -> dict:
    """The parsed TOML of an experiment file, with its tables checked by name."""
    source = str(path)
    try:
        doc = tomllib.loads(read_toml_text(path, "experiment file", ExperimentError))
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"{source}: not valid TOML ({exc})") from None
    tables = ("experiment", "initial", "trajectory", "plant", "metrics")
    for key in doc:
        if key not in tables:
            raise ExperimentError(f"{source}: [{key}]: unknown table (known: "
                                  f"{', '.join(tables)})")
    return doc


def _main_table(main: _Reader, path: Path, robot: str | None) -> dict:
    """[experiment]: robot (and its manifest), gain file, angle unit, times."""
    main.check_keys(("robot", "gains", "duration", "sample_period", "observer_start",
                     "angle_unit"))
    robot = robot or main.raw("robot")
    if not isinstance(robot, str):
        main.fail("robot", f"must be a robot name, got {robot!r}")
    try:
        manifest = find_artifacts(robot).manifest
    except ArtifactError as exc:
        main.fail("robot", str(exc))
    gains_name = main.raw("gains")
    if not isinstance(gains_name, str):
        main.fail("gains", f"must be a file name, got {gains_name!r}")
    gains_file = (path.parent / gains_name).resolve()
    if not gains_file.is_file():
        main.fail("gains", f"no such file {gains_file}")
    duration = main.number("duration")
    sample_period = main.number("sample_period")
    if sample_period > duration:
        main.fail("sample_period", f"must not exceed duration ({duration} s)")
    if duration / sample_period > MAX_SAMPLES:
        main.fail("duration", f"duration / sample_period = {duration / sample_period:.3g} "
                              f"samples; at most {MAX_SAMPLES:,} (every series is held in "
                              f"memory)")
    return dict(robot=robot, manifest=manifest, gains_file=gains_file, duration=duration,
                sample_period=sample_period,
                unit=ANGLE_UNITS[main.choice("angle_unit", tuple(ANGLE_UNITS), "rad")],
                observer_start=main.choice("observer_start", OBSERVER_STARTS, "desired"))


def _motion_tables(doc: dict, source: str, manifest: dict, unit: float) -> dict:
    """[initial] and [trajectory]: x(0), the joint guess and x_d(t), in SI units."""
    n = int(manifest["dof"])
    task_scale = np.where(task_angle_mask(manifest), unit, 1.0)
    initial = _Reader(doc, "initial", source)
    initial.check_keys(("pose", "joint_guess"))
    traj = _Reader(doc, "trajectory", source)
    traj.check_keys(("start", "goal", "t_final"))
    trajectory = QuinticTrajectory(tuple(traj.vector("start", n) * task_scale),
                                   tuple(traj.vector("goal", n) * task_scale),
                                   traj.number("t_final"))
    return dict(initial_pose=tuple(initial.vector("pose", n) * task_scale),
                joint_guess=tuple(initial.vector("joint_guess", n) * unit),
                trajectory=trajectory)


def _plant_and_metrics(doc: dict, source: str, unit: float) -> dict:
    """[plant] switches and [metrics] bands (both tables optional)."""
    plant = _Reader(doc, "plant", source, required=False)
    plant.check_keys(("coulomb", "substeps", "quantize"))
    substeps = plant.raw("substeps", 1)
    if (isinstance(substeps, bool) or not isinstance(substeps, int)
            or not 1 <= substeps <= MAX_SUBSTEPS):
        plant.fail("substeps", f"must be an integer from 1 to {MAX_SUBSTEPS} (the plant "
                               f"graph unrolls every sub-step), got {substeps!r}")

    metrics = _Reader(doc, "metrics", source, required=False)
    metrics.check_keys(("settle_time", "position_band", "orientation_band"))
    settle_time = metrics.number("settle_time", 2.0, positive=False)
    if settle_time < 0:
        metrics.fail("settle_time", f"must be >= 0, got {settle_time!r}")
    return dict(coulomb=plant.flag("coulomb", True), substeps=substeps,
                quantize=plant.flag("quantize", True), settle_time=settle_time,
                position_band=metrics.number("position_band", 1e-3),
                orientation_band=metrics.number("orientation_band", 0.5) * unit)


def load_experiment(path: str | Path, robot: str | None = None) -> Experiment:
    """Read and validate an experiment file (format: ``data/paper_experiment.toml``).

    ``robot`` replaces the file's robot before the file is checked against it.
    """
    path = Path(path)
    source = str(path)
    doc = _read_document(path)
    main = _main_table(_Reader(doc, "experiment", source), path, robot)
    manifest, unit = main.pop("manifest"), main.pop("unit")
    return Experiment(**main, **_motion_tables(doc, source, manifest, unit),
                      **_plant_and_metrics(doc, source, unit), source=source)


def paper_experiment() -> Experiment:
    """Section 4 of the paper (shipped ``data/paper_experiment.toml``)."""
    return load_experiment(PAPER_EXPERIMENT)


def initial_joints(robot, pose, guess, tol: float = 1e-12, iterations: int = 20) -> np.ndarray:
    """q with f(q) = pose by Newton steps q ← q + J⁻¹(q)(pose − f(q)) from ``guess``."""
    q = np.array(guess, dtype=float)
    pose = np.asarray(pose, dtype=float)
    for _ in range(iterations):
        error = pose - robot.fk(q)
        if np.max(np.abs(error)) < tol:
            return q
        q = q + robot.jacobian_inv(q) @ error
    raise ExperimentError(f"no joint configuration found for x(0) = {pose.tolist()} from "
                          f"{np.asarray(guess).tolist()} in {iterations} Newton steps "
                          f"(residual {np.max(np.abs(pose - robot.fk(q))):.3g})")
