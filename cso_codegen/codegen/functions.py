"""The CasADi function set of one robot (the artifact contract of docs/DESIGN.md).

Every function takes dense column vectors and returns dense matrices (column-major, as
CasADi stores them); the spec table below is the single source of the names, shapes,
units and meanings that the header, the manifest and the runtime loader all print.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from derive.model import RobotModel
from derive.task import task_of

from ..runtime.load.rebuild import rebuild
from .bridge import SxConverter
from .householder import conditioning as householder_conditioning
from .householder import householder_qr


@dataclass(frozen=True)
class Port:
    """One input or output: name, shape, unit text and meaning."""

    name: str
    rows: int
    cols: int
    unit: str
    meaning: str

    @property
    def size(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class FunctionSpec:
    name: str
    doc: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]


def task_units(desc) -> str:
    """The unit of each task coordinate (derive.task), as "[m, m, rad]"."""
    return "[" + ", ".join(task_of(desc.task).units(desc.joints)) + "]"


def _ports(n: int, tu: str) -> dict[str, Port]:
    return {
        "q": Port("q", n, 1, "rad", "joint positions"),
        "qd": Port("qd", n, 1, "rad/s", "joint velocities"),
        "qdd": Port("qdd", n, 1, "rad/s^2", "joint accelerations"),
        "tau": Port("tau", n, 1, "N m", "joint torques"),
        "x": Port("x", n, 1, tu, "task coordinates x = f(q)"),
        "J": Port("J", n, n, f"rows {tu} per rad", "analytical Jacobian"),
        "J_dot": Port("J_dot", n, n, f"rows {tu} per rad s", "time derivative of J"),
        "J_inv": Port("J_inv", n, n, f"rad per {tu} (columns)", "inverse analytical Jacobian"),
        "J_inv_dot": Port("J_inv_dot", n, n, f"rad per {tu} s (columns)",
                          "time derivative of J^-1 = -J^-1 J_dot J^-1"),
        "H": Port("H", n, n, "kg m^2", "joint-space inertia matrix (links + rotors)"),
        "C": Port("C", n, n, "kg m^2/s", "Coriolis matrix (Christoffel symbols, first kind)"),
        "Cqd": Port("Cqd", n, 1, "N m", "Coriolis and centrifugal torques C(q, qd) qd"),
        "g": Port("g", n, 1, "N m", "gravity torques"),
        "nle": Port("nle", n, 1, "N m", "nonlinear effects C(q, qd) qd + g(q), without D qd"),
        "H_r": Port("H_r", n, n, f"task units {tu}", "task-space inertia J^-T H J^-1"),
        "C_r": Port("C_r", n, n, f"task units {tu}",
                    "task-space Coriolis J^-T (C J^-1 + H dJ^-1/dt)"),
        "D_r": Port("D_r", n, n, f"task units {tu}", "task-space friction J^-T D J^-1"),
        "g_r": Port("g_r", n, 1, f"task units {tu}", "task-space gravity J^-T g"),
        "conditioning": Port("conditioning", 1, 1, "1",
                             "n / (|J|_F |J^-1|_F): 1 isotropic, 0 singular"),
        "kinematic": Port("kinematic", 1, 1, "1",
                          "n / (|J_g|_F |J_g^-1|_F) of the geometric Jacobian's task rows: "
                          "0 at a kinematic singularity"),
        "representation": Port("representation", 1, 1, "1",
                               "distance to the orientation representation's singularity "
                               "(sin theta for ZYZ, cos pitch for RPY, 1 if none)"),
    }


def function_specs(model: RobotModel) -> tuple[FunctionSpec, ...]:
    """The model functions, in emission order, with their documented ports."""
    n = model.description.dof
    p = _ports(n, task_units(model.description))
    y = Port("Y", n, len(model.theta), "mixed (per column of theta)",
             "regressor: Y theta = H qdd + C qd + D qd + g (Property 3)")

    def spec(name, doc, ins, outs):
        return FunctionSpec(name, doc, tuple(p[i] for i in ins),
                            tuple(y if o == "Y" else p[o] for o in outs))

    return (
        spec("fk", "direct kinematics x = f(q), eq. (21)", ["q"], ["x"]),
        spec("jacobian", "analytical Jacobian, eq. (3)", ["q"], ["J"]),
        spec("jacobian_dot", "dJ/dt along qd", ["q", "qd"], ["J_dot"]),
        spec("jacobian_inv", "inverse analytical Jacobian, eq. (4)", ["q"], ["J_inv"]),
        spec("jacobian_inv_dot", "d(J^-1)/dt = -J^-1 J_dot J^-1 (App. B)", ["q", "qd"],
             ["J_inv_dot"]),
        spec("conditioning", "distance to a kinematic singularity (Assumption 1)", ["q"],
             ["conditioning"]),
        spec("inertia", "H(q), eq. (1), Property 1", ["q"], ["H"]),
        spec("coriolis", "C(q, qd), eq. (1), Property 2", ["q", "qd"], ["C"]),
        spec("coriolis_velocity", "C(q, qd) qd, eq. (1), without forming C", ["q", "qd"],
             ["Cqd"]),
        spec("gravity", "g(q), eq. (1)", ["q"], ["g"]),
        spec("nonlinear_effects", "C(q, qd) qd + g(q), eq. (1), in one call (as Pinocchio's "
             "nonLinearEffects: viscous friction D qd is not included)", ["q", "qd"],
             ["nle"]),
        spec("inverse_dynamics", "tau = H qdd + C qd + D qd + g, eq. (1)",
             ["q", "qd", "qdd"], ["tau"]),
        spec("forward_dynamics", "qdd = H^-1 (tau - C qd - D qd - g), eq. (1)",
             ["q", "qd", "tau"], ["qdd"]),
        spec("regressor", "Y(q, qd, qdd), Property 3", ["q", "qd", "qdd"], ["Y"]),
        spec("task_inertia", "H_r = J^-T H J^-1, eq. (B.13)", ["q"], ["H_r"]),
        spec("task_coriolis", "C_r = J^-T (C J^-1 + H dJ^-1/dt), eq. (B.14)", ["q", "qd"],
             ["C_r"]),
        spec("task_friction", "D_r = J^-T D J^-1, eq. (B.15)", ["q"], ["D_r"]),
        spec("task_gravity", "g_r = J^-T g", ["q"], ["g_r"]),
    ) + ((spec("singularity", "kinematic and representation singularity measures "
               "(Assumption 1, Remark 1)", ["q"], ["kinematic", "representation"]),)
         if not model.symbolic_derivatives else ())


def spd_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """Solve A x = b for symmetric positive definite A: unrolled A = L D Lᵀ (unit L).

    Square-root free, and each pivot is inverted once: n divisions and no sqrt in all,
    against n sqrt and n(n−1)/2 + 2n divisions for a Cholesky factor with divided
    solves. Divisions and square roots are long-latency instructions on one dependency
    chain; ``forward_dynamics``, four times per RK4 step, is where it shows.
    """
    n = A.shape[0]
    U = [[None] * n for _ in range(n)]  # U[i][k] = l_ik d_k, k < i
    L = [[None] * n for _ in range(n)]
    d_inv = [None] * n
    for j in range(n):
        # u_ij = a_ij − Σ_{k<j} u_ik l_jk for i ≥ j;  d_j = u_jj;  l_ij = u_ij / d_j
        for i in range(j, n):
            acc = A[i, j]
            for k in range(j):
                acc = acc - U[i][k] * L[j][k]
            U[i][j] = acc
        d_inv[j] = 1 / U[j][j]
        for i in range(j + 1, n):
            L[i][j] = U[i][j] * d_inv[j]
    y = [None] * n
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc = acc - L[i][k] * y[k]
        y[i] = acc
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i] * d_inv[i]
        for k in range(i + 1, n):
            acc = acc - L[k][i] * x[k]
        x[i] = acc
    return ca.vertcat(*x)


def with_trig_inputs(fn: ca.Function, name: str) -> ca.Function:
    """``fn`` (an SX function whose first input is q) with two more inputs, sin q and
    cos q, standing for every sin(qᵢ) and cos(qᵢ) of its graph (AD's included).

    The graph is rebuilt instruction by instruction, the same operations in the same
    order; a sin or cos of anything but an input element qᵢ stays an operation. The
    caller computes one sin/cos pair per joint and state for every function of a call
    (the flat C API, ``<robot>.c``), as the step kernel takes them (law.py).
    """
    n = fn.nnz_in(0)
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    sin_q, cos_q = ca.SX.sym("sin_q", n), ca.SX.sym("cos_q", n)
    joint = {ins[0].nz[i].element_hash(): i for i in range(n)}  # the node q_i -> i
    trig = {ca.OP_SIN: sin_q, ca.OP_COS: cos_q}

    def replace(op, operands):
        i = joint.get(operands[0].element_hash()) if op in trig else None
        return None if i is None else trig[op][i]

    return rebuild(fn, replace, ins, (sin_q, cos_q), ("sin_q", "cos_q"), name)


def conditioning_of(J: ca.SX, J_inv: ca.SX) -> ca.SX:
    """n / (|J|_F |J⁻¹|_F) ∈ (0, 1]: 1 isotropic, → 0 at a singularity (planar chains'
    adjugate J⁻¹; general chains use :func:`householder.conditioning`).

    An overflow of |J⁻¹|² near a singularity gives 0, the safe side of a threshold.
    """
    return J.shape[0] / ca.sqrt(ca.sumsqr(J) * ca.sumsqr(J_inv))  # one sqrt


@dataclass(frozen=True)
class TaskKinematics:
    """x(q), J(q) and J⁻¹(q) as the law and the model functions use them.

    ``solve(v)`` is J⁻¹ v (eq. (18) needs only that product), ``inverse()`` the matrix
    (the ``jacobian_inv`` of the contract); both from one factorisation of J.
    """

    x: ca.SX
    J: ca.SX
    solve: Callable[[ca.SX], ca.SX]
    inverse: Callable[[], ca.SX]
    conditioning: ca.SX


def task_kinematics(kin, conv: SxConverter, symbolic_inverse: bool) -> TaskKinematics:
    """x, J, J⁻¹ and the conditioning from the kinematics alone (law.py).

    ``symbolic_inverse`` (planar chains): convert SymPy's x, J and adjugate J⁻¹; else
    convert x and J and factorise J = Q R in the graph (:mod:`householder`): J⁻¹ v =
    R⁻¹ Qᵀ v, |J⁻¹|_F = |R⁻¹|_F.
    """
    conv.bind(kin.assignments)  # the kinematics' program symbols (derive.program)
    x = conv.matrix(kin.x)
    J = conv.matrix(kin.jacobian)
    if symbolic_inverse:
        J_inv = conv.matrix(kin.jacobian_inv)
        return TaskKinematics(x, J, lambda v: ca.mtimes(J_inv, v), lambda: J_inv,
                              conditioning_of(J, J_inv))
    qr = householder_qr(J)
    return TaskKinematics(x, J, qr.solve, qr.inverse, householder_conditioning(J, qr))


def christoffel_coriolis(H: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """C(q, q̇) from the Christoffel symbols of H, by AD on the SX graph.

    c_kj = Σᵢ ½ (∂h_kj/∂qᵢ + ∂h_ki/∂qⱼ − ∂h_ij/∂q_k) q̇ᵢ = ½ (Ḣ + A − Aᵀ)_kj with
    Ḣ = Σᵢ ∂H/∂qᵢ q̇ᵢ and A = [∂H/∂q₁ q̇, …, ∂H/∂qₙ q̇] (H symmetric): one forward
    Jacobian of H. Property 2 (Ḣ − 2C = A − Aᵀ skew) holds by construction. General
    chains take it of the CRBA's H: measured, that is 1,542 operations for the Kinova
    (907 for the a465) against 2,337 (1,331) for ½ ∂(C q̇)/∂q̇ of the RNEA.
    """
    n = H.shape[0]
    dH = ca.jacobian(ca.vec(H), q)
    slices = [ca.reshape(dH[:, i], n, n) for i in range(n)]
    H_dot = sum((slices[i] * qd[i] for i in range(1, n)), slices[0] * qd[0])
    A = ca.horzcat(*[ca.mtimes(slices[j], qd) for j in range(n)])
    return 0.5 * (H_dot + A - A.T)


def coriolis_times_velocity(H: ca.SX, q: ca.SX, qd: ca.SX) -> ca.SX:
    """C(q, q̇) q̇ = Ḣ q̇ − ½ ∂(q̇ᵀ H q̇)/∂q without forming C (about half the work)."""
    Hqd = ca.mtimes(H, qd)
    return ca.jtimes(Hqd, q, qd) - 0.5 * ca.gradient(ca.dot(qd, Hqd), q)


@dataclass(frozen=True)
class RecursiveSX:
    """The recursive dynamics (RNEA, CRBA; :mod:`derive.recursion`) as SX of q, q̇, q̈.

    ``rnea`` = H q̈ + C q̇ + g (rotors in, friction out) with the gravitational
    acceleration as the SX symbol ``g0`` (``g0_value`` the description's number): the
    generated code's one RNEA. ``torque``, ``nonlinear`` = C q̇ + g and
    ``velocity_product`` = C q̇ are that RNEA with g0 and q̈ filled in (exact zeros, so
    CasADi drops the terms they multiply). ``gravity`` = g is its own program (q̇ = q̈ = 0
    bound), ``inertia`` = H the CRBA's. ``torque_theta`` is τ + D q̇ with the θ entries
    as the SX symbols ``theta``.
    """

    gravity: ca.SX
    inertia: ca.SX
    torque_theta: ca.SX
    theta: ca.SX
    rnea: ca.SX
    g0: ca.SX
    g0_value: float
    qdd: ca.SX

    def _filled(self, qdd, g) -> ca.SX:
        return ca.substitute(self.rnea, ca.vertcat(self.qdd, self.g0),
                             ca.vertcat(qdd, ca.SX(g)))

    @property
    def torque(self) -> ca.SX:
        return ca.substitute(self.rnea, self.g0, ca.SX(self.g0_value))

    @property
    def nonlinear(self) -> ca.SX:
        return self._filled(ca.SX.zeros(self.qdd.numel()), self.g0_value)

    @property
    def velocity_product(self) -> ca.SX:
        return self._filled(ca.SX.zeros(self.qdd.numel()), 0.0)


def recursive_sx(model: RobotModel, q: ca.SX, qd: ca.SX, qdd: ca.SX) -> RecursiveSX:
    """Convert the recursion of ``model``: the RNEA with a symbolic g0, the CRBA with the
    numbers, g at rest and τ with symbolic θ (one conversion each)."""
    sym, rec = model.symbols, model.recursion
    used = [sym.theta[k] for k in model.dynamics.theta_used]
    theta = ca.SX.sym("theta", len(used))
    numbers = {p.symbol: p.value for p in sym.kinematic + sym.dynamic + sym.theta}

    g0 = ca.SX.sym("g0")

    def program(zero=(), symbolic_theta: bool = False, symbolic_g: bool = False
                ) -> SxConverter:
        bindings: dict = dict(numbers)
        if symbolic_theta:
            bindings.update({p.symbol: theta[k] for k, p in enumerate(used)})
        if symbolic_g:
            bindings[sym.gravity] = g0
        for i in range(len(sym.q)):
            bindings[sym.q[i]], bindings[sym.qd[i]], bindings[sym.qdd[i]] = q[i], qd[i], qdd[i]
        bindings.update({s: 0.0 for s in zero})
        conv = SxConverter(bindings, trig_basis=sym.q)
        conv.bind(rec.assignments)
        return conv

    shipped = program(symbolic_g=True)
    by_theta = program(symbolic_theta=True)
    return RecursiveSX(
        gravity=program(zero=list(sym.qd) + list(sym.qdd)).matrix(rec.torque),
        inertia=program().matrix(rec.inertia),
        torque_theta=by_theta.matrix(rec.torque)
        + ca.mtimes(by_theta.matrix(model.dynamics.friction), qd),
        theta=theta, rnea=shipped.matrix(rec.torque), g0=g0,
        g0_value=float(numbers[sym.gravity]), qdd=qdd)


def _build_spatial(model: RobotModel, prefix: str) -> dict[str, ca.Function]:
    """The function set of a general chain: the recursion's τ, H; x, J_A from SymPy.

    Dynamics: RNEA for τ, C q̇ + g, C q̇ and g, CRBA for H (:func:`recursive_sx`); the
    Christoffel C by AD of the CRBA's H; forward dynamics by H's LDLᵀ, one SX graph with
    the CRBA and the RNEA at q̈ = 0 (they share their sines and rotations); the regressor
    Y = ∂τ/∂θ, one Jacobian of the RNEA, which is linear in θ (Property 3: no θ is left
    in Y). Kinematics: J⁻¹ and the conditioning from a Householder QR of J_A.

    ``conditioning``, ``jacobian_inv_dot`` = −J⁻¹ J̇ J⁻¹ and the task-space functions are
    thin MX wrappers around the SX functions ``jacobian``, ``jacobian_inv``,
    ``jacobian_dot``, ``inertia``, ``coriolis`` and ``gravity`` (code size, and with it
    the C compiler's time, is what limits six axes).
    """
    n = model.description.dof
    q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
    sx_values, D, rec = _spatial_sx_values(model, q, qd, qdd, tau)
    inputs = {"q": q, "qd": qd, "qdd": qdd, "tau": tau}
    specs = {spec.name: spec for spec in function_specs(model)}

    def make(spec: FunctionSpec, args, outs) -> ca.Function:
        return ca.Function(f"{prefix}_{spec.name}", args, [ca.densify(o) for o in outs],
                           [p.name for p in spec.inputs], [p.name for p in spec.outputs],
                           {"cse": True})

    trig = {name: with_trig_inputs(
        make(spec, [inputs[p.name] for p in spec.inputs], sx_values[name]),
        f"{prefix}_{spec.name}{TRIG_SUFFIX}") for name, spec in specs.items() if name in sx_values}
    rnea = with_trig_inputs(  # called by the wrappers, emitted once as a static C function
        ca.Function(f"{prefix}_rnea", [q, qd, qdd, rec.g0], [ca.densify(rec.rnea)],
                    ["q", "qd", "qdd", "g0"], ["tau"], {"cse": True}), f"{prefix}_rnea_trig")
    m_in = {name: ca.MX.sym(name, n) for name in ("q", "qd", "qdd", "tau")}
    sin_q, cos_q = ca.MX.sym("sin_q", n), ca.MX.sym("cos_q", n)
    calls = {name: (lambda *args, f=f: f(*args, sin_q, cos_q)) for name, f in trig.items()}
    calls["rnea"] = lambda *args: rnea(*args, sin_q, cos_q)
    for name, value in _spatial_wrappers(calls, m_in, D, rec.g0_value).items():
        spec = specs[name]
        trig[name] = ca.Function(f"{prefix}_{name}{TRIG_SUFFIX}",
                                 [*(m_in[p.name] for p in spec.inputs), sin_q, cos_q],
                                 [value], [*(p.name for p in spec.inputs), "sin_q", "cos_q"],
                                 [p.name for p in spec.outputs], {"cse": True})
    return {spec.name: _libm_trig_wrapper(trig[spec.name], spec, prefix)
            for spec in function_specs(model)}


TRIG_SUFFIX = "_trig"


def _libm_trig_wrapper(fn: ca.Function, spec: FunctionSpec, prefix: str) -> ca.Function:
    """The contract's ``<prefix>_<name>`` (its documented ports): ``fn``, the function of
    the same ports plus sin q and cos q, called with CasADi's sin(q), cos(q) (libm's in
    the C). The flat C API calls ``fn`` itself with its own sin/cos (:func:`trig_variant`)."""
    ins = [ca.MX.sym(p.name, p.rows, p.cols) for p in spec.inputs]
    return ca.Function(f"{prefix}_{spec.name}", ins,
                       fn.call([*ins, ca.sin(ins[0]), ca.cos(ins[0])]),
                       [p.name for p in spec.inputs], [p.name for p in spec.outputs])


def trig_variant(fn: ca.Function) -> ca.Function | None:
    """The function of ``fn``'s ports plus sin q and cos q that ``fn`` (a model function of
    :func:`build_functions`) wraps, or None (the law's functions)."""
    if fn.is_a("SXFunction"):
        return None
    for k in range(fn.n_instructions()):
        if fn.instruction_id(k) == ca.OP_CALL:
            inner = fn.instruction_MX(k).which_function()
            if inner.name() == fn.name() + TRIG_SUFFIX:
                return inner
    return None


def _spatial_sx_values(model: RobotModel, q: ca.SX, qd: ca.SX, qdd: ca.SX, tau: ca.SX
                       ) -> tuple[dict[str, list[ca.SX]], ca.SX, RecursiveSX]:
    """The SX outputs of :func:`_build_spatial`'s SX functions by name, the friction D
    and the recursion."""
    sym, kin, dyn = model.symbols, model.kinematics, model.dynamics
    n = model.description.dof
    bindings: dict = {p.symbol: p.value for p in sym.kinematic + sym.dynamic + sym.theta}
    for i in range(n):
        bindings[sym.q[i]] = q[i]
        bindings[sym.qd[i]] = qd[i]
    conv = SxConverter(bindings, trig_basis=sym.q)
    tk = task_kinematics(kin, conv, symbolic_inverse=False)
    J_inv = tk.inverse()
    J_dot = ca.reshape(ca.jtimes(ca.vec(tk.J), q, qd), n, n)
    rec = recursive_sx(model, q, qd, qdd)
    D = conv.matrix(dyn.friction)
    geometric = conv.matrix(kin.task_geometric)
    representation = (conv.scalar(kin.orientation.singularity_measure)
                      if kin.orientation is not None else ca.SX(1.0))
    regressor = ca.jacobian(rec.torque_theta, rec.theta)
    # q̈ = H⁻¹(τ − C q̇ − g − D q̇) as one graph: the CRBA and the RNEA with q̈ = 0 folded in
    # share their sines, cosines and rotations, which separate calls computed twice
    forward = spd_solve(rec.inertia, tau - rec.nonlinear - ca.mtimes(D, qd))
    sx_values = {
        "fk": [tk.x], "jacobian": [tk.J], "jacobian_dot": [J_dot], "jacobian_inv": [J_inv],
        "inertia": [rec.inertia],
        "coriolis": [christoffel_coriolis(rec.inertia, q, qd)],
        "gravity": [rec.gravity],
        "regressor": [regressor],
        "forward_dynamics": [forward],
        # τ as its own graph: through the MX wrapper it cost ~290 instructions per call
        # of copies around the RNEA's ~800 (issue 24)
        "inverse_dynamics": [rec.torque + ca.mtimes(D, qd)],
        "singularity": [householder_conditioning(geometric, householder_qr(geometric)),
                        representation],
    }
    return sx_values, D, rec


def _spatial_wrappers(functions: dict, m_in: dict[str, ca.MX], D: ca.SX, g0: float
                      ) -> dict[str, ca.MX]:
    """The MX outputs of :func:`_build_spatial`'s thin wrappers around its SX functions.

    ``functions``: callables of the SX functions' ``_trig`` variants (sin q, cos q bound)
    by name, and ``rnea``. One RNEA serves two: C q̇ + g = RNEA(q, q̇, 0, g₀) and
    C q̇ = RNEA(q, q̇, 0, 0). The zero inputs cost their multiplications (about 6–9 % more
    work than a program with the zeros folded in, measured), and the C holds one RNEA
    instead of two. τ and forward dynamics are graphs of their own: called so, forward
    dynamics took 1.4–1.9× the instructions of its own graph, and τ's wrapper ~290
    instructions of copies around the RNEA's ~800 (issue 24).
    """
    mq, mqd = m_in["q"], m_in["qd"]
    n = mq.numel()
    rnea = functions["rnea"]
    Ji = functions["jacobian_inv"](mq)
    Hm = functions["inertia"](mq)
    Ji_dot = -ca.mtimes([Ji, functions["jacobian_dot"](mq, mqd), Ji])
    Jm = functions["jacobian"](mq)
    return {
        # n / (|J|_F |J⁻¹|_F), |J⁻¹|_F of the QR's inverse; fmax: NaN (exact singularity) → 0
        "conditioning": ca.fmax(n / ca.sqrt(ca.sumsqr(Jm) * ca.sumsqr(Ji)), 0.0),
        "jacobian_inv_dot": Ji_dot,
        "task_inertia": ca.mtimes([Ji.T, Hm, Ji]),
        "task_coriolis": ca.mtimes(Ji.T, ca.mtimes(functions["coriolis"](mq, mqd), Ji)
                                   + ca.mtimes(Hm, Ji_dot)),
        "task_friction": ca.mtimes([Ji.T, ca.DM(ca.evalf(D)), Ji]),
        "task_gravity": ca.mtimes(Ji.T, functions["gravity"](mq)),
        "nonlinear_effects": rnea(mq, mqd, ca.DM.zeros(n), g0),
        "coriolis_velocity": rnea(mq, mqd, ca.DM.zeros(n), 0.0),
    }


def build_functions(model: RobotModel, prefix: str) -> dict[str, ca.Function]:
    """One casadi.Function per spec, named ``<prefix>_<name>``, numbers substituted."""
    if not model.symbolic_derivatives:
        return _build_spatial(model, prefix)
    sym = model.symbols
    n = model.description.dof
    q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
    bindings: dict = dict(model.numeric())
    for i in range(n):
        bindings[sym.q[i]] = q[i]
        bindings[sym.qd[i]] = qd[i]
        bindings[sym.qdd[i]] = qdd[i]
    conv = SxConverter(bindings, trig_basis=sym.q)
    kin, dyn, task = model.kinematics, model.dynamics, model.task_space
    J = conv.matrix(kin.jacobian)
    J_inv = conv.matrix(kin.jacobian_inv)
    H = conv.matrix(dyn.inertia)
    C = conv.matrix(dyn.coriolis)
    g = conv.matrix(dyn.gravity)
    D = conv.matrix(dyn.friction)
    rhs = tau - ca.mtimes(C, qd) - ca.mtimes(D, qd) - g
    values = {
        "fk": conv.matrix(kin.x),
        "jacobian": J,
        "jacobian_dot": conv.matrix(kin.jacobian_dot),
        "jacobian_inv": J_inv,
        "jacobian_inv_dot": conv.matrix(kin.jacobian_inv_dot),
        "conditioning": conditioning_of(J, J_inv),
        "inertia": H,
        "coriolis": C,
        "coriolis_velocity": ca.mtimes(C, qd),
        "gravity": g,
        "nonlinear_effects": ca.mtimes(C, qd) + g,
        "inverse_dynamics": conv.matrix(dyn.inverse_dynamics),
        "forward_dynamics": spd_solve(H, rhs),
        "regressor": conv.matrix(dyn.regressor),
        "task_inertia": conv.matrix(task.inertia),
        "task_coriolis": conv.matrix(task.coriolis),
        "task_friction": conv.matrix(task.friction),
        "task_gravity": conv.matrix(task.gravity),
    }
    inputs = {"q": q, "qd": qd, "qdd": qdd, "tau": tau}
    functions = {}
    for spec in function_specs(model):
        outs = [ca.densify(values[spec.name])]
        sx = ca.Function(f"{prefix}_{spec.name}", [inputs[p.name] for p in spec.inputs], outs,
                         [p.name for p in spec.inputs], [p.name for p in spec.outputs],
                         {"cse": True})
        functions[spec.name] = _libm_trig_wrapper(
            with_trig_inputs(sx, f"{prefix}_{spec.name}{TRIG_SUFFIX}"), spec, prefix)
    return functions

