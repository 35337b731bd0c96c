"""Minimal orientation representations φ for the analytical Jacobian, eq. (3).

x = [p; φ] with φ ∈ R^m a minimal representation of the tool rotation R(q). The angular
velocity ω (what the geometric Jacobian gives) and φ̇ are related by ω = T(φ) φ̇, so

    J_A(q) = blockdiag(I, T(φ(q))⁻¹) J_geometric(q).

T(φ)⁻¹ is written here directly in the entries of R (no atan2 inside the Jacobian), and
each representation has singularities of its own, where T is not invertible although the
arm may be far from any kinematic singularity. ``singularity_measure`` is a number in
[0, 1] that vanishes there; the conditioning of J_A (``n / (|J_A|_F |J_A⁻¹|_F)``) vanishes
at both kinds, and the generated ``singularity`` function reports the two apart.

- ``planar``: φ = rotation angle about the base z axis, ω_z = φ̇, T = 1: no singularity.
  For a chain of revolute joints about the base z axis, φ = Σ ±q_i + φ₀ exactly
  (no wrap-around at ±π).
- ``zyz`` (Euler angles, Siciliano et al. Sec. 2.4.1): R = Rz(φ) Ry(ϑ) Rz(ψ),
  T = [[0, −sφ, cφ sϑ], [0, cφ, sφ sϑ], [1, 0, cϑ]], det T = −sin ϑ. Singular when the
  tool z axis is parallel to the base z axis (ϑ = 0 or π); measure sin ϑ ∈ [0, 1]
  (ϑ is taken in [0, π]).
- ``rpy`` (roll-pitch-yaw about fixed x, y, z; the URDF convention):
  R = Rz(yaw) Ry(pitch) Rx(roll), φ = (roll, pitch, yaw),
  T = [[cy cp, −sy, 0], [sy cp, cy, 0], [−sp, 0, 1]], det T = cos(pitch). Singular when
  the tool x axis is parallel to the base z axis (pitch = ±π/2); measure cos(pitch) ∈ [0, 1]
  (pitch is taken in [−π/2, π/2]).

The angles come from atan2 of entries of R, so they jump by 2π where the
representation's branch cut is crossed (|φ_i| = π, for zyz φ and ψ, for rpy roll and
yaw): a trajectory must stay clear of it as well (the pre-flight check tests both).

On the singularity itself only φ + ψ (ZYZ, ϑ = 0), φ − ψ (ϑ = π) or yaw ∓ roll (RPY)
is defined, and atan2(0, 0) of the generic formulas would give any pair. Convention:
close to it (measure below 1e-8, where the generic formulas lose their digits to
rounding), ψ = 0 (ZYZ) or roll = 0 (RPY), and the other angle is the rotation about
the base z axis read from the second column of R, atan2(−R₀₁, R₁₁). The
angles then always rebuild R (to about the threshold). The switch is written with
``sign`` and ``Abs`` (the step function sign(|d| + d) ∈ {0, 1}), so that it passes the
SymPy → CasADi bridge as plain arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

#: the stated convention holds where the measure squared is below this (measure 1e-8)
SINGULAR_MEASURE_SQUARED = sp.Rational(1, 10**16)


@dataclass(frozen=True)
class Orientation:
    """φ(R), T(φ)⁻¹ in terms of R, and the distance to the representation singularity."""

    name: str
    angles: sp.Matrix  # φ(q), m x 1
    rate_map_inverse: sp.Matrix  # T⁻¹: φ̇ = T⁻¹ ω, m x 3 (1 x 3 for planar)
    singularity_measure: sp.Expr  # in [0, 1], 0 at the representation singularity
    # (k, e): T⁻¹ R eₖ = e exactly (R's orthonormal columns), which T⁻¹'s entries only
    # give after cancellations: a joint turning about the tool's axis k moves one angle
    # at unit rate (ZYZ: ψ about the tool z axis; RPY: roll about the tool x axis).
    fixed_axis: tuple[int, tuple[int, int, int]] | None = None


def _regular(measure_squared: sp.Expr) -> sp.Expr:
    """1 where the measure exceeds 1e-8, else 0: sign(|d| + d) with d = m² − 1e-16."""
    d = measure_squared - SINGULAR_MEASURE_SQUARED
    return sp.sign(sp.Abs(d) + d)


def _switched_angle(w: sp.Expr, y: sp.Expr, x: sp.Expr, rot: sp.Matrix) -> sp.Expr:
    """atan2(y, x) where w = 1, the angle about the base z axis on the singularity,
    atan2(−R₀₁, R₁₁), where w = 0: one atan2 of the switched arguments (w ∈ {0, 1}
    exactly, so w·y + (1 − w)·(−R₀₁) is y or −R₀₁ exactly; a y of −0 becomes +0, which
    moves the angle only on the branch cut, x < 0, from −π to π)."""
    return sp.atan2(w * y - (1 - w) * rot[0, 1], w * x + (1 - w) * rot[1, 1])


def zyz(rot: sp.Matrix) -> Orientation:
    a, b, c = rot[0, 2], rot[1, 2], rot[2, 2]
    s2 = a**2 + b**2
    s = sp.sqrt(s2)
    w = _regular(s2)
    phi = _switched_angle(w, b, a, rot)
    angles = sp.Matrix([phi, sp.atan2(s, c), w * sp.atan2(rot[2, 1], -rot[2, 0])])
    t_inv = sp.Matrix([[-a * c / s2, -b * c / s2, 1], [-b / s, a / s, 0], [a / s2, b / s2, 0]])
    return Orientation("zyz", angles, t_inv, s, (2, (0, 0, 1)))


def rpy(rot: sp.Matrix) -> Orientation:
    a, b, c = rot[0, 0], rot[1, 0], rot[2, 0]
    k = a**2 + b**2
    cp = sp.sqrt(k)
    w = _regular(k)
    yaw = _switched_angle(w, b, a, rot)
    angles = sp.Matrix([w * sp.atan2(rot[2, 1], rot[2, 2]), sp.atan2(-c, cp), yaw])
    t_inv = sp.Matrix([[a / k, b / k, 0], [-b / cp, a / cp, 0], [-c * a / k, -c * b / k, 1]])
    return Orientation("rpy", angles, t_inv, cp, (0, (1, 0, 0)))


def planar(angle: sp.Expr) -> Orientation:
    return Orientation("planar", sp.Matrix([angle]), sp.Matrix([[0, 0, 1]]), sp.S.One)


def rate_map(name: str, angles) -> list[list[float]]:
    """T(φ) numerically (ω = T φ̇), for checks and for the pre-flight report."""
    import math

    if name == "planar":
        return [[1.0]]
    if name == "zyz":
        f, t, _ = angles
        return [[0.0, -math.sin(f), math.cos(f) * math.sin(t)],
                [0.0, math.cos(f), math.sin(f) * math.sin(t)],
                [1.0, 0.0, math.cos(t)]]
    _, p, y = angles
    return [[math.cos(y) * math.cos(p), -math.sin(y), 0.0],
            [math.sin(y) * math.cos(p), math.cos(y), 0.0],
            [-math.sin(p), 0.0, 1.0]]
