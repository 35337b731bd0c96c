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
from .control_observer import _check_dt, gain_vector, initial_state, observer_start_code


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


@dataclass(frozen=True)
class ScenarioInputs:
    """What every run of one scenario shares: X0's plant part and the reading q(0), the
    reference at t = 0, P with its gain block to fill, S and the sample times."""

    q0: np.ndarray
    q_measured: np.ndarray
    reference: tuple
    P: np.ndarray  # the gains block is zero here (`runs_inputs` writes it per run)
    S: np.ndarray
    times: np.ndarray


def scenario_inputs(loop, experiment: Experiment, robot, scenario: Scenario,
                    gravity: np.ndarray | None = None) -> ScenarioInputs:
    """The part of a run's inputs that does not depend on its gains (`ScenarioInputs`)."""
    joints = robot.manifest["plant"]["joints"]

    def column(key):
        return np.array([float(j[key]) for j in joints])

    T = scenario.sample_period or experiment.sample_period
    if T != loop.dt:
        raise ValueError(f"scenario {scenario.name}: sample period {T} s, the loop's {loop.dt}")
    T = _check_dt(T)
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
    friction = column("coulomb_friction") * scenario.coulomb_scale if experiment.coulomb \
        else np.zeros(robot.dof)
    if scenario.payload > 0 and not loop.payload:
        raise ValueError(f"scenario {scenario.name}: a payload needs a loop with payload terms")
    if gravity is None:
        gravity = (gravity_vector(robot) if scenario.payload > 0
                   else np.zeros(loop.layout.k))
    P = loop.layout.pack(
        gains=np.zeros(loop.layout.n_gains), T=T,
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
    return ScenarioInputs(q0, q_measured, trajectory.sample(0.0), P, S,
                          np.arange(samples + 1) * T)


def runs_inputs(loop, experiment: Experiment, robot, gain_vectors, scenarios,
                gravity: np.ndarray | None = None, shared: dict | None = None
                ) -> tuple[np.ndarray, ...]:
    """(X0, P, S, times) of many runs, one per gain vector and scenario: the scenario's
    part (`scenario_inputs`) once per distinct scenario (kept in ``shared`` across calls
    for the same loop, experiment and gravity), the controller's initial state (the
    generated ``cso_law_init``) per run. Row r equals `run_inputs` of run r."""
    start_code = observer_start_code(robot, experiment.observer_start)
    shared = {} if shared is None else shared  # Scenario -> ScenarioInputs
    gains_at = loop.layout.split(np.arange(loop.layout.size))["gains"]
    X0, P, S, times = [], [], [], None
    for vector, scenario in zip(gain_vectors, scenarios):
        if scenario not in shared:
            shared[scenario] = scenario_inputs(loop, experiment, robot, scenario, gravity)
        part = shared[scenario]
        times = part.times  # the experiment's duration at the loop's T: one for every run
        vector = gain_vector(robot, vector)
        state = initial_state(robot.cso_law_init, part.q_measured, part.reference, vector,
                              start_code)
        X0.append(np.concatenate([part.q0, np.zeros(robot.dof), state]))
        p = part.P.copy()
        p[gains_at] = vector
        P.append(p)
        S.append(part.S)
    if times is None:
        raise ValueError("runs_inputs: no runs")
    return np.array(X0), np.array(P), np.array(S), times


def run_inputs(loop, experiment: Experiment, robot, gain_vector: np.ndarray,
               scenario: Scenario, gravity: np.ndarray | None = None) -> RunInputs:
    """X0, P and the metric settings S of one run of ``loop`` (a `BatchLoop`)."""
    X0, P, S, times = runs_inputs(loop, experiment, robot, [gain_vector], [scenario], gravity)
    return RunInputs(X0[0], P[0], S[0], times)
