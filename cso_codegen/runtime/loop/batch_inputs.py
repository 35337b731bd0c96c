"""The inputs of one batched run of a `Scenario`: X0, P and the metric settings S.

`run_inputs` sets a run up as `prepare_closed_loop` does: q(0) by Newton, the plant at
rest, the controller reset on the first (quantised) measurement. On the nominal scenario
it gives the same X0 and the same leading P blocks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..experiment.definition import Experiment, initial_joints
from ..experiment.scenarios import Scenario, gravity_vector, scenario_trajectory
from ..experiment.task import task_angle_mask
from .control_observer import ControlObserver


@dataclass(frozen=True)
class RunInputs:
    X0: np.ndarray
    P: np.ndarray
    S: np.ndarray
    times: np.ndarray


_START_JOINTS: dict[tuple, np.ndarray] = {}


def start_joints(robot, pose, guess) -> np.ndarray:
    """`initial_joints`, remembered per robot, pose and guess: Newton from the same guess
    gives the same bits, and a study's runs mostly share their start."""
    key = (robot.artifacts.content, np.asarray(pose, dtype=float).tobytes(),
           np.asarray(guess, dtype=float).tobytes())
    if key not in _START_JOINTS:
        if len(_START_JOINTS) >= 1024:
            _START_JOINTS.clear()
        _START_JOINTS[key] = initial_joints(robot, pose, guess)
    return _START_JOINTS[key].copy()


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
    q0 = start_joints(robot, pose, experiment.joint_guess)
    resolution = column("encoder_resolution") * scenario.resolution_scale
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
