"""The simulated robot: model (1) plus what model (1) leaves out — amplifiers, Coulomb
friction, encoders — with every number from ``manifest["plant"]``.

One sample of length T under a held input u (zero-order hold), split into ``substeps``
sub-steps of h = T / substeps. Per sub-step:

1. the smooth dynamics H q̈ + C q̇ + D q̇ + g = τ_u (the generated ``forward_dynamics``:
   links, rotor inertia, Coriolis, gravity, viscous D) advance by one classical RK4 step,
   τ_u = torque_per_volt · sat(u, ±voltage_limit): (q, q̇) → (q*, v*);
2. Coulomb friction, exact stick-slip by time stepping: over the sub-step the friction
   torque τ_f is constant and chosen implicitly from the end velocity v⁺ = v* + h H⁻¹ τ_f,
   with τ_f,i = −f_c,i sign(v⁺_i) when joint i slides and |τ_f,i| ≤ f_c,i when it sticks
   (v⁺_i = 0 exactly). That v⁺ is the unique minimiser of
   ½ (v − v*)ᵀ H(q*) (v − v*) + h Σ f_c,i |v_i|, found by cyclic coordinate descent
   (soft thresholding, ``friction_sweeps`` sweeps, converges linearly for H ≻ 0);
3. a constant torque over the sub-step moves the position by half its velocity change:
   q⁺ = q* + (h/2)(v⁺ − v*); a joint at rest at both ends of the sub-step (stuck all
   along) keeps its position exactly, so a stuck joint never creeps.

Why not f_c tanh(q̇/v_s): explicit RK4 at h = 0.1 ms is stable only for v_s ≳ 5e-3 rad/s
on this arm (at v_s = 0.01 rad/s the stiffest mode of H⁻¹ diag(f_c/v_s), mostly the
wrist, is 1.4e4 1/s: h λ = 1.4 of RK4's 2.8), and at such a v_s a "stuck" joint creeps
at v_s · atanh(τ/f_c) — millimetres per second at the tool under the torques that hold
the arm — so breakaway and sticking, the effects an integral action has to fight, would
be washed out. The implicit step has no stiffness
limit and sticks exactly; static and kinetic friction are equal (no Stribeck effect).

``measure()`` returns q quantised to the encoder resolution 2π / encoder_counts (nearest
count, encoder zero at q = 0); the controller sees nothing else.

The sample map (all sub-steps, all three parts) is one CasADi graph built from the
serialized ``forward_dynamics`` and ``inertia`` of ``generated/<robot>/functions.casadi``,
so a sample costs one call. When the robot runs on its compiled backend (a C compiler is
there), the graph is turned into C by CasADi and compiled once into the same cache as the
robot's library. At 10 sub-steps a sample then costs about 8 µs from Python, of which
6.4 µs is the C itself: 40 forward-dynamics evaluations (9 sin/cos each) and 10
stick-slip solves. Otherwise CasADi's virtual machine evaluates it, about 90 µs a
sample. Both give the same numbers. `graph` is the same graph for other engines
(runtime/closed_loop.py inlines it into the compiled closed loop).

Sub-step convergence on the paper's experiment (16 s, the shipped gains, Coulomb and
quantisation on; measured with runtime/closed_loop.py, which gives the Python loop's
numbers bit for bit). The reference is 40 sub-steps. "Series" is the largest deviation
of the tracking-error series x − x_d over the run from the reference's. The other
columns are the run's metrics:

    sub-   series max|Δe|   max |e| after 2 s   RMS e               in band  TV u
    steps  [mm   mm   °]    [mm   mm    °]      [mm   mm    °]      [%]      [V/s]
     1     0.55 1.17 0.23   0.399 0.781 0.226   0.405 0.957 0.171   96.713   2.98 3.16 2.58
     2     0.40 0.90 0.21   0.402 0.779 0.192   0.405 0.959 0.169   96.706   2.96 3.13 2.56
     5     0.40 1.10 0.16   0.394 0.774 0.177   0.402 0.948 0.166   96.706   2.91 3.21 2.61
    10     0.42 0.92 0.18   0.403 0.778 0.184   0.411 0.972 0.169   96.706   3.10 2.91 2.60
    20     0.39 0.92 0.21   0.397 0.785 0.216   0.402 0.954 0.172   96.706   2.94 3.23 2.61
    40     0    0    0      0.398 0.779 0.180   0.403 0.951 0.166   96.706   2.96 3.16 2.61

One sample: each sample is restarted from the 40-sub-step state and input, and the
state one sample later is compared with the reference's. The table gives the largest
|Δq| in encoder counts, and in how many of the 16,000 samples the encoder reading
differs:

    sub-   max |Δq| [counts]       readings
    steps  q1      q2      q3      off
     1     0.045   0.19    0.10    1215
     2     0.011   0.047   0.071    729
     5     0.0024  0.0074  0.026    263
    10     5e-4    0.0018  0.0115   113
    20     9e-5    3e-4    0.0039    40

The series do not converge as the sub-steps grow, and that is the loop, not the plant.
The closed loop amplifies any difference: encoder counts flip, joints stick or slip,
sign(s_1) switches. Moving x(0) by 1e-12 m, at 10 sub-steps, changes the series by up
to 0.37 mm, 0.57 mm and 0.18°. It changes the metrics by up to:
- max after 2 s: 0.002 mm, 0.05°;
- RMS: 0.004 mm, 0.005°;
- in band: 0 %;
- TV: 0.06 V/s.

Against 40 sub-steps, every count from 1 to 20 gives the same metrics to:
- max after 2 s: 0.006 mm, 0.05°;
- RMS: 0.021 mm, 0.006°;
- in band: one sample (0.007 %, at 1 sub-step only);
- TV: 0.25 V/s (8 %).
There is no trend with the count: 10 is no closer to 40 than 2 or 5 are. Per sample
the plant does converge. The position error falls 2.3–5× per doubling, the velocity
error 2–3× (the friction torque is held over a sub-step). The shipped default stays
at 10: its one-sample error is 0.012 counts on the wrist. One sub-step gives a
0.2-count error and an encoder reading off the reference 1,215 times in 16 s. The
firmware demo mirrors the same setting.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .artifacts import ArtifactError
from .compiled import CompiledCasadi

_GRAPHS: dict[tuple, ca.Function] = {}
_COMPILED: dict[str, CompiledCasadi] = {}


def serialized_function(robot, name: str) -> ca.Function:
    """The CasADi Function ``name`` of ``robot``, from its serialization."""
    fn = robot.functions[name]
    if getattr(fn, "backend", "") == "serialized":
        return fn.function
    symbol = robot.artifacts.function(name)["symbol"]
    reader = ca.FileDeserializer(str(robot.artifacts.path("functions.casadi")))
    for candidate in reader.unpack():
        if candidate.name() == symbol:
            return candidate
    raise ArtifactError(f"{robot.name}: {symbol} not in functions.casadi")


def coulomb_velocity(H, v_star, bound, sweeps: int):
    """End velocity v⁺ = argmin ½ (v − v*)ᵀ H (v − v*) + Σ bound_i |v_i| (bound = h f_c).

    Cyclic coordinate descent from v*; works on CasADi SX (graph building) and on numbers
    (``casadi.DM`` or numpy, for tests). Each coordinate step is a soft threshold:
    v_i ← a − clip(a, −bound_i/H_ii, bound_i/H_ii), a = v*_i − Σ_{j≠i} H_ij (v_j − v*_j)/H_ii.
    """
    n = v_star.shape[0]
    v = [v_star[i] for i in range(n)]
    for _ in range(sweeps):
        for i in range(n):
            coupling = 0
            for j in range(n):
                if j != i:
                    coupling = coupling + H[i, j] * (v[j] - v_star[j])
            a = v_star[i] - coupling / H[i, i]
            threshold = bound[i] / H[i, i]
            v[i] = a - ca.fmin(ca.fmax(a, -threshold), threshold)
    return ca.vertcat(*v)


def _sample_graph(robot, dt: float, substeps: int, sweeps: int) -> ca.Function:
    """CasADi Function (x = [q; q̇], u, p = [tpv; u_max; f_c]) -> (x⁺, [τ_u; mean τ_f]).

    Inputs and outputs are packed so that a sample costs one call with three arguments.
    """
    key = (str(robot.artifacts.folder), robot.manifest["description"]["sha256"], dt,
           substeps, sweeps)
    if key in _GRAPHS:
        return _GRAPHS[key]
    n = robot.dof
    forward_dynamics = serialized_function(robot, "forward_dynamics")
    inertia = serialized_function(robot, "inertia")
    x, u, p = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n), ca.SX.sym("p", 3 * n)
    tpv, u_max, f_c = p[:n], p[n:2 * n], p[2 * n:]
    tau_u = tpv * ca.fmin(ca.fmax(u, -u_max), u_max)
    h = dt / substeps

    def accel(q_, v_):
        return forward_dynamics(q_, v_, tau_u)

    Q, V = x[:n], x[n:]
    friction_impulse = ca.SX.zeros(n)
    for _ in range(substeps):
        k1q, k1v = V, accel(Q, V)
        k2q, k2v = V + h / 2 * k1v, accel(Q + h / 2 * k1q, V + h / 2 * k1v)
        k3q, k3v = V + h / 2 * k2v, accel(Q + h / 2 * k2q, V + h / 2 * k2v)
        k4q, k4v = V + h * k3v, accel(Q + h * k3q, V + h * k3v)
        Q_star = Q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        V_star = V + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        H = inertia(Q_star)
        V_next = coulomb_velocity(H, V_star, h * f_c, sweeps)
        # A joint at rest at both ends of the sub-step stuck throughout: it keeps q.
        stuck = ca.logic_and(V == 0, V_next == 0)
        Q = ca.if_else(stuck, Q, Q_star + h / 2 * (V_next - V_star))
        friction_impulse = friction_impulse + ca.mtimes(H, V_next - V_star)
        V = V_next
    fn = ca.Function(f"{robot.name}_plant_sample", [x, u, p],
                     [ca.vertcat(Q, V), ca.vertcat(tau_u, friction_impulse / dt)],
                     ["x", "u", "p"], ["x_next", "torques"], {"cse": True})
    _GRAPHS[key] = fn
    return fn


class _VirtualMachineMap:
    """The sample map evaluated by CasADi's virtual machine."""

    def __init__(self, fn: ca.Function):
        self.fn = fn

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray):
        x_next, torques = self.fn.call([ca.DM(x), ca.DM(u), ca.DM(p)])
        return x_next.full().ravel(), torques.full().ravel()


class _CompiledMap:
    """The sample map as CasADi-generated C, compiled once (cached by content), via ctypes.

    Each map owns its buffers (`CompiledCasadi.bind`); the library is shared.
    """

    def __init__(self, compiled: CompiledCasadi):
        self.call = compiled.bind()
        self._x_in, self._u_in, self._p_in = self.call.inputs
        self._split = self._x_in.size

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray):
        self._x_in[:] = x
        self._u_in[:] = u
        self._p_in[:] = p
        self.call.call()
        out = self.call.output.copy()
        return out[:self._split], out[self._split:]


def sample_map(robot, dt: float, substeps: int, sweeps: int, backend: str = "auto"):
    """A callable (x = [q; q̇], u, p = [tpv; u_max; f_c]) -> (x⁺, [τ_u; mean τ_f]).

    ``backend``: "compiled" (CasADi's C of the graph, compiled), "vm" (CasADi's virtual
    machine) or "auto" (compiled when the robot itself runs compiled).
    """
    if backend not in ("auto", "compiled", "vm"):
        raise ValueError(f"plant backend must be auto, compiled or vm, got {backend!r}")
    fn = _sample_graph(robot, dt, substeps, sweeps)
    if backend == "auto":
        backend = "compiled" if robot.backend == "compiled" else "vm"
    if backend == "vm":
        return _VirtualMachineMap(fn)
    key = fn.serialize()
    if key not in _COMPILED:
        _COMPILED[key] = CompiledCasadi(fn, f"{robot.name}_plant")
    return _CompiledMap(_COMPILED[key])


class Plant:
    """The simulated arm, advanced one sample at a time under a held input u.

    ``coulomb=False`` switches Coulomb friction off (the rest of the model stays);
    ``quantize=False`` makes ``measure()`` return the exact q. Per-joint numbers
    (torque_per_volt, voltage_limit, coulomb_friction, encoder_counts) come from the
    manifest; ``coulomb_friction`` may be overridden for what-if studies.
    """

    def __init__(self, robot, coulomb: bool = True, substeps: int = 10, dt: float = 1e-3,
                 quantize: bool = True, friction_sweeps: int = 12,
                 coulomb_friction=None, backend: str = "auto"):
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        joints = robot.manifest["plant"]["joints"]
        self.robot = robot
        self.n = n = robot.dof
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.coulomb = bool(coulomb)
        self.quantize = bool(quantize)

        def column(key):
            return np.array([float(j[key]) for j in joints])

        self.torque_per_volt = column("torque_per_volt")
        self.voltage_limit = column("voltage_limit")
        nominal = column("coulomb_friction")
        if coulomb_friction is not None:
            nominal = np.broadcast_to(np.asarray(coulomb_friction, dtype=float), (n,)).copy()
            if (nominal < 0).any() or not np.isfinite(nominal).all():
                raise ValueError("coulomb_friction must be finite and >= 0")
        self.coulomb_friction = nominal
        self.resolution = 2.0 * np.pi / column("encoder_counts")
        self.lower, self.upper = column("lower"), column("upper")
        self.friction_sweeps = int(friction_sweeps)
        self._map = sample_map(robot, self.dt, self.substeps, self.friction_sweeps, backend)
        # Compiled map: step() fills its buffers itself (x and p are kept there by reset()
        # and step(); only u changes per call) and makes one fresh array per sample.
        self._call = self._map.call if isinstance(self._map, _CompiledMap) else None
        self.reset(np.zeros(n))

    @property
    def graph(self) -> ca.Function:
        """The CasADi Function of one sample: (x = [q; q̇], u, p) -> (x⁺, [τ_u; mean τ_f])."""
        return _sample_graph(self.robot, self.dt, self.substeps, self.friction_sweeps)

    @property
    def parameters(self) -> np.ndarray:
        """The ``p`` input of `graph` as set by the last `reset`: [tpv; u_max; f_c]."""
        return self._p.copy()

    @property
    def t(self) -> float:
        """Time since reset: samples taken times dt."""
        return self.samples * self.dt

    def reset(self, q0, qd0=None) -> None:
        """Start again at rest (or at qd0) from q0."""
        n = self.n
        self.q = np.array(q0, dtype=float).reshape(n)
        self.qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float).reshape(n)
        self.samples = 0
        self.tau_joint = np.zeros(n)
        self.tau_friction = np.zeros(n)
        friction = self.coulomb_friction if self.coulomb else np.zeros(n)
        self._p = np.concatenate([self.torque_per_volt, self.voltage_limit, friction])
        self._x = np.concatenate([self.q, self.qd])
        if self._call is not None:
            x_in, _, p_in = self._call.inputs
            x_in[...] = self._x
            p_in[...] = self._p

    def saturated(self, u) -> np.ndarray:
        """Per joint: does input u exceed the amplifier's ±voltage_limit?"""
        return np.abs(u) > self.voltage_limit

    def step(self, u) -> None:
        """Advance one sample with u held (volts per joint, saturated at ±voltage_limit).

        Afterwards ``tau_joint`` is the applied joint torque and ``tau_friction`` the mean
        Coulomb torque over the sample.
        """
        n = self.n
        call = self._call
        if call is None:
            self._x, torques = self._map(self._x, u, self._p)
            self.q, self.qd = self._x[:n], self._x[n:]
            self.tau_joint, self.tau_friction = torques[:n], torques[n:]
        else:
            x_in, u_in, _ = call.inputs
            u_in[...] = u
            call.call()
            out = call.output.copy()  # [x⁺; τ_u; mean τ_f]
            self._x = x = out[:2 * n]
            x_in[...] = x
            self.q, self.qd = out[:n], out[n:2 * n]
            self.tau_joint, self.tau_friction = out[2 * n:3 * n], out[3 * n:]
        self.samples += 1

    def measure(self) -> np.ndarray:
        """Encoder reading of q: the nearest multiple of 2π / encoder_counts."""
        if not self.quantize:
            return self.q.copy()
        # np.round with no decimals is np.rint (round half to even); in place: one array
        counts = self.q / self.resolution
        np.rint(counts, out=counts)
        counts *= self.resolution
        return counts
