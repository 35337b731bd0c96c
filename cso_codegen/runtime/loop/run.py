"""The reference loop in Python: an `Experiment` closed sample by sample.

`run_experiment` closes the loop

    plant.measure() → q (quantised) → controller.step(t_k, q, x_d(t_k)) → u → plant.step(u)

for duration / T samples (plus the final sample, t = duration) and returns the time
series and the metrics (`compute_metrics`), which every engine of the loop shares
(`experiment_result`): this loop, the compiled one (closed_loop.py) and the batch
(batch.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..experiment.definition import Experiment, Variant, initial_joints, paper_experiment
from ..experiment.gains import Gains
from ..experiment.task import task_angle_mask, task_names
from .control_observer import BackwardDifferenceController, ControlObserver, ControlObserverError
from .plant import Plant, plant_pose

# The per-sample series the loop records (rows: samples, columns: joints/axes), in order.
RECORDED_SERIES = ("q", "qd", "q_measured", "x_measured", "z", "xhat_dot", "s", "s1", "u",
                   "tau_joint", "tau_friction")


class DivergedRun(ControlObserverError):
    """The controller refused a step: ``result`` is the run up to the sample before
    (None if fewer than two samples ran), ``sample`` the refused one."""

    def __init__(self, message: str, result: ExperimentResult | None, sample: int):
        super().__init__(message)
        self.result, self.sample = result, sample


@dataclass
class ExperimentResult:
    """Time series (one row per sample, SI units) and metrics of one run."""

    experiment: Experiment
    variant: Variant
    series: dict[str, np.ndarray]
    metrics: dict


@dataclass(frozen=True)
class RunSetup:
    """A run at t = 0, as every engine of the loop starts it: the plant at rest in q(0)
    (Newton on f(q) = x(0)), the controller reset on the first measurement."""

    experiment: Experiment
    variant: Variant
    robot: object
    gains: Gains
    plant: Plant
    controller: ControlObserver | BackwardDifferenceController


def experiment_plant(experiment: Experiment, robot, backend: str = "auto") -> Plant:
    """The native plant ``experiment`` describes: Coulomb on/off, sub-steps, T, encoder."""
    return Plant(robot, coulomb=experiment.coulomb, substeps=experiment.substeps,
                 dt=experiment.sample_period, quantize=experiment.quantize, backend=backend)


def run_defaults(experiment: Experiment | None, variant: Variant | None
                 ) -> tuple[Experiment, Variant]:
    """``experiment`` (default: the paper's) and ``variant`` (default: the observer)."""
    experiment = experiment or paper_experiment()
    return experiment, variant or Variant("observer", observer_start=experiment.observer_start)


def setup_run(experiment: Experiment | None = None, variant: Variant | None = None, *,
              robot=None, gains: Gains | None = None, plant: Plant | None = None,
              plant_backend: str = "auto") -> RunSetup:
    """Fill in the defaults (robot, gains, a plant of ``plant_backend``), build the
    variant's controller and bring plant and controller to t = 0 (`RunSetup`)."""
    from ..load.loader import load_robot

    experiment, variant = run_defaults(experiment, variant)
    robot = robot or load_robot(experiment.robot)
    gains = gains or experiment.gains()
    T = experiment.sample_period
    if plant is None:
        plant = experiment_plant(experiment, robot, plant_backend)
    if variant.controller == "observer":
        controller = ControlObserver(robot, gains, T, variant.observer_start, variant.with_sd)
    else:
        controller = BackwardDifferenceController(robot, gains, T, variant.with_sd)
    q0 = initial_joints(robot, experiment.initial_pose, experiment.joint_guess)
    plant.reset(q0)
    controller.reset(plant.measure(), experiment.trajectory.sample(0.0))
    return RunSetup(experiment, variant, robot, gains, plant, controller)


def run_experiment(experiment: Experiment | None = None, variant: Variant | None = None, *,
                   robot=None, gains: Gains | None = None, plant: Plant | None = None
                   ) -> ExperimentResult:
    """Close the loop of ``experiment`` (default: the paper's) with ``variant``."""
    run = setup_run(experiment, variant, robot=robot, gains=gains, plant=plant)
    experiment, robot, plant, controller = run.experiment, run.robot, run.plant, run.controller
    n, count = robot.dof, experiment.samples + 1
    t = np.arange(count) * experiment.sample_period
    x_d, xd_dot, xd_ddot = experiment.trajectory.sample(t)
    series = {name: np.empty((count, n)) for name in RECORDED_SERIES}
    conditioning = np.empty(count)
    q_, qd_, qm_, xm_, z_, xhd_, s_, s1_, u_, tj_, tf_ = (series[k] for k in RECORDED_SERIES)

    times = t.tolist()
    references = list(zip(x_d, xd_dot, xd_ddot))
    last = count - 1
    for k in range(count):
        q_[k] = plant.q
        qd_[k] = plant.qd
        qm = plant.measure()
        try:
            u = controller.step(times[k], qm, references[k])
        except ControlObserverError as exc:
            partial = None
            if k >= 2:
                series["conditioning"] = conditioning
                partial = experiment_result(
                    experiment, run.variant, robot, plant,
                    {name: a[:k] for name, a in series.items()}, t[:k],
                    (x_d[:k], xd_dot[:k], xd_ddot[:k]))
            raise DivergedRun(str(exc), partial, k) from None
        qm_[k] = qm
        u_[k] = u
        xm_[k] = controller.x
        z_[k] = controller.z
        xhd_[k] = controller.xhat_dot
        s_[k] = controller.s
        s1_[k] = controller.s1
        conditioning[k] = controller.conditioning
        if k < last:
            plant.step(u)
        tj_[k] = plant.tau_joint
        tf_[k] = plant.tau_friction

    series["conditioning"] = conditioning
    return experiment_result(experiment, run.variant, robot, plant, series, t,
                             (x_d, xd_dot, xd_ddot))


def experiment_result(experiment: Experiment, variant: Variant, robot, plant: Plant,
                      series: dict[str, np.ndarray], t: np.ndarray, references
                      ) -> ExperimentResult:
    """The recorded loop series completed (t, x = f(q), references, applied input,
    saturation, tracking error) and the metrics: shared by every engine of the loop."""
    x_d, xd_dot, xd_ddot = references
    u = series["u"]
    recorded = {name: series[name] for name in RECORDED_SERIES}  # one order, every engine
    recorded.update(t=t, x=plant_pose(robot, series["q"]), x_d=x_d, xd_dot=xd_dot,
                    xd_ddot=xd_ddot,
                    u_applied=np.clip(u, -plant.voltage_limit, plant.voltage_limit),
                    saturated=np.abs(u) > plant.voltage_limit,
                    conditioning=series["conditioning"])
    recorded["tracking_error"] = recorded["x"] - x_d
    metrics = compute_metrics(recorded, experiment, plant, task_angle_mask(robot.manifest))
    metrics["task_names"] = task_names(robot.manifest)  # the manifest's, for figures
    return ExperimentResult(experiment, variant, recorded, metrics)


def _error_stats(error: np.ndarray, t: np.ndarray, settle: float, band: np.ndarray) -> dict:
    after = t >= settle
    inside = np.abs(error) < band
    # a run shorter than the settle time has no "after": None (JSON null) per axis
    late = (np.max(np.abs(error[after]), axis=0).tolist() if after.any()
            else [None] * error.shape[1])
    return {
        "rms": np.sqrt(np.mean(error**2, axis=0)).tolist(),
        "max_abs": np.max(np.abs(error), axis=0).tolist(),
        "max_abs_after_settle": late,
        "final": error[-1].tolist(),
        "share_inside_band": np.mean(inside, axis=0).tolist(),
        "share_all_inside_band": float(np.mean(np.all(inside, axis=1))),
    }


def compute_metrics(series: dict, experiment: Experiment, plant: Plant,
                    angle_mask: np.ndarray) -> dict:
    """Tracking/observation error statistics and input measures (SI units, per axis/joint).

    ``total_variation_per_second`` = Σ_k |u_{k+1} − u_k| / duration per joint: a smooth
    input sweeping a few volts has ~1 V/s, chattering raises it by orders of magnitude.
    """
    t = series["t"]
    band = np.where(angle_mask, experiment.orientation_band, experiment.position_band)
    u = series["u"]
    duration = t[-1] - t[0]
    q = series["q"]
    return {
        "units": {"task": ["rad" if a else "m" for a in angle_mask], "input": "V",
                  "time": "s"},
        "settle_time": experiment.settle_time,
        "band": band.tolist(),
        "tracking_error": _error_stats(series["tracking_error"], t, experiment.settle_time,
                                       band),
        "observation_error": _error_stats(series["z"], t, experiment.settle_time, band),
        "input": {
            "min": u.min(axis=0).tolist(),
            "max": u.max(axis=0).tolist(),
            "saturation_count": int(series["saturated"].sum()),
            "saturation_count_per_joint": series["saturated"].sum(axis=0).tolist(),
            "total_variation_per_second": (np.abs(np.diff(u, axis=0)).sum(axis=0)
                                           / duration).tolist(),
        },
        "joints": {
            "inside_limits": bool(np.all((q >= plant.lower) & (q <= plant.upper))),
            "max_speed": np.max(np.abs(series["qd"]), axis=0).tolist(),
            "min_conditioning": float(np.min(series["conditioning"])),
        },
    }
