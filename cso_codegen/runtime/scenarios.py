"""Plants and trajectories a gain set is tried on, and the inputs of one batched run.

A `Scenario` perturbs the experiment's plant and may replace its trajectory:

- ``payload`` [kg]: a point mass at the tool (runtime/batch.py has its dynamics);
- ``coulomb_scale``, ``viscous_scale``: the manifest's Coulomb and viscous friction
  times this factor;
- ``resolution_scale``: the encoder's resolution times this factor (2 = half the counts);
- ``sample_period`` [s]: controller and plant sampled at this period (None: the
  experiment's);
- ``trajectory``: another quintic x_d (None: the experiment's). The arm starts off it by
  the experiment's own initial offset x(0) − x_d(0).

`run_inputs` sets a run up as `prepare_closed_loop` does: q(0) by Newton, the plant at
rest, the controller reset on the first (quantised) measurement. On the nominal scenario
it gives the same X0 and the same leading P blocks.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .artifacts import ArtifactError
from .control_observer import ControlObserver
from .experiment import Experiment, initial_joints, task_angle_mask
from .trajectory import QuinticTrajectory

# name -> (lowest allowed, lowest is allowed itself): the rule a value must keep.
PLANT_PARAMETERS = {
    "payload": (0.0, True),
    "coulomb_scale": (0.0, True),
    "viscous_scale": (0.0, True),
    "resolution_scale": (0.0, False),
    "sample_period": (0.0, False),
}
DESCRIPTIONS = Path(__file__).resolve().parents[2] / "derive" / "robots"


class ScenarioError(ValueError):
    """A scenario parameter breaks a rule; the message names it."""


def check_plant_value(name: str, value: float) -> float:
    """``value`` for plant parameter ``name``, or `ScenarioError` naming the rule."""
    if name not in PLANT_PARAMETERS:
        raise ScenarioError(f"unknown plant parameter {name!r} (known: "
                            f"{', '.join(PLANT_PARAMETERS)})")
    low, closed = PLANT_PARAMETERS[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value) or value < low or (value == low and not closed):
        rule = f">= {low:g}" if closed else f"> {low:g}"
        raise ScenarioError(f"plant parameter {name}: must be a finite number {rule}, "
                            f"got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Scenario:
    """One perturbed plant (and optionally another trajectory); see the module docstring."""

    name: str = "nominal"
    payload: float = 0.0
    coulomb_scale: float = 1.0
    viscous_scale: float = 1.0
    resolution_scale: float = 1.0
    sample_period: float | None = None
    trajectory: QuinticTrajectory | None = field(default=None)

    def __post_init__(self) -> None:
        for name in PLANT_PARAMETERS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check_plant_value(name, value))


def gravity_vector(robot) -> np.ndarray:
    """g in the position coordinates of x = f(q) [m/s²], for the payload's weight.

    The manifest carries g's size but not its direction. The direction comes from the
    description file the manifest names (``gravity_direction``, a unit axis of the base
    frame; a planar chain's positions are its first two axes): a shipped robot's in
    derive/robots, any other's from the wrapper `python -m derive` writes beside its
    artifacts (``<robot>_urdf.toml``, which copies ``gravity_direction``). A robot read
    from a URDF without a TOML gets the URDF reader's convention, −z.
    """
    from .batch import position_count

    k = position_count(robot.manifest)
    size = float(robot.manifest["parameters"]["gravity"][0]["value"])
    path = DESCRIPTIONS / robot.manifest["description"]["file"]
    toml = path.with_suffix(".toml")
    exported = robot.artifacts.folder / f"{robot.name}_urdf.toml"
    if not toml.is_file() and exported.is_file():
        toml = exported
    elif not toml.is_file() and path.suffix == ".urdf":
        return size * np.array([0.0, 0.0, -1.0])[:k]
    try:
        direction = np.array(tomllib.loads(toml.read_text())["robot"]["gravity_direction"],
                             dtype=float)
    except (OSError, KeyError, tomllib.TOMLDecodeError) as exc:
        raise ArtifactError(f"{robot.name}: no gravity direction for a payload ({toml}: "
                            f"{exc})") from None
    return size * direction[:k]


@dataclass(frozen=True)
class RunInputs:
    X0: np.ndarray
    P: np.ndarray
    S: np.ndarray
    times: np.ndarray


def scenario_trajectory(experiment: Experiment, scenario: Scenario) -> QuinticTrajectory:
    return scenario.trajectory or experiment.trajectory


def run_inputs(loop, experiment: Experiment, robot, gain_vector: np.ndarray,
               scenario: Scenario, gravity: np.ndarray | None = None) -> RunInputs:
    """X0, P and the metric settings S of one run of ``loop`` (a `BatchLoop`)."""
    joints = robot.manifest["plant"]["joints"]

    def column(key):
        return np.array([float(j[key]) for j in joints])

    T = scenario.sample_period or experiment.sample_period
    if T != loop.dt:
        raise ValueError(f"scenario {scenario.name}: sample period {T} s, the loop's {loop.dt}")
    trajectory = scenario_trajectory(experiment, scenario)
    start = np.asarray(trajectory.start)
    pose = np.asarray(experiment.initial_pose) + (start - np.asarray(experiment.trajectory.start))
    q0 = initial_joints(robot, pose, experiment.joint_guess)
    resolution = 2.0 * np.pi / column("encoder_counts") * scenario.resolution_scale
    if loop.quantize:
        q_measured = q0 / resolution
        np.rint(q_measured, out=q_measured)
        q_measured *= resolution
    else:
        q_measured = q0.copy()
    controller = ControlObserver(robot, gain_vector, T, experiment.observer_start)
    controller.reset(q_measured, trajectory.sample(0.0))
    friction = column("coulomb_friction") * scenario.coulomb_scale if experiment.coulomb \
        else np.zeros(robot.dof)
    if scenario.payload > 0 and not loop.payload:
        raise ValueError(f"scenario {scenario.name}: a payload needs a loop with payload terms")
    if gravity is None:
        gravity = (gravity_vector(robot) if scenario.payload > 0
                   else np.zeros(loop.layout.k))
    P = loop.layout.pack(
        gains=controller.gain_vector, T=controller.dt,
        plant=np.concatenate([column("torque_per_volt"), column("voltage_limit"), friction]),
        resolution=resolution, start=start, delta=np.asarray(trajectory.goal) - start,
        t_final=trajectory.t_final, t_final_sq=trajectory.t_final**2,
        payload=scenario.payload,
        viscous_delta=(scenario.viscous_scale - 1.0) * column("viscous_friction"),
        gravity=gravity)
    band = np.where(task_angle_mask(robot.manifest), experiment.orientation_band,
                    experiment.position_band)
    S = loop.pack_settings(experiment.settle_time, band, column("lower"), column("upper"),
                           column("voltage_limit"))
    samples = int(round(experiment.duration / T))
    return RunInputs(np.concatenate([q0, np.zeros(robot.dof), controller.state]), P, S,
                     np.arange(samples + 1) * T)
