"""Direct kinematics and the analytical Jacobian, eqs. (3), (4) and (21).

Frames of a planar revolute chain: link frame i is rotated by the absolute angle
q1 + … + qi about z and sits at the end of link i − 1. Absolute angles keep the trees
in the compact form of eq. (21) (c12 = cos(q1 + q2)) without any simplification.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.simplify.fu import TR8

from .description import RobotDescription
from .symbols import ModelSymbols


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


def task_coordinates(desc: RobotDescription, sym: ModelSymbols) -> sp.Matrix:
    """x = f(q): eq. (21) — [px, py, φ] (task 'planar') or [px, py] ('planar_position')."""
    _, tool = link_frames(desc, sym)
    if desc.task == "planar":
        return sp.Matrix([tool[0], tool[1], sum(sym.q, sp.S.Zero)])
    return sp.Matrix([tool[0], tool[1]])


def time_derivative(expr: sp.Matrix, q: sp.Matrix, qd: sp.Matrix) -> sp.Matrix:
    """d/dt of a matrix that depends on q only: Σᵢ ∂expr/∂qᵢ q̇ᵢ."""
    out = sp.zeros(*expr.shape)
    for qi, qdi in zip(q, qd):
        out += expr.diff(qi) * qdi
    return out


@dataclass(frozen=True)
class Kinematics:
    x: sp.Matrix  # f(q)
    jacobian: sp.Matrix  # J(q), eq. (3)
    jacobian_dot: sp.Matrix  # J̇(q, q̇)
    jacobian_det: sp.Expr  # det J (trigonometrically simplified)
    jacobian_inv: sp.Matrix  # J⁻¹(q), eq. (4)
    jacobian_inv_dot: sp.Matrix  # d/dt J⁻¹ = −J⁻¹ J̇ J⁻¹


def derive_kinematics(desc: RobotDescription, sym: ModelSymbols) -> Kinematics:
    """x(q), J, J̇, J⁻¹ = adj(J)/det(J) and J̇⁻¹ = −J⁻¹ J̇ J⁻¹ (Sec. 2 and App. B)."""
    x = task_coordinates(desc, sym)
    jac = x.jacobian(sym.q)
    jac_dot = time_derivative(jac, sym.q, sym.qd)
    det = sp.trigsimp(jac.det(method="berkowitz"))
    adjugate = jac.adjugate().applyfunc(lambda e: sp.expand(TR8(sp.expand(e))))
    jac_inv = adjugate / det
    jac_inv_dot = -jac_inv * jac_dot * jac_inv
    return Kinematics(x, jac, jac_dot, det, jac_inv, jac_inv_dot)
