"""The simulated robot: model (1) plus what model (1) leaves out — amplifiers, Coulomb
friction, encoders — with every number from ``manifest["plant"]``.

One sample of length T under a held input u (zero-order hold), split into ``substeps``
sub-steps of h = T / substeps (default 1: h = T). Per sub-step, from (q, q̇):

1. Coulomb friction first, exact stick-slip by time stepping. The friction torque τ_f is
   constant over the sub-step. It is chosen implicitly from the end velocity
   v⁺ = v_free + h H⁻¹ τ_f of the friction-free Euler predictor v_free = q̇ + h q̈(τ_u),
   with τ_u = torque_per_volt · sat(u, ±voltage_limit) and H = H(q):
   - a joint that slides has τ_f,i = −f_c,i sign(v⁺_i), exactly;
   - a joint that sticks has v⁺_i = 0 and the holding torque
     τ_f,i = [H (v⁺ − v_free)]_i / h, with |τ_f,i| ≤ f_c,i.

   That v⁺ is the unique minimiser of ½ (v − v_free)ᵀ H (v − v_free) + h Σ f_c,i |v_i|.
   It is found by cyclic coordinate descent: soft thresholding, ``friction_sweeps``
   sweeps; this converges linearly for H ≻ 0, but slowly where the joints are coupled
   and the wrist is light: by 0.9–0.98 per sweep on the Z1, the xArms and TALOS, where
   twelve sweeps gave the wrong stick-slip pattern in one breakaway in seven. On such
   an arm (`friction_polish`) the sweeps' pattern is then made exact: the linear solve
   of the optimality conditions for it, and up to four more patterns by block pivoting
   (`_polished`; exact to rounding in 1,200 of 1,200 breakaways drawn on those arms,
   the sweeps' own v⁺ where it is not).
2. The smooth dynamics H q̈ + C q̇ + D q̇ + g = τ_u + τ_f advance by one classical RK4
   step, using the generated ``forward_dynamics`` (links, rotor inertia, Coriolis,
   gravity, viscous D) with that constant torque.
3. A joint that sticks ends the sub-step at rest: q̇ = 0 exactly. A joint at rest at
   both ends keeps its q exactly, so a stuck joint never creeps.

**Stiff viscous friction.** Explicit RK4 is stable only for h ρ < 2.785, ρ the modes of
H⁻¹ D. The xArm6's last joint, 8e-5 kg m² under the URDF's 1 N m s/rad, has
h ρ = 12.5 at h = 1 ms: RK4 multiplies that mode by R(−12.5) ≈ 785 per sample, and
the first breakaway of the wrist overflowed to NaN within four samples. A joint whose
Gershgorin row of D^½ H⁻¹ D^½ exceeds 2 / h (`stiff_damping`) therefore has its viscous
torque taken implicitly: −D_i v⁺_i, held over the sub-step, with v⁺ the minimiser of the
objective above plus ½ h Σ D_i v_i² over those joints (backward Euler, L-stable; the
same coordinate descent). RK4 keeps the rest (h ρ ≤ 2 there). On an arm without such
a joint the numbers are bit for bit those without the branch, and on an arm where it
cannot fire (`stiff_viscous`: every shipped robot) the branch is left out of the graph.

While every joint slides, a sub-step is therefore exactly RK4 of the smooth dynamics
under a constant Coulomb torque (fourth order; tested). Only the sub-steps where a joint
sticks or breaks away are first order, as in any time-stepping scheme for friction.
H(q) at the start of the sub-step is the usual choice (Stewart–Trinkle), and it is
shared with the first RK4 stage.

**Why not f_c tanh(q̇/v_s).** Explicit RK4 at h = 0.1 ms is stable only for
v_s ≳ 5e-3 rad/s on this arm. At v_s = 0.01 rad/s the stiffest mode of
H⁻¹ diag(f_c/v_s), mostly the wrist, is 1.4e4 1/s: h λ = 1.4, of RK4's 2.8. At such
a v_s a "stuck" joint creeps at v_s · atanh(τ/f_c), which is millimetres per second at
the tool under the torques that hold the arm. Breakaway and sticking, the effects an
integral action has to fight, would be washed out. The implicit step has no stiffness
limit and sticks exactly; static and kinetic friction are equal (no Stribeck effect).

``measure()`` returns q quantised to the encoder resolution (the manifest's
``encoder_resolution``: 2π / counts rad, or 1 / counts m for a prismatic joint; nearest
count, encoder zero at q = 0). The controller sees nothing else.

**Evaluation.** The sample map (all sub-steps) is one CasADi graph built from the
serialized ``forward_dynamics`` and ``inertia`` of ``generated/<robot>/functions.casadi``,
so a sample costs one call. Their sin and cos are the plant's own arithmetic
(`plant_function`, plant_trig.py: the firmware's double routine as SX operations, within
0.77 ulp), not libm calls, so the batch's vector lanes compute them as vector operations
and a run's numbers do not depend on the platform's libm.
- When the robot runs on its compiled backend (a C compiler is there), CasADi turns the
  graph into C, compiled once into the same cache as the robot's library.
- Otherwise CasADi's virtual machine evaluates it. Both give the same numbers.
- `graph` is the same graph for other engines; runtime/loop/closed_loop.py inlines it into
  the compiled closed loop.

**Sub-steps: the paper's experiment needs one.** Reproduce with
``python -m cso_codegen.bench.plant_convergence`` (about a minute).

One sample: each of the 16,001 samples of a 40-sub-step run is restarted from that
run's state and input, and compared with the same sample at 640 sub-steps. The table
gives the largest |Δq| in encoder counts, the largest |Δq̇|, and in how many samples
the encoder reading differs:

    sub-   max |Δq| [counts]         max |Δq̇| [rad/s]              readings
    steps  q1      q2      q3        q1       q2       q3           off
     1     0.046   0.19    0.046     9.8e-6   1.5e-4   8.2e-4        2
     2     0.011   0.048   0.013     3.9e-6   7.9e-5   3.3e-4        2
     5     0.0024  0.0075  0.0033    6.7e-7   3.1e-5   4.0e-5        0
    10     5e-4    0.0020  7e-4      3.3e-7   1.5e-5   4.0e-5        0

- Without Coulomb friction, one sub-step against 40 gives at most 1.3e-4 counts and
  5e-7 rad/s: RK4 at h = 1 ms is not what limits the plant.
- The largest errors come from the few sub-steps in which a joint sticks or breaks
  away.
- The friction-after-RK4 splitting this plant used before (RK4 without friction, then
  an implicit impulse) had, against the same reference, 175 readings off at 10
  sub-steps and 1,282 at one. Its error was first order in every sub-step with a
  sliding joint.

The experiment's metrics at each count are the same to within the loop's own noise.
Moving x(0) by 1e-12 m already changes the metrics by up to 0.002 mm and 0.05°
(max after 2 s), and the series by 0.4 mm, because encoder counts flip, joints stick
or slip, and sign(s₁) switches:

    sub-   max |e| after 2 s   RMS e               in band  TV u
    steps  [mm   mm    °]      [mm   mm    °]      [%]      [V/s]
     1     0.401 0.787 0.192   0.405 0.954 0.167   96.706   2.98 3.12 2.60
     2     0.401 0.779 0.193   0.403 0.950 0.167   96.706   2.94 3.22 2.62
     5     0.396 0.780 0.216   0.405 0.958 0.173   96.706   2.98 3.18 2.62
    10     0.394 0.789 0.208   0.402 0.953 0.172   96.706   2.94 3.26 2.62
    40     0.408 0.784 0.189   0.407 0.962 0.172   96.706   3.02 3.13 2.65

The firmware demo (the paper's arm's, templates/firmware_plant.c.j2) mirrors the same
scheme and setting; it has no implicit-damping branch, which cannot fire on that arm.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..load.artifacts import ArtifactError
from ..load.compiled import CompiledCasadi
from .plant_division import literal, shared_reciprocals
from .plant_trig import own_trig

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


_OWN_TRIG: dict[tuple, ca.Function] = {}


def plant_function(robot, name: str) -> ca.Function:
    """`serialized_function` with its sin and cos in the plant's own arithmetic
    (plant_trig.py: no libm call, the same bits in CasADi's C, its virtual machine and
    the batch's lanes); built once per artifacts and name."""
    key = (robot.artifacts.content, name)
    if key not in _OWN_TRIG:
        _OWN_TRIG[key] = own_trig(serialized_function(robot, name))
    return _OWN_TRIG[key]


#: block-pivoting rounds of `_polished`: patterns tried after the sweeps'
POLISH_ROUNDS = 5


def coulomb_velocity(H, v_star, bound, sweeps: int, damping=None, polish: bool = False):
    """End velocity v⁺ = argmin ½ (v − v*)ᵀ H (v − v*) + ½ Σ damping_i v_i² + Σ bound_i |v_i|
    (bound = h f_c; damping = h D_s, the viscous friction taken implicitly, or none).
    ``polish``: then solve exactly for the stick-slip pattern the sweeps found
    (`_polished`).

    Cyclic coordinate descent from v*; works on CasADi SX (graph building) and on numbers
    (``casadi.DM`` or numpy, for tests). Each coordinate step is a soft threshold:
    v_i ← (a − clip(a, −bound_i/H_ii, bound_i/H_ii)) H_ii / (H_ii + damping_i),
    a = v*_i − Σ_{j≠i} H_ij (v_j − v*_j)/H_ii. With damping_i = 0 the factor is
    H_ii / H_ii = 1 exactly, so the numbers are those without the damping term.
    """
    n = v_star.shape[0]
    v = [v_star[i] for i in range(n)]
    inverse = [1 / H[i, i] for i in range(n)]
    threshold = [bound[i] * inverse[i] for i in range(n)]
    shrink = None if damping is None else [H[i, i] / (H[i, i] + damping[i]) for i in range(n)]
    for _ in range(sweeps):
        for i in range(n):
            coupling = 0
            for j in range(n):
                if j != i:
                    coupling = coupling + H[i, j] * (v[j] - v_star[j])
            a = v_star[i] - coupling * inverse[i]
            v[i] = _soft_threshold(a, threshold[i])
            if shrink is not None:
                v[i] = v[i] * shrink[i]
    v = ca.vertcat(*v)
    return _polished(H, v_star, bound, damping, v) if polish else v


def _polished(H, v_star, bound, damping, v, rounds: int = POLISH_ROUNDS):
    """The exact minimiser, from the stick-slip pattern of the sweeps' v by block
    pivoting; v itself where ``rounds`` patterns do not give it.

    A pattern (s_i = 0 sticks, ±1 slides) makes the optimality conditions linear: on the
    sliding rows [H (x − v*)]_i + damping_i x_i = −bound_i s_i, and x_i = 0 on
    the sticking ones: one solve with A = P (H + diag damping) P + (I − P),
    P = diag(s ≠ 0). x is the minimiser exactly when its pattern is s (sign x_i = s_i
    where sliding) and each sticking joint's holding impulse f_i = [H (v* − x)]_i stays
    within ±bound_i. Otherwise the next pattern sticks the sliding joints whose x_i
    has the wrong sign and slides the sticking joints whose |f_i| is over the bound, in
    the direction of f_i. Coordinate descent contracts per sweep by the spectral radius
    of its iteration matrix, 0.9–0.98 on the published arms with light wrists
    (`friction_polish`): twelve sweeps leave errors of a few per cent there, and the
    wrong pattern in one breakaway in seven; the pattern comes long before the numbers.
    """
    n = v.shape[0]
    M = H if damping is None else H + ca.diag(damping)
    s = ca.sign(v)
    tried = []
    for _ in range(rounds):
        slide = ca.fabs(s)
        A = M * ca.mtimes(slide, slide.T) + ca.diag(1 - slide)
        x = slide * ca.solve(A, slide * (ca.mtimes(H, v_star) - bound * s))
        holding = ca.mtimes(H, v_star - x)
        over = ca.fabs(holding) > bound * (1 + 1e-9)
        ok = ca.if_else(slide, ca.sign(x) == s, 1 - over)
        consistent = ok[0]
        for i in range(1, n):
            consistent = ca.logic_and(consistent, ok[i])
        tried.append((consistent, x))
        s = ca.if_else(slide, ca.if_else(ca.sign(x) == s, s, 0),
                       ca.if_else(over, ca.sign(holding), 0))
    result = v
    for consistent, x in reversed(tried):
        result = ca.if_else(consistent, x, result)
    return result


def _soft_threshold(a, t):
    """a − clip(a, −t, t) for t ≥ 0: a − t above t, a + t below −t, else 0 (same bits).

    Written with comparisons rather than fmin/fmax: CasADi's C calls libm for those (a
    call each), and the comparisons print as inline conditional expressions.
    """
    return ca.if_else(a > t, a - t, 0) + ca.if_else(a < -t, a + t, 0)


def sample_expressions(forward_dynamics, inertia, x, u, p, dt: float, substeps: int,
                       sweeps: int, viscous=None, polish: bool = False):
    """One sample as SX: (x⁺, [τ_u; mean τ_f]) from x = [q; q̇], u and p = [tpv; u_max; f_c].

    ``forward_dynamics(q, q̇, τ)`` and ``inertia(q)`` are the plant's: the robot's own
    (`_sample_graph`) or a perturbed plant's (runtime/loop/batch.py: payload, viscous friction).
    ``viscous``: the diagonal D of the viscous friction inside ``forward_dynamics``; with
    it, a joint whose damping explicit RK4 cannot resolve is damped implicitly
    (`stiff_damping`); without it, every viscous term stays in RK4. ``polish``: the
    Coulomb step is solved exactly after its sweeps (`_polished`, `friction_polish`).
    """
    n = x.shape[0] // 2
    tpv, u_max, f_c = p[:n], p[n:2 * n], p[2 * n:]
    tau_u = tpv * ca.fmin(ca.fmax(u, -u_max), u_max)
    h = dt / substeps

    def rk4(Q, V, tau, D_s, V_plus):
        def accel(q_, v_):
            if D_s is None:
                return forward_dynamics(q_, v_, tau)
            # D_s ∘ v_ cancels the stiff joints' own damping in forward_dynamics; their
            # viscous torque is the implicit −D_s ∘ v⁺, held over the sub-step
            return forward_dynamics(q_, v_, tau + D_s * (v_ - V_plus))
        k1q, k1v = V, accel(Q, V)
        k2q, k2v = V + h / 2 * k1v, accel(Q + h / 2 * k1q, V + h / 2 * k1v)
        k3q, k3v = V + h / 2 * k2v, accel(Q + h / 2 * k2q, V + h / 2 * k2v)
        k4q, k4v = V + h * k3v, accel(Q + h * k3q, V + h * k3v)
        return (Q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
                V + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))

    Q, V = x[:n], x[n:]
    friction_impulse = ca.SX.zeros(n)
    for _ in range(substeps):
        # Friction first: stick or slip from the friction-free Euler predictor V_free.
        H = inertia(Q)
        if viscous is None:
            D_s, tau_pred, damping = None, tau_u, None
        else:
            D_s = stiff_damping(H, viscous, h)
            tau_pred, damping = tau_u + D_s * V, h * D_s
        V_free = V + h * forward_dynamics(Q, V, tau_pred)
        V_plus = coulomb_velocity(H, V_free, h * f_c, sweeps, damping, polish)
        sticks = V_plus == 0
        holding = ca.mtimes(H, V_plus - V_free) / h
        tau_f = ca.if_else(sticks, holding, -f_c * ca.sign(V_plus))
        # Then the smooth dynamics under the constant torque τ_u + τ_f.
        Q_rk, V_rk = rk4(Q, V, tau_u + tau_f, D_s, V_plus)
        # A joint at rest at both ends of the sub-step stuck throughout: it keeps q.
        Q = ca.if_else(ca.logic_and(V == 0, sticks), Q, Q_rk)
        V = ca.if_else(sticks, 0, V_rk)
        friction_impulse = friction_impulse + h * tau_f
    return ca.vertcat(Q, V), ca.vertcat(tau_u, friction_impulse / dt)


#: h ρ above which a joint's viscous friction is taken implicitly: RK4's decay factor
#: R(−hρ) = 1 − hρ + (hρ)²/2 − (hρ)³/6 + (hρ)⁴/24 equals backward Euler's 1/(1 + hρ) at
#: hρ = 2 (both 1/3) and is the worse of the two beyond, up to RK4's limit 2.785
STIFF_STEP = 2.0


def stiff_damping(H, viscous, h: float):
    """D_s: the viscous friction D of the joints that explicit RK4 cannot resolve, 0 for
    the others (SX or numbers).

    The viscous modes are the eigenvalues ρ of H⁻¹ D, those of the symmetric
    S = D^½ H⁻¹ D^½. Joint i is stiff when its Gershgorin row h Σ_j |S_ij| exceeds
    ``STIFF_STEP``; the joints left in RK4 then have h ρ ≤ 2 (Gershgorin on the principal
    block of S that they form), so RK4 stays stable and no worse than implicit damping.
    """
    n = H.shape[0]
    H_inv = ca.solve(H, ca.SX.eye(n)) if isinstance(H, ca.SX) else ca.inv(ca.DM(H))
    root = ca.sqrt(viscous)
    row = h * ca.mtimes(ca.fabs(H_inv * ca.mtimes(root, root.T)), ca.DM.ones(n, 1))
    return ca.if_else(row > STIFF_STEP, viscous, 0)


def stiff_viscous(robot, h: float, margin: float = 4.0, poses: int = 64):
    """The robot's viscous friction D (``casadi.DM``) when the implicit-damping branch of
    `sample_expressions` may ever fire at sub-step h, else None (leave it out: the same
    numbers, a smaller graph).

    It may fire when, at one of ``poses`` configurations drawn in the joint limits (fixed
    seed), some Gershgorin row of `stiff_damping` comes within ``margin`` of
    ``STIFF_STEP``: 4 covers the batch's friction ×2 (D doubled) with another factor 2
    for the poses not drawn. On every shipped robot the largest row is below 0.3.
    """
    D = np.array([float(j["viscous_friction"]) for j in robot.manifest["plant"]["joints"]])
    if not D.any():
        return None
    joints = robot.manifest["plant"]["joints"]
    low = np.clip([float(j["lower"]) for j in joints], -np.pi, np.pi)
    high = np.clip([float(j["upper"]) for j in joints], -np.pi, np.pi)
    root = np.sqrt(np.outer(D, D))
    for q in np.random.default_rng(0).uniform(low, high, (poses, D.size)):
        H_inv = np.linalg.inv(np.asarray(robot.inertia(q), dtype=float))
        if h * (np.abs(H_inv) * root).sum(axis=1).max() > STIFF_STEP / margin:
            return ca.DM(D)
    return None


#: the share of the first step's error that coordinate descent may leave after its
#: sweeps before the plant polishes the Coulomb step (`friction_polish`)
SWEEP_RESIDUAL = 1e-3


def friction_polish(robot, sweeps: int, poses: int = 64) -> bool:
    """Does ``robot`` need the exact Coulomb step (`_polished`) after ``sweeps`` sweeps?

    Yes when the manifest gives it Coulomb friction and, at one of ``poses``
    configurations in the joint limits (fixed seed), coordinate descent's contraction
    per sweep (the spectral radius of −(L + D)⁻¹ U, H = L + D + U) raised to ``sweeps``
    exceeds ``SWEEP_RESIDUAL``. The A465's 0.49 gives 1.8e-4 at twelve sweeps (no: its
    graph and numbers stay as they were); the Z1's 0.95, the xArms' 0.90 and 0.98 and
    TALOS's 0.91 leave a third to three quarters of the error (yes). A friction
    override (`Plant(coulomb_friction=...)`) on an arm whose manifest has none keeps the
    sweeps alone.
    """
    joints = robot.manifest["plant"]["joints"]
    if not any(float(j["coulomb_friction"]) > 0 for j in joints):
        return False
    low = np.clip([float(j["lower"]) for j in joints], -np.pi, np.pi)
    high = np.clip([float(j["upper"]) for j in joints], -np.pi, np.pi)
    for q in np.random.default_rng(0).uniform(low, high, (poses, len(joints))):
        H = np.asarray(robot.inertia(q), dtype=float)
        rate = np.abs(np.linalg.eigvals(np.linalg.solve(np.tril(H), np.triu(H, 1)))).max()
        if rate ** sweeps > SWEEP_RESIDUAL:
            return True
    return False


def _sample_graph(robot, dt: float, substeps: int, sweeps: int) -> ca.Function:
    """CasADi Function (x = [q; q̇], u, p = [tpv; u_max; f_c]) -> (x⁺, [τ_u; mean τ_f]).

    Inputs and outputs are packed so that a sample costs one call with three arguments.
    """
    key = (robot.artifacts.content, dt, substeps, sweeps)  # the artifacts' content
    if key in _GRAPHS:
        return _GRAPHS[key]
    n = robot.dof
    forward_dynamics = plant_function(robot, "forward_dynamics")
    inertia = plant_function(robot, "inertia")
    x, u, p = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n), ca.SX.sym("p", 3 * n)
    x_next, torques = sample_expressions(forward_dynamics, inertia, x, u, p, dt, substeps,
                                         sweeps, stiff_viscous(robot, dt / substeps),
                                         friction_polish(robot, sweeps))
    fn = shared_reciprocals(ca.Function(f"{robot.name}_plant_sample", [x, u, p],
                                        [x_next, torques], ["x", "u", "p"],
                                        ["x_next", "torques"], {"cse": True}))
    _GRAPHS[key] = fn
    return fn


def encoder_reading(q, resolution):
    """Q(q) = rint(q / resolution) · resolution, as `Plant.measure`, from floor and copysign.

    With a = |y|, r = ⌊a⌋ and d = a − r (exact for a ≥ 0): a rounds to r + 1 when
    d > ½, to the even one of r, r + 1 when d = ½ (r odd: r + 1), else to r; copysign
    restores the sign (rint(−0.3) = −0).
    """
    y = q / resolution
    a = ca.fabs(y)
    r = ca.floor(a)
    d = a - r
    odd = r - 2 * ca.floor(r / 2)
    return ca.copysign(r + (d > 0.5) + (d == 0.5) * odd, y) * resolution


class _VirtualMachineMap:
    """The sample map evaluated by CasADi's virtual machine."""

    def __init__(self, fn: ca.Function):
        self.fn = fn

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray):
        x_next, torques = self.fn.call([ca.DM(x), ca.DM(u), ca.DM(p)])
        return x_next.full().ravel(), torques.full().ravel()


def _measuring_graph(fn: ca.Function, n: int) -> ca.Function:
    """``fn`` with the encoder reading of q⁺ as a third output and the resolution as a
    fourth input: (x, u, p, resolution) -> (x⁺, torques, Q(q⁺))."""
    x, u, p = (ca.SX.sym(name, fn.numel_in(k)) for k, name in enumerate("xup"))
    resolution = ca.SX.sym("resolution", n)
    with literal():  # the plant's a·(1/d) kept (plant_division.py)
        x_next, torques = fn(x, u, p)
    reading = encoder_reading(x_next[:n], resolution)
    with literal():
        return ca.Function(f"{fn.name()}_measured", [x, u, p, resolution],
                           [x_next, torques, reading], ["x", "u", "p", "resolution"],
                           ["x_next", "torques", "q_measured"], {"cse": True})


class _CompiledMap:
    """The sample map as CasADi-generated C (`_measuring_graph`), compiled once (cached
    by content), via ctypes. Each map owns its buffers (`CompiledCasadi.bind`); the
    library is shared.
    """

    def __init__(self, compiled: CompiledCasadi):
        self.call = compiled.bind()
        self._x_in, self._u_in, self._p_in, self._resolution_in = self.call.inputs
        self._split = self._x_in.size

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray):
        self._x_in[:] = x
        self._u_in[:] = u
        self._p_in[:] = p
        self.call.call()
        out = self.call.output.copy()
        return out[:self._split], out[self._split:2 * self._split]  # x⁺, [τ_u; mean τ_f]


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
        _COMPILED[key] = CompiledCasadi(_measuring_graph(fn, robot.dof), f"{robot.name}_plant")
    return _CompiledMap(_COMPILED[key])


POSE_CHUNK = 512  # states per call of the compiled pose map


def plant_pose(robot, q: np.ndarray, backend: str = "auto") -> np.ndarray:
    """x = f(q) of every row of ``q`` (samples, n): the simulated robot's pose, in the
    plant's arithmetic (`plant_function` of ``fk``), so that the tracking error of a run is
    the same bits on every engine (the batch's C reduces f(q) − x_d with the same graph).
    ``backend`` as `sample_map`: compiled in chunks of `POSE_CHUNK` states, or CasADi's
    virtual machine."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    fk = plant_function(robot, "fk")
    count = q.shape[0]
    if backend == "auto":
        backend = "compiled" if robot.backend == "compiled" else "vm"
    if count == 0:
        return np.zeros((0, fk.nnz_out(0)))
    if backend == "vm":
        return np.asarray(fk.map(count)(q.T)).T.reshape(count, -1)
    key = ("pose", robot.artifacts.content)
    if key not in _COMPILED:
        _COMPILED[key] = CompiledCasadi(fk.map(POSE_CHUNK), f"{robot.name}_plant_pose")
    call = _COMPILED[key].bind()
    padded = np.zeros((-(-count // POSE_CHUNK) * POSE_CHUNK, q.shape[1]))  # whole chunks
    padded[:count] = q
    out = np.empty((padded.shape[0], fk.nnz_out(0)))
    for lo in range(0, padded.shape[0], POSE_CHUNK):
        call.inputs[0][:] = padded[lo:lo + POSE_CHUNK].ravel()  # (n, chunk) column-major
        call.call()
        out[lo:lo + POSE_CHUNK] = call.output.reshape(POSE_CHUNK, -1)
    return out[:count]


class Plant:
    """The simulated arm, advanced one sample at a time under a held input u.

    ``coulomb=False`` switches Coulomb friction off (the rest of the model stays);
    ``quantize=False`` makes ``measure()`` return the exact q. Per-joint numbers
    (torque_per_volt, voltage_limit, coulomb_friction, encoder_resolution) come from the
    manifest; ``coulomb_friction`` may be overridden for what-if studies.

    ``q``, ``qd`` (the state), ``tau_joint`` (the applied joint torque) and
    ``tau_friction`` (the mean Coulomb torque over the last sample) are read-only.
    """

    def __init__(self, robot, coulomb: bool = True, substeps: int = 1, dt: float = 1e-3,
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
        self.resolution = column("encoder_resolution")
        self.lower, self.upper = column("lower"), column("upper")
        self.friction_sweeps = int(friction_sweeps)
        self._map = sample_map(robot, self.dt, self.substeps, self.friction_sweeps, backend)
        # Compiled map: step() fills its buffers itself (x, p and the resolution are kept
        # there by reset() and step(); only u changes per call) and makes one fresh array
        # per sample, [x⁺; τ_u; mean τ_f; Q(q⁺)], which q, qd, … and measure() read.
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

    q = property(lambda self: self._x[:self.n])
    qd = property(lambda self: self._x[self.n:])
    tau_joint = property(lambda self: self._torques[:self.n])
    tau_friction = property(lambda self: self._torques[self.n:2 * self.n])

    def reset(self, q0, qd0=None) -> None:
        """Start again at rest (or at qd0) from q0."""
        n = self.n
        q = np.array(q0, dtype=float).reshape(n)
        qd = np.zeros(n) if qd0 is None else np.array(qd0, dtype=float).reshape(n)
        self.samples = 0
        self._torques = np.zeros(2 * n)
        self._reading = None  # Q(q), when the compiled map has computed it
        friction = self.coulomb_friction if self.coulomb else np.zeros(n)
        self._p = np.concatenate([self.torque_per_volt, self.voltage_limit, friction])
        self._x = np.concatenate([q, qd])
        if self._call is not None:
            x_in, _, p_in, resolution_in = self._call.inputs
            x_in[...] = self._x
            p_in[...] = self._p
            resolution_in[...] = self.resolution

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
            self._x, self._torques = self._map(self._x, u, self._p)
        else:
            x_in, u_in = call.inputs[:2]
            u_in[...] = u
            call.call()
            out = call.output.copy()  # [x⁺; τ_u; mean τ_f; Q(q⁺)]
            self._x = x = out[:2 * n]
            self._torques = out[2 * n:4 * n]
            self._reading = out[4 * n:]
            x_in[...] = x
        self.samples += 1

    def measure(self) -> np.ndarray:
        """Encoder reading of q: the nearest multiple of the encoder resolution (rad or m
        per count)."""
        if not self.quantize:
            return self.q.copy()
        if self._reading is not None:
            return self._reading.copy()
        # np.round with no decimals is np.rint (round half to even); in place: one array
        counts = self.q / self.resolution
        np.rint(counts, out=counts)
        counts *= self.resolution
        return counts
