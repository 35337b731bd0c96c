"""MuJoCo as a second plant: the same experiment on ``generated/<robot>/<robot>.mjcf.xml``.

`MujocoPlant` has the interface of `plant.Plant` (``reset``, ``step``, ``measure``,
``q``, ``qd``, ``tau_joint``, ``tau_friction``, ``voltage_limit``, ``lower``,
``upper``), so `experiment.run_experiment` closes the same loop on it: the same
controller, the same encoder quantisation (nearest count, from the manifest), the same
zero-order hold of u over a sample, and the same metrics. What MuJoCo computes: the motor
torque gear · clip(u, ctrlrange) = torque_per_volt · sat(u), the rigid-body dynamics with
``armature`` (rotor inertia) and ``damping`` (viscous D), and Coulomb friction as
``frictionloss``, integrated by ``implicitfast`` at the MJCF's 0.1 ms time step (ten
steps per 1 ms sample). Joint-limit constraints are switched off, as the native plant has
none (both report whether q stayed inside the limits).

**Where the two plants differ, and why.** The native plant sticks exactly: a stuck joint
has q̇ = 0 and keeps its q (plant.py). MuJoCo's friction loss is a soft constraint: the
friction force is a regularised (compliant) function of the constraint velocity, so a
joint "stuck" under a torque below f_c slides slowly, at a speed set by the solver
impedance (``solreffriction``, ``solimpfriction``). Measured with `creep_speed` on the
A465 planar arm (every joint loaded to half its f_c from rest, no gravity, |q̇| after
0.5 s):

    friction settings                                   shoulder  elbow    wrist [rad/s]
    MuJoCo defaults (solref 0.02 1, solimp 0.9 0.95 …)  4.9e-3    1.3e-2   6.5e-2
    solref 2·timestep, default solimp                   5.0e-5    1.3e-4   7.4e-4
    exported: solref 2·timestep, solimp 0.9999 0.9999 …  4.7e-8    1.3e-7   7.0e-7

With MuJoCo's defaults the creeping joints let the integral action settle where the true
arm would stick, and the paper's metrics look better than the exact plant's (16 s run,
max |e| after 2 s: 0.26 / 0.53 mm / 0.11° against 0.40 / 0.79 mm / 0.19°). With the
exported settings the maxima after 2 s differ by 0.002 mm, 0.010 mm and 0.003°, the size
of the spread of the native plant over its own sub-step counts (0.014 mm, 0.010 mm,
0.027°, plant.py). The rest of the difference is sub-step timing (MuJoCo resolves
stick-slip at 0.1 ms, the native plant at 1 ms with an exact friction impulse) and the
integrator (implicitfast, first order, against RK4). Both plants share H, C, g, D to
1e-14 (tests/test_export.py): what differs in the closed loop is the friction model and
the integration only.
"""

from __future__ import annotations

import numpy as np

from ..load.artifacts import ArtifactError

MJCF_SUFFIX = ".mjcf.xml"


def mjcf_path(robot):
    """The MJCF that `python -m derive` wrote beside the generated functions."""
    path = robot.artifacts.path(f"{robot.name}{MJCF_SUFFIX}")
    if not path.is_file():
        raise ArtifactError(f"{robot.name}: no {path.name} in {robot.artifacts.folder}; "
                            "run `python -m derive`")
    return path


def require_mujoco(robot):
    """The MJCF of ``robot``, after checking that MuJoCo can be imported (ArtifactError)."""
    _mujoco()
    return mjcf_path(robot)


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise ArtifactError("the MuJoCo plant needs the optional package 'mujoco' "
                            "(pip install 'cso-codegen[mujoco]')") from None
    return mujoco


class MujocoPlant:
    """The arm of ``generated/<robot>/<robot>.mjcf.xml`` on MuJoCo, one sample at a time.

    ``coulomb=False`` sets every ``frictionloss`` to zero; ``quantize=False`` makes
    ``measure()`` return the exact q. ``solref``/``solimp`` replace the MJCF's friction
    settings (``None``: keep them; ``"mujoco"``: MuJoCo's own defaults) for studies;
    ``timestep`` replaces the MJCF's (dt must be a multiple), ``gravity=False`` drops g.
    """

    def __init__(self, robot, coulomb: bool = True, dt: float = 1e-3, quantize: bool = True,
                 solref=None, solimp=None, gravity: bool = True, timestep: float | None = None):
        mujoco = _mujoco()
        self._mj = mujoco
        self.robot = robot
        self.model = model = mujoco.MjModel.from_xml_path(str(mjcf_path(robot)))
        self.data = mujoco.MjData(model)
        self.n = n = robot.dof
        if model.nv != n or model.nu != n:
            raise ArtifactError(f"{robot.name}: the MJCF has {model.nv} joints and "
                                f"{model.nu} motors, the manifest {n}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        if timestep is not None:
            model.opt.timestep = timestep
        steps = self.dt / model.opt.timestep
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
            raise ValueError(f"dt = {dt} s is not a multiple of the MJCF time step "
                             f"{model.opt.timestep} s")
        self.steps = int(round(steps))
        self.coulomb, self.quantize = bool(coulomb), bool(quantize)
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
        if not gravity:
            model.opt.gravity[:] = 0.0
        if not coulomb:
            model.dof_frictionloss[:] = 0.0
        if solref is not None:
            model.dof_solref[:] = (0.02, 1.0) if solref == "mujoco" else solref
        if solimp is not None:
            model.dof_solimp[:] = (0.9, 0.95, 0.001, 0.5, 2.0) if solimp == "mujoco" else solimp
        joints = robot.manifest["plant"]["joints"]

        def column(key):
            return np.array([float(j[key]) for j in joints])

        self.torque_per_volt = column("torque_per_volt")
        self.voltage_limit = column("voltage_limit")
        self.coulomb_friction = model.dof_frictionloss.copy()
        self.resolution = column("encoder_resolution")
        self.lower, self.upper = column("lower"), column("upper")
        self.samples = 0
        self._torques = np.zeros(2 * n)

    q = property(lambda self: self.data.qpos.copy())
    qd = property(lambda self: self.data.qvel.copy())
    tau_joint = property(lambda self: self._torques[:self.n])
    tau_friction = property(lambda self: self._torques[self.n:])

    @property
    def t(self) -> float:
        return self.samples * self.dt

    def reset(self, q0, qd0=None) -> None:
        """Start again at rest (or at qd0) from q0."""
        mj, data = self._mj, self.data
        mj.mj_resetData(self.model, data)
        data.qpos[:] = np.asarray(q0, dtype=float).reshape(self.n)
        if qd0 is not None:
            data.qvel[:] = np.asarray(qd0, dtype=float).reshape(self.n)
        mj.mj_forward(self.model, data)
        self.samples = 0
        self._torques = np.zeros(2 * self.n)

    def saturated(self, u) -> np.ndarray:
        """Which entries of u are beyond the amplifier's limit."""
        return np.abs(u) > self.voltage_limit

    def step(self, u) -> None:
        """Advance one sample with u held (volts; MuJoCo clips to ctrlrange)."""
        mj, model, data = self._mj, self.model, self.data
        data.ctrl[:] = u
        friction = np.zeros(self.n)
        for _ in range(self.steps):
            mj.mj_step(model, data)
            friction += data.qfrc_constraint
        self._torques = np.concatenate([data.qfrc_actuator, friction / self.steps])
        self.samples += 1

    def measure(self) -> np.ndarray:
        """Encoder reading of q: the nearest multiple of the encoder resolution (rad or m
        per count)."""
        q = self.data.qpos.copy()
        if not self.quantize:
            return q
        return np.rint(q / self.resolution) * self.resolution


def creep_speed(robot, load: float = 0.5, seconds: float = 0.5, **settings) -> np.ndarray:
    """|q̇| of each joint after ``seconds`` from rest under ``load`` · f_c of motor torque,
    without gravity: zero for exact stick-slip, the creep of a soft friction model."""
    plant = MujocoPlant(robot, quantize=False, gravity=False, **settings)
    plant.reset(mid_range(robot))
    u = load * plant.coulomb_friction / plant.torque_per_volt
    for _ in range(int(round(seconds / plant.dt))):
        plant.step(u)
    return np.abs(plant.qd)


def mid_range(robot) -> np.ndarray:
    """A configuration inside the limits (their middle, 0 for unlimited joints)."""
    lower, upper = (np.array([j[k] for j in robot.manifest["plant"]["joints"]], float)
                    for k in ("lower", "upper"))
    finite = np.isfinite(lower) & np.isfinite(upper)
    return np.where(finite, (np.where(finite, lower, 0) + np.where(finite, upper, 0)) / 2, 0.0)


# --- the two plants side by side ---------------------------------------------------------

PLANTS = ("native", "mujoco", "both")
MUJOCO_SUFFIX = "_mujoco"


def experiment_mujoco_plant(experiment, robot) -> MujocoPlant:
    """`MujocoPlant` with ``experiment``'s Coulomb switch, sample period and encoder."""
    return MujocoPlant(robot, coulomb=experiment.coulomb, dt=experiment.sample_period,
                       quantize=experiment.quantize)


def run_on_mujoco(experiment, variant, robot, gains):
    """``variant`` of ``experiment`` closed on `MujocoPlant`; the result's variant is
    renamed ``<name>_mujoco`` (labelled "…, MuJoCo plant") to sit beside the native one."""
    from dataclasses import replace

    from .run import run_experiment

    result = run_experiment(experiment, variant, robot=robot, gains=gains,
                            plant=experiment_mujoco_plant(experiment, robot))
    result.variant = replace(variant, name=variant.name + MUJOCO_SUFFIX)
    return result
