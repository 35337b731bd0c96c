"""Plain-float rigid-body checks of a description: inertia tensors and H(q) > 0.

A link may be massless, or have a zero or semi-definite inertia (a thin rod, a marker
frame), as long as the joint-space inertia matrix H(q) of eq. (1) stays positive
definite (Property 1). :func:`joint_space_inertia` computes H(q) numerically, without
SymPy, as Σ_k m_k J_v,kᵀ J_v,k + J_ω,kᵀ R_k I_k R_kᵀ J_ω,k + diag(rotor inertia), with the
COM Jacobians of every link; :func:`mass_matrix_problem` factors it at a few
configurations and names the first joint whose pivot vanishes.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

from .description_types import Joint, Matrix3, Vector3
from .transforms import Transform, apply, axis_rotation

#: configurations H(q) is factored at: q = 0 (clipped into the limits), then these many
#: drawn uniformly within the limits from a fixed seed
RANDOM_CONFIGURATIONS = 4
_SEED = 20060601


def symmetric_eigenvalues(a: Matrix3) -> tuple[float, float, float]:
    """Eigenvalues of a symmetric 3x3 matrix, ascending (the trigonometric closed form)."""
    p1 = a[0][1] ** 2 + a[0][2] ** 2 + a[1][2] ** 2
    mean = (a[0][0] + a[1][1] + a[2][2]) / 3.0
    if p1 == 0.0:
        return tuple(sorted((a[0][0], a[1][1], a[2][2])))
    p2 = sum((a[i][i] - mean) ** 2 for i in range(3)) + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b = [[(a[r][k] - (mean if r == k else 0.0)) / p for k in range(3)] for r in range(3)]
    det = (b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
           - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
           + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]))
    phi = math.acos(max(-1.0, min(1.0, det / 2.0))) / 3.0
    big = mean + 2.0 * p * math.cos(phi)
    small = mean + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return (small, 3.0 * mean - big - small, big)


def _tolerance(a: Matrix3) -> float:
    return 1e-12 * max(1e-300, max(abs(v) for row in a for v in row))


def is_semidefinite(a: Matrix3) -> bool:
    """No eigenvalue below −1e-12 times the largest entry."""
    return symmetric_eigenvalues(a)[0] >= -_tolerance(a)


def violates_triangle_inequality(a: Matrix3) -> bool:
    """Principal moments with I_j + I_k < I_l: no mass distribution has this inertia.

    The second moment ∫ r rᵀ dm = tr(I)/2 · 1 − I must be positive semi-definite; its
    eigenvalues are (I_j + I_k − I_l)/2. Tolerance: 1e-6 of the trace (URDF values are
    rounded).
    """
    trace = a[0][0] + a[1][1] + a[2][2]
    moments = symmetric_eigenvalues(a)
    return any(trace / 2.0 - m < -1e-6 * abs(trace) for m in moments)


def _motion(joint: Joint, q: float) -> Transform:
    if joint.revolute:
        return Transform(rotation=axis_rotation(joint.axis, q))
    return Transform(translation=tuple(q * v for v in joint.axis))


def joint_space_inertia(joints: Sequence[Joint], q: Sequence[float]) -> list[list[float]]:
    """H(q) of eq. (1) in plain floats (links and rotors; base frame is joint 0's parent)."""
    n = len(joints)
    frame = Transform()
    axes: list[Vector3] = []
    points: list[Vector3] = []
    H = [[0.0] * n for _ in range(n)]
    for k, joint in enumerate(joints):
        frame = frame @ joint.origin
        axes.append(apply(frame.rotation, joint.axis))
        points.append(frame.translation)
        frame = frame @ _motion(joint, q[k])
        com = frame.point(joint.com)
        inertia = frame.rotate_inertia(joint.inertia)
        jv, jw = [], []
        for i in range(k + 1):
            z = axes[i]
            if joints[i].revolute:
                r = tuple(com[a] - points[i][a] for a in range(3))
                jv.append((z[1] * r[2] - z[2] * r[1], z[2] * r[0] - z[0] * r[2],
                           z[0] * r[1] - z[1] * r[0]))
                jw.append(z)
            else:
                jv.append(z)
                jw.append((0.0, 0.0, 0.0))
        for i in range(k + 1):
            iw = apply(inertia, jw[i])
            for j in range(k + 1):
                H[i][j] += (joint.mass * sum(jv[i][a] * jv[j][a] for a in range(3))
                            + sum(iw[a] * jw[j][a] for a in range(3)))
    for k, joint in enumerate(joints):
        H[k][k] += joint.rotor_inertia
    return H


def _configurations(joints: Sequence[Joint]) -> list[list[float]]:
    def bounds(j: Joint) -> tuple[float, float]:
        lo = j.lower if math.isfinite(j.lower) else -math.pi
        hi = j.upper if math.isfinite(j.upper) else math.pi
        return lo, hi

    rng = random.Random(_SEED)
    zero = [min(max(0.0, bounds(j)[0]), bounds(j)[1]) for j in joints]
    return [zero] + [[rng.uniform(*bounds(j)) for j in joints]
                     for _ in range(RANDOM_CONFIGURATIONS)]


def mass_matrix_problem(joints: Sequence[Joint]) -> tuple[int, list[float]] | None:
    """(index of the first joint whose LDLᵀ pivot of H(q) vanishes, q), or None when H is
    positive definite at every configuration tried (relative pivot tolerance 1e-10)."""
    for q in _configurations(joints):
        H = joint_space_inertia(joints, q)
        n = len(H)
        scale = max(1e-300, max(H[i][i] for i in range(n)))
        L = [[0.0] * n for _ in range(n)]
        d = [0.0] * n
        for j in range(n):
            d[j] = H[j][j] - sum(L[j][k] ** 2 * d[k] for k in range(j))
            if not d[j] > 1e-10 * scale:
                return j, q
            for i in range(j + 1, n):
                L[i][j] = (H[i][j] - sum(L[i][k] * L[j][k] * d[k] for k in range(j))) / d[j]
    return None
