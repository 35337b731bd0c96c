"""Rigid transforms in floating point that keep right angles exact.

Descriptions hold plain floats (they stay SymPy-free and hashable). A twist written as
``1.5707963267948966`` must still give cos = 0 exactly, not 6e-17: docs/DESIGN.md measured
trees five times larger when such crumbs survive into the derivation. So an angle is
treated as the multiple k·π/2 nearest to it (cos and sin exactly 0 or ±1) when

- it is within :data:`SNAP_TOLERANCE` (1e-12) of k·π/2, or
- it is k·π/2 *as published*: its shortest decimal form (``repr``, which gives back the
  digits a file wrote) has d ≥ :data:`PUBLISHED_DECIMALS` (10) digits after the point,
  and k·π/2 rounded to d decimals is that number. URDFs write π/2 as ``1.57079632679``
  (4.9e-12 off) and π as ``3.14159265359``; those crumbs doubled the Kinova's code.

:func:`derive.kinematics.exact_angle` makes the same decision on the SymPy side. Angles
further away are kept as they are (``1.570796327``, nine decimals and 3.2e-10 off, is
kept: the rule trusts only literals whose rounding moves them by at most 5e-11). The
digits are those of the float (a file's trailing zeros are not seen: ``1.57079632680``
counts as the ten-decimal ``1.5707963268``, which is π/2 to ten decimals).

The referee: Pinocchio reads the published numbers themselves (its own URDF parser), so
a snapped angle differs from its robot by at most 5e-11 rad; the model must still agree
with it to 1e-9 in H, C q̇ + g and τ (tests/test_constants.py, on UR5).

Rotations compose by the URDF convention: ``rpy = (r, p, y)`` is R = Rz(y) Ry(p) Rx(r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SNAP_TOLERANCE = 1e-12
PUBLISHED_DECIMALS = 10

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float],
                tuple[float, float, float]]
Vector3 = tuple[float, float, float]


def printed_decimals(value: float) -> int:
    """Digits after the decimal point of the shortest decimal that reads back as ``value``
    (``repr``: 1.57079632679 → 11, 1e-05 → 5)."""
    text = repr(abs(float(value))).lower()
    mantissa, _, exponent = text.partition("e")
    fraction = len(mantissa.partition(".")[2].rstrip("0"))
    return max(0, fraction - int(exponent or 0))


def quarter_turns(angle: float) -> int | None:
    """k when ``angle`` is k·π/2 to SNAP_TOLERANCE or as published (module doc), else None."""
    k = round(angle / (math.pi / 2))
    exact = k * (math.pi / 2)
    if abs(angle - exact) <= SNAP_TOLERANCE:
        return k
    digits = printed_decimals(angle)
    if digits >= PUBLISHED_DECIMALS and round(exact, digits) == angle:
        return k
    return None


def snap_angle(angle: float) -> float:
    """``angle``, or the float nearest to k·π/2 when it is that multiple (see above)."""
    k = quarter_turns(angle)
    return angle if k is None else k * (math.pi / 2)


def cos_sin(angle: float) -> tuple[float, float]:
    """(cos, sin), exactly 0 or ±1 at multiples of π/2."""
    k = quarter_turns(angle)
    if k is None:
        return math.cos(angle), math.sin(angle)
    return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[k % 4]


def rot_x(a: float) -> Matrix3:
    c, s = cos_sin(a)
    return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))


def rot_y(a: float) -> Matrix3:
    c, s = cos_sin(a)
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


def rot_z(a: float) -> Matrix3:
    c, s = cos_sin(a)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def _clean(v: float) -> float:
    return 0.0 if v == 0.0 else v  # no negative zeros in descriptions or hashes


def matmul(a: Matrix3, b: Matrix3) -> Matrix3:
    return tuple(tuple(_clean(sum(a[r][k] * b[k][c] for k in range(3))) for c in range(3))
                 for r in range(3))


def transpose(a: Matrix3) -> Matrix3:
    return tuple(tuple(a[c][r] for c in range(3)) for r in range(3))


def apply(a: Matrix3, v: Vector3) -> Vector3:
    return tuple(_clean(sum(a[r][k] * v[k] for k in range(3))) for r in range(3))


def rpy_matrix(rpy: Vector3) -> Matrix3:
    """R = Rz(y) Ry(p) Rx(r) (URDF)."""
    return matmul(rot_z(rpy[2]), matmul(rot_y(rpy[1]), rot_x(rpy[0])))


def matrix_rpy(rot: Matrix3) -> Vector3:
    """(r, p, y) with Rz(y) Ry(p) Rx(r) = rot, p in [-π/2, π/2]; r = 0 at gimbal lock."""
    sp = -rot[2][0]
    if abs(sp) >= 1.0 - SNAP_TOLERANCE:
        pitch = math.copysign(math.pi / 2, sp)
        yaw = math.atan2(-rot[0][1], rot[1][1])
        return (0.0, pitch, _clean(snap_angle(yaw)))
    roll = math.atan2(rot[2][1], rot[2][2])
    pitch = math.atan2(sp, math.hypot(rot[2][1], rot[2][2]))
    yaw = math.atan2(rot[1][0], rot[0][0])
    return tuple(_clean(snap_angle(a)) for a in (roll, pitch, yaw))


def axis_rotation(axis: Vector3, angle: float) -> Matrix3:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues), exact at k·π/2 about
    a coordinate axis: R = cI + s[a]ₓ + (1 − c) a aᵀ."""
    c, s = cos_sin(angle)
    x, y, z = axis
    t = 1.0 - c
    return ((_clean(c + t * x * x), _clean(t * x * y - s * z), _clean(t * x * z + s * y)),
            (_clean(t * x * y + s * z), _clean(c + t * y * y), _clean(t * y * z - s * x)),
            (_clean(t * x * z - s * y), _clean(t * y * z + s * x), _clean(c + t * z * z)))


@dataclass(frozen=True)
class Transform:
    """A rigid transform p ↦ R p + t (of a child frame in its parent frame)."""

    rotation: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    translation: Vector3 = (0.0, 0.0, 0.0)

    @classmethod
    def from_xyz_rpy(cls, xyz: Vector3, rpy: Vector3) -> Transform:
        return cls(rpy_matrix(rpy), tuple(_clean(float(v)) for v in xyz))

    def __matmul__(self, other: Transform) -> Transform:
        return Transform(matmul(self.rotation, other.rotation),
                         tuple(_clean(a + b) for a, b in zip(apply(self.rotation,
                                                                   other.translation),
                                                             self.translation)))

    def point(self, v: Vector3) -> Vector3:
        return tuple(_clean(a + b) for a, b in zip(apply(self.rotation, v), self.translation))

    def rotate_inertia(self, inertia: Matrix3) -> Matrix3:
        """R I Rᵀ: an inertia tensor given in the child frame, in parent axes."""
        return matmul(self.rotation, matmul(inertia, transpose(self.rotation)))

    def xyz_rpy(self) -> tuple[Vector3, Vector3]:
        return self.translation, matrix_rpy(self.rotation)


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Transform:
    return Transform(translation=(_clean(x), _clean(y), _clean(z)))


def rotation(rot: Matrix3) -> Transform:
    return Transform(rotation=rot)


def combine_bodies(bodies: list[tuple[float, Vector3, Matrix3]]) -> tuple[float, Vector3,
                                                                          Matrix3]:
    """One rigid body from several (mass, COM, inertia about COM), all in one frame
    (none, or all massless: mass 0 at the origin)."""
    mass = sum(m for m, _, _ in bodies)
    if mass == 0.0:  # massless: no COM; the inertias (if any) add up as they are
        com = (0.0, 0.0, 0.0)
    else:
        com = tuple(_clean(sum(m * c[a] for m, c, _ in bodies) / mass) for a in range(3))
    inertia = [[0.0] * 3 for _ in range(3)]
    for m, c, ic in bodies:
        d = [c[a] - com[a] for a in range(3)]
        dd = sum(v * v for v in d)
        for r in range(3):
            for k in range(3):
                inertia[r][k] += ic[r][k] + m * ((dd if r == k else 0.0) - d[r] * d[k])
    return mass, com, tuple(tuple(_clean(v) for v in row) for row in inertia)
