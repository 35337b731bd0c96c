"""Denavit–Hartenberg tables, standard and modified, as joint origins of the description.

Standard (distal) DH, one row per joint i (Spong; Siciliano et al., Sec. 2.8.2):

    DH_i = DH_{i-1} · Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i),

with q_i added to θ_i (revolute) or d_i (prismatic). The joint motion Rz(q) or Tz(q)
commutes with Rz(θ) Tz(d), so DH_i = DH_{i-1} · M_i(q_i) · F_i with the constant
F_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i). In the description's form (origin, then motion)
joint frame i is DH frame i − 1 moved by M_i, its origin in joint frame i − 1 is F_{i−1}
(F_0 = identity), and DH frame i is F_i in joint frame i: link data given in DH frame i
(the table's convention) are carried over by F_i.

Modified (proximal) DH (Craig, "Introduction to Robotics", Sec. 3.4), the row of joint
i holding α_{i−1}, a_{i−1}, θ_i, d_i:

    MDH_i = MDH_{i-1} · Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i) · M_i(q_i),

so joint frame i *is* MDH frame i and its origin is Rx(α) Tx(a) Rz(θ) Tz(d).

The rotations use :mod:`derive.transforms`, so twists that are multiples of π/2 stay
exact and the origin of every joint is an exact xyz + rpy.
"""

from __future__ import annotations

from dataclasses import dataclass

from .description_types import Joint
from .transforms import Matrix3, Transform, Vector3, rot_x, rot_z, rotation, trans


@dataclass(frozen=True)
class DhRow:
    """One row of a DH table (angles in rad) with the link it moves, in its DH frame."""

    name: str
    type: str
    a: float
    alpha: float
    d: float
    theta: float
    mass: float
    com: Vector3
    inertia: Matrix3
    actuator: dict
    sources: tuple


def standard_link(row: DhRow) -> Transform:
    """F_i = Rz(θ_i) Tz(d_i) Tx(a_i) Rx(α_i)."""
    return rotation(rot_z(row.theta)) @ trans(z=row.d) @ trans(x=row.a) @ rotation(
        rot_x(row.alpha))


def modified_link(row: DhRow) -> Transform:
    """Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ_i) Tz(d_i)."""
    return rotation(rot_x(row.alpha)) @ trans(x=row.a) @ rotation(rot_z(row.theta)) @ trans(
        z=row.d)


def dh_chain(rows: list[DhRow], tool: Transform, modified: bool):
    """Joints of the description and the tool frame in the last joint frame.

    ``tool`` is given in the last DH frame (standard) or the last MDH frame (modified).
    """
    joints = []
    previous = Transform()  # standard DH: F_{i-1}, the origin of joint frame i
    for row in rows:
        if modified:
            origin, body = modified_link(row), Transform()
        else:
            origin, body = previous, standard_link(row)
            previous = body
        xyz, rpy = origin.xyz_rpy()
        joints.append(Joint(
            name=row.name, type=row.type, origin_xyz=xyz, origin_rpy=rpy,
            axis=(0.0, 0.0, 1.0), mass=row.mass, com=body.point(row.com),
            inertia=body.rotate_inertia(row.inertia), **row.actuator, sources=row.sources))
    return tuple(joints), previous @ tool
