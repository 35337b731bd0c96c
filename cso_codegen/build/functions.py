"""The CasADi function set of one robot (the artifact contract of DESIGN.md).

Every function takes dense column vectors and returns dense matrices (column-major, as
CasADi stores them); the spec table below is the single source of the names, shapes,
units and meanings that the header, the manifest and the runtime loader all print.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from derive.model import RobotModel

from .bridge import SxConverter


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


TASK_UNITS = {"planar": "[m, m, rad]", "planar_position": "[m, m]"}


def _ports(n: int, task: str) -> dict[str, Port]:
    tu = TASK_UNITS[task]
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
        "g": Port("g", n, 1, "N m", "gravity torques"),
        "H_r": Port("H_r", n, n, f"task units {tu}", "task-space inertia J^-T H J^-1"),
        "C_r": Port("C_r", n, n, f"task units {tu}", "task-space Coriolis J^-T (C J^-1 + H dJ^-1/dt)"),
        "D_r": Port("D_r", n, n, f"task units {tu}", "task-space friction J^-T D J^-1"),
        "g_r": Port("g_r", n, 1, f"task units {tu}", "task-space gravity J^-T g"),
        "conditioning": Port("conditioning", 1, 1, "1",
                             "n / (|J|_F |J^-1|_F): 1 isotropic, 0 singular"),
    }


def function_specs(model: RobotModel) -> tuple[FunctionSpec, ...]:
    """The model functions, in emission order, with their documented ports."""
    n = model.description.dof
    p = _ports(n, model.description.task)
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
        spec("gravity", "g(q), eq. (1)", ["q"], ["g"]),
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
    )


def cholesky_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """Solve A x = b for symmetric positive definite A by an unrolled Cholesky factor."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc = acc - L[i][k] * L[j][k]
            L[i][j] = ca.sqrt(acc) if i == j else acc / L[j][j]
    y = [None] * n
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc = acc - L[i][k] * y[k]
        y[i] = acc / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i]
        for k in range(i + 1, n):
            acc = acc - L[k][i] * x[k]
        x[i] = acc / L[i][i]
    return ca.vertcat(*x)


def build_functions(model: RobotModel, prefix: str) -> dict[str, ca.Function]:
    """One casadi.Function per spec, named ``<prefix>_<name>``, numbers substituted."""
    sym = model.symbols
    n = model.description.dof
    q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
    bindings: dict = dict(model.numeric())
    for i in range(n):
        bindings[sym.q[i]] = q[i]
        bindings[sym.qd[i]] = qd[i]
        bindings[sym.qdd[i]] = qdd[i]
    conv = SxConverter(bindings)
    kin, dyn, task = model.kinematics, model.dynamics, model.task_space
    J = conv.matrix(kin.jacobian)
    J_inv = conv.matrix(kin.jacobian_inv)
    H = conv.matrix(dyn.inertia)
    C = conv.matrix(dyn.coriolis)
    g = conv.matrix(dyn.gravity)
    D = conv.matrix(dyn.friction)
    rhs = tau - ca.mtimes(C, qd) - ca.mtimes(D, qd) - g
    frob = ca.sqrt(ca.sumsqr(J)) * ca.sqrt(ca.sumsqr(J_inv))
    values = {
        "fk": conv.matrix(kin.x),
        "jacobian": J,
        "jacobian_dot": conv.matrix(kin.jacobian_dot),
        "jacobian_inv": J_inv,
        "jacobian_inv_dot": conv.matrix(kin.jacobian_inv_dot),
        "conditioning": n / frob,
        "inertia": H,
        "coriolis": C,
        "gravity": g,
        "inverse_dynamics": conv.matrix(dyn.inverse_dynamics),
        "forward_dynamics": cholesky_solve(H, rhs),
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
        functions[spec.name] = ca.Function(
            f"{prefix}_{spec.name}",
            [inputs[p.name] for p in spec.inputs], outs,
            [p.name for p in spec.inputs], [p.name for p in spec.outputs],
            {"cse": True},
        )
    return functions
