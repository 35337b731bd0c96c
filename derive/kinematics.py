"""Direct kinematics and the analytical Jacobian, eqs. (3), (4) and (21).

Planar chains (first half): link frame i is rotated by the absolute angle q1 + … + qi
about z and sits at the end of link i − 1. Absolute angles keep the trees in the compact
form of eq. (21) (c12 = cos(q1 + q2)) without any simplification, and J⁻¹ is the
adjugate over the determinant in a product-to-sum normal form.

General chains (DH, modified DH, URDF; second half): joint frames from the exact
origins of the description, the geometric Jacobian from the joint axes
(zⱼ × (p − oⱼ), zⱼ), and J_A = blockdiag(I, T(φ)⁻¹) J_g for the task's orientation
representation (:mod:`derive.orientation`). J̇ and J⁻¹ of these are taken on the CasADi
side (AD and an unrolled QR solve): the symbolic adjugate does not scale to six axes.
The general chains' kinematics are a straight-line program (:mod:`derive.program`,
symbols k0, k1, …): every pose entry is named as it is formed, the tool's J_v comes from
lever arms in the joints' own axes, and nothing is expanded or simplified, so arbitrary
rpy and axes derive in about the time right angles do (``python -m derive.bench``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import sympy as sp
from sympy.simplify.fu import TR8

from .description import RobotDescription
from .orientation import Orientation, planar, rpy, zyz
from .program import Program, close, evaluate
from .symbols import ModelSymbols
from .task import ANGLES, ARM_ANGLE, JOINT_PREFIX, POSITION, task_of
from .transforms import Transform, apply, matrix_rpy, quarter_turns


@dataclass(frozen=True)
class LinkFrame:
    """Pose of a link frame in the base frame and its angular-velocity Jacobian."""

    origin: sp.Matrix  # 3x1
    rotation: sp.Matrix  # 3x3
    angular_jacobian: sp.Matrix  # 3xn, ω = Jω q̇ in the base frame


def _rot_z(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def link_frames(desc: RobotDescription, sym: ModelSymbols) -> tuple[tuple, sp.Matrix]:
    """Link frames 1…n and the tool-frame origin (end of the last link)."""
    n = desc.dof
    origin = sp.zeros(3, 1)
    angle = sp.S.Zero
    frames = []
    for i in range(n):
        if i > 0:
            origin = origin + sym.lengths[i - 1] * sp.Matrix([sp.cos(angle), sp.sin(angle), 0])
        angle = angle + sym.q[i]
        rotation = _rot_z(angle)
        jw = sp.zeros(3, n)
        for j in range(i + 1):
            jw[2, j] = 1
        frames.append(LinkFrame(origin, rotation, jw))
    tool = origin + sym.lengths[n - 1] * sp.Matrix([sp.cos(angle), sp.sin(angle), 0])
    return tuple(frames), tool


def _joint_coordinate(desc: RobotDescription, sym: ModelSymbols, name: str) -> int:
    """Index of the joint of a task coordinate ``q:<joint name>`` (derive.task)."""
    return [j.name for j in desc.joints].index(name[len(JOINT_PREFIX):])


def task_coordinates(desc: RobotDescription, sym: ModelSymbols) -> sp.Matrix:
    """x = f(q): eq. (21) — [px, py, φ] (task 'planar'), or the named subset of px, py,
    φ and joint coordinates (derive.task)."""
    _, tool = link_frames(desc, sym)
    pose = {"px": tool[0], "py": tool[1], "phi": sum(sym.q, sp.S.Zero)}
    return sp.Matrix([pose[c] if c in pose else sym.q[_joint_coordinate(desc, sym, c)]
                      for c in task_of(desc.task).coordinates])


def time_derivative(expr: sp.Matrix, q: sp.Matrix, qd: sp.Matrix) -> sp.Matrix:
    """d/dt of a matrix that depends on q only: Σᵢ ∂expr/∂qᵢ q̇ᵢ."""
    out = sp.zeros(*expr.shape)
    for qi, qdi in zip(q, qd):
        out += _diff(expr, qi) * qdi
    return out


def _diff(matrix: sp.Matrix, variable: sp.Symbol) -> sp.Matrix:
    """∂matrix/∂variable entry by entry: what ``matrix.diff(variable)`` gives, without
    SymPy's array-derivative machinery (its imports and dispatch) around it."""
    return matrix.applyfunc(lambda e: e.diff(variable))


@dataclass(frozen=True)
class Kinematics:
    x: sp.Matrix  # f(q)
    jacobian: sp.Matrix  # J(q), eq. (3)
    jacobian_dot: sp.Matrix  # J̇(q, q̇)
    jacobian_det: sp.Expr  # det J (trigonometrically simplified)
    jacobian_inv: sp.Matrix  # J⁻¹(q), eq. (4)
    jacobian_inv_dot: sp.Matrix  # d/dt J⁻¹ = −J⁻¹ J̇ J⁻¹
    assignments = ()  # written out: no program symbols (SpatialKinematics has some)


def _product_to_sum(expr: sp.Expr) -> sp.Expr:
    """expand, Fu's TR8 (products of sin/cos to sums), expand: derive.dynamics's normal form."""
    return sp.expand(TR8(sp.expand(expr)))


def derive_kinematics(desc: RobotDescription, sym: ModelSymbols) -> Kinematics:
    """x(q), J, J̇, J⁻¹ = adj(J)/det(J) and J̇⁻¹ = −J⁻¹ J̇ J⁻¹ (Sec. 2 and App. B)."""
    x = task_coordinates(desc, sym)
    jac = x.jacobian(sym.q)
    jac_dot = time_derivative(jac, sym.q, sym.qd)
    # trigsimp of the product-to-sum form: the same det (every planar task of one to
    # three joints gives it node for node) in a fraction of trigsimp's time on the raw one
    det = sp.trigsimp(_product_to_sum(jac.det(method="berkowitz")))
    adjugate = jac.adjugate().applyfunc(_product_to_sum)
    jac_inv = adjugate / det
    jac_inv_dot = -jac_inv * jac_dot * jac_inv
    return Kinematics(x, jac, jac_dot, det, jac_inv, jac_inv_dot)


# --- general serial chains (DH, modified DH, URDF) -------------------------------------
#
# Joint frame i = joint frame i-1 · origin_i · motion_i(q_i) (see derive.description).
# No trigonometric normal form here: trees stay as built, shared in memory, and the
# derivatives of the model are taken by CasADi AD at emission (docs/DESIGN.md, six-axis
# pitfalls). Twists are exact multiples of π/2 wherever the description's floats are.


#: the names of the kinematics' program symbols (k0, k1, …; the recursion's are w0, …)
KINEMATICS_PREFIX = "k"


def exact_angle(angle: float) -> sp.Expr:
    """k·π/2 exactly when ``angle`` is that to 1e-12 (docs/DESIGN.md pitfall), else a Float."""
    k = quarter_turns(angle)
    if k is not None:
        return sp.pi * sp.Rational(k, 2)
    return sp.Float(angle)


def exact_number(value: float) -> sp.Expr:
    """0 and ±1 exactly (axis components), other values as Floats."""
    if value in (0.0, 1.0, -1.0):
        return sp.Integer(int(value))
    return sp.Float(value)


def _rot_x(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(angle: sp.Expr) -> sp.Matrix:
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rpy_rotation(rpy) -> sp.Matrix:
    """R = Rz(y) Ry(p) Rx(r) with exact right angles."""
    r, p, y = (exact_angle(a) for a in rpy)
    return _rot_z(y) * _rot_y(p) * _rot_x(r)


def axis_rotation(axis: sp.Matrix, angle: sp.Expr) -> sp.Matrix:
    """Rotation by ``angle`` about the unit ``axis`` (a coordinate axis: Rx, Ry, Rz)."""
    for k, rot in enumerate((_rot_x, _rot_y, _rot_z)):
        if all(axis[j] == 0 for j in range(3) if j != k) and axis[k] in (1, -1):
            return rot(axis[k] * angle)
    c, s = sp.cos(angle), sp.sin(angle)
    K = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return sp.eye(3) + s * K + (1 - c) * K * K


@dataclass(frozen=True)
class ChainFrame:
    """Joint frame i of a general chain: pose, joint axis and Jacobians of its origin."""

    origin: sp.Matrix  # 3x1, base frame
    rotation: sp.Matrix  # 3x3
    axis: sp.Matrix  # 3x1, joint axis in the base frame
    revolute: bool
    linear_jacobian: sp.Matrix  # 3xn, v = Jv q̇ of the frame origin
    angular_jacobian: sp.Matrix  # 3xn, ω = Jω q̇
    # in the axes of frame i − 1 (after its motion): frame i's rotation and origin, and
    # joint i's axis in frame i (exact where the description's numbers are)
    local_rotation: sp.Matrix | None = None
    local_origin: sp.Matrix | None = None
    local_axis: sp.Matrix | None = None


def point_jacobian(frames, point: sp.Matrix, upto: int, n: int) -> sp.Matrix:
    """Geometric Jacobian of a point fixed to link ``upto``: zⱼ × (p − oⱼ) or zⱼ."""
    jac = sp.zeros(3, n)
    for j in range(upto + 1):
        f = frames[j]
        col = f.axis.cross(point - f.origin) if f.revolute else f.axis
        jac[:, j] = col
    return jac


def tool_linear_jacobian(frames, tool_origin: sp.Matrix, prog: Program) -> sp.Matrix:
    """J_v of the tool point from lever arms in the joints' own axes: column j is
    R_j (a_j × ℓ_j) (revolute) or z_j (prismatic), with ℓ_j = R_jᵀ (p − o_j) built from
    the tip down, ℓ_n = the tool origin in the last frame and ℓ_j = d_{j+1} + R_{j,j+1}
    ℓ_{j+1}. No difference of two poses is formed, so the zeros of the geometry stay
    exact: a joint whose axis passes through the tool point has a zero column."""
    n = len(frames)
    jac = sp.zeros(3, n)
    lever = tool_origin
    for j in reversed(range(n)):
        f = frames[j]
        if j < n - 1:
            after = frames[j + 1]
            lever = prog.vector(after.local_origin + after.local_rotation * lever)
        if f.revolute:
            jac[:, j] = f.rotation * f.local_axis.cross(lever)
        else:
            jac[:, j] = f.axis
    return jac


def chain_frames(desc: RobotDescription, sym: ModelSymbols,
                 prog: Program | None = None) -> tuple[tuple, sp.Matrix, sp.Matrix]:
    """Joint frames 1…n, and the tool frame's origin and rotation, in the base frame.

    Every entry of every pose is a symbol of the straight-line program ``prog``
    (:mod:`derive.program`): pose i is pose i − 1 times the joint's constant origin and
    its motion, each product of small expressions named as it is formed, so that no
    entry is ever the product of i rotations written out (the derive time of a chain
    with arbitrary rpy and axes grew exponentially with its length that way).
    """
    prog = Program(KINEMATICS_PREFIX) if prog is None else prog
    n = desc.dof
    position, rotation = sp.zeros(3, 1), sp.eye(3)
    frames = []
    angular = sp.zeros(3, n)
    for i, joint in enumerate(desc.joints):
        position = prog.vector(position + rotation * sym.origins[i])
        fixed = rpy_rotation(joint.origin_rpy)
        rotation = prog.matrix(rotation * fixed)
        local_axis = sp.Matrix([exact_number(v) for v in joint.axis])
        axis = prog.vector(rotation * local_axis)
        if joint.revolute:
            motion = axis_rotation(local_axis, sym.q[i])
            rotation = prog.matrix(rotation * motion)
            angular = angular.copy()
            angular[:, i] = axis
            origin = position
            local_rotation, local_origin = fixed * motion, sym.origins[i]
        else:
            origin = prog.vector(position + axis * sym.q[i])
            local_rotation = fixed
            local_origin = sym.origins[i] + fixed * local_axis * sym.q[i]
        frame = ChainFrame(origin, rotation, axis, joint.revolute, sp.zeros(3, n), angular,
                           local_rotation, local_origin, local_axis)
        frames.append(frame)
        position = origin
    frames = [replace(f, linear_jacobian=point_jacobian(frames, f.origin, i, n))
              for i, f in enumerate(frames)]
    tool_origin = prog.vector(position + rotation * sym.tool_origin)
    tool_rotation = prog.matrix(rotation * rpy_rotation(desc.tool_rpy))
    return tuple(frames), tool_origin, tool_rotation


def _planar_angle(desc: RobotDescription, sym: ModelSymbols) -> sp.Expr:
    """φ = Σ ±q_i + φ₀ for revolute joints about the base z axis (validated on load)."""
    frame = Transform()
    angle = sp.S.Zero
    for q, joint in zip(sym.q, desc.joints):
        frame = frame @ joint.origin
        sign = int(round(apply(frame.rotation, joint.axis)[2]))
        angle += sign * q
    frame = frame @ desc.tool
    yaw = matrix_rpy(frame.rotation)[2]
    return angle + exact_angle(yaw)


@dataclass(frozen=True)
class SpatialKinematics:
    """x(q) and the analytical Jacobian of a general chain; J̇, J⁻¹ are CasADi's."""

    x: sp.Matrix  # f(q): the task coordinates (derive.task), e.g. [p; φ]
    jacobian: sp.Matrix  # J_A: rows of blockdiag(I, T⁻¹) J_geometric and e_kᵀ, eq. (3)
    geometric_jacobian: sp.Matrix  # 6 x n, [v; ω] of the tool point, base axes
    tool_origin: sp.Matrix
    tool_rotation: sp.Matrix
    orientation: Orientation | None  # None for tasks without orientation coordinates
    frames: tuple
    task_geometric: sp.Matrix  # n x n: the task's rows of J_geometric (see below)
    # the straight-line program (derive.program) whose symbols k0, k1, … the entries
    # above are written in: the frames' poses, bound before any of them is converted
    assignments: tuple = ()
    jacobian_dot = None
    jacobian_det = None
    jacobian_inv = None
    jacobian_inv_dot = None


def _orientation(desc: RobotDescription, sym: ModelSymbols, rep: str | None,
                 R: sp.Matrix) -> Orientation | None:
    if rep is None:
        return None
    if rep == "planar":
        return planar(_planar_angle(desc, sym))
    return zyz(R) if rep == "zyz" else rpy(R)


def arm_angle(frames, prog: Program | None = None) -> tuple[sp.Expr, sp.Matrix]:
    """The arm angle ψ of a seven-joint arm (derive.task) and its Jacobian row.

    With u = W − S, e = E − S and z the base z axis, the parts of e and z normal to u
    (scaled by |u|², which no angle sees) are p = |u|² e − (e·u) u and
    r = |u|² z − (z·u) u, and ψ = atan2(u·(r × p), |u| r·p). Its row is
    Σ_P ∂ψ/∂P J_P over P = S, E, W (their linear Jacobians), the gradient taken on
    nine fresh symbols and then bound to the frame origins (each entry of the gradient a
    symbol of ``prog``, when given: it multiplies three Jacobians).
    """
    points = [sp.Matrix(sp.symbols(f"{name}0:3", real=True)) for name in "sew"]
    s, e, w = points
    u, d = w - s, e - s
    z = sp.Matrix([0, 0, 1])
    uu = u.dot(u)
    p = uu * d - d.dot(u) * u
    r = uu * z - z.dot(u) * u
    psi = sp.atan2(u.dot(r.cross(p)), sp.sqrt(uu) * r.dot(p))
    chosen = (frames[1], frames[3], frames[5])
    binding = {sym: f.origin[k] for pt, f in zip(points, chosen) for k, sym in enumerate(pt)}
    row = sp.zeros(1, chosen[0].linear_jacobian.cols)
    for pt, f in zip(points, chosen):
        grad = sp.Matrix([[psi.diff(c) for c in pt]]).xreplace(binding)
        if prog is not None:
            grad = prog.matrix(grad)
        row += grad * f.linear_jacobian
    return psi.xreplace(binding), row


#: configurations at which a joint axis and a tool axis are compared (seeded, fixed)
AXIS_SAMPLES = 3


def _exact_axis_columns(orient: Orientation, R: sp.Matrix, jw: sp.Matrix,
                        rows: sp.Matrix, values: list[dict]) -> sp.Matrix:
    """``rows`` = T⁻¹ J_ω with the column of a joint whose axis is ±R eₖ (orientation's
    ``fixed_axis``) replaced by its exact value ±T⁻¹ R eₖ: 0 where the entries of T⁻¹
    give a difference that cancels only in exact arithmetic (and leaves rounding noise
    in floating point), 1 in place of (a² + b²)/s². The axis is compared numerically,
    both signs, at AXIS_SAMPLES configurations (``values``: the kinematics' program
    evaluated there), to 1e-12: two analytic functions of q that agree there agree
    everywhere, and no product is ever expanded (at seven axes with arbitrary rpy,
    expanding one took minutes)."""
    if orient.fixed_axis is None:
        return rows
    k, unit = orient.fixed_axis
    rows = rows.copy()

    def value(expr, at):
        return float(expr.xreplace(at))

    for j in range(jw.cols):
        for sign in (1, -1):
            if all(close(value(jw[i, j], at), sign * value(R[i, k], at))
                   for at in values for i in range(3)):
                rows[:, j] = sp.Matrix([sign * e for e in unit])
                break
    return rows


def _sample_values(desc: RobotDescription, sym: ModelSymbols, prog: Program) -> list[dict]:
    """The kinematics' program evaluated at AXIS_SAMPLES seeded configurations."""
    import random

    rng = random.Random(20061)
    constants = {p.symbol: p.value for p in sym.kinematic}
    out = []
    for _ in range(AXIS_SAMPLES):
        at = dict(constants)
        at.update({q: rng.uniform(-3.0, 3.0) for q in sym.q})
        out.append(evaluate(prog.assignments, at))
    return out


def derive_spatial_kinematics(desc: RobotDescription, sym: ModelSymbols) -> SpatialKinematics:
    """x and J_A for the named task coordinates of ``desc`` (derive.task).

    Position rows: p and J_v; angle rows: φ(R) and T⁻¹ J_ω (derive.orientation); joint
    rows (augmented task): q_k and e_kᵀ. ``task_geometric`` is the square matrix whose
    conditioning tells a kinematic singularity from a representation one: the same rows
    with ω in place of T⁻¹ ω, for a task with all three angles of its representation (or
    the planar φ). A subset of a representation's angles has no such split (its rows of
    T⁻¹ J_ω mix the two): there it is J_A itself, and the representation measure alone
    tells the representation's singularity.
    """
    prog = Program(KINEMATICS_PREFIX)
    frames, p, R = chain_frames(desc, sym, prog)
    n = desc.dof
    jv = tool_linear_jacobian(frames, sym.tool_origin, prog)
    jw = frames[-1].angular_jacobian
    geometric = jv.col_join(jw)
    task = task_of(desc.task)
    rep = task.representation
    orient = _orientation(desc, sym, rep, R)
    names = ANGLES[rep] if rep else ()
    chosen = [c for c in task.coordinates if c in names]
    if rep == "planar":
        angle_rows, omega_rows = jw[2:3, :], jw[2:3, :]
    elif rep is not None:
        angle_rows = _exact_axis_columns(orient, R, jw, orient.rate_map_inverse * jw,
                                         _sample_values(desc, sym, prog))
        omega_rows = jw if len(chosen) == 3 else angle_rows
    x, jac, kin_rows = [], [], []
    for c in task.coordinates:
        if c in POSITION:
            k = POSITION.index(c)
            x.append(p[k])
            jac.append(jv[k, :])
            kin_rows.append(jv[k, :])
        elif c in names:
            k = names.index(c)
            x.append(orient.angles[k])
            jac.append(angle_rows[k, :])
            kin_rows.append(omega_rows[k, :])
        elif c == ARM_ANGLE:
            psi, row = arm_angle(frames, prog)
            x.append(psi)
            jac.append(row)
            kin_rows.append(row)
        else:
            unit = sp.zeros(1, n)
            unit[_joint_coordinate(desc, sym, c)] = 1
            x.append(sym.q[_joint_coordinate(desc, sym, c)])
            jac.append(unit)
            kin_rows.append(unit)
    return SpatialKinematics(sp.Matrix(x), sp.Matrix.vstack(*jac), geometric, p, R, orient,
                             frames, sp.Matrix.vstack(*kin_rows), tuple(prog.assignments))
