"""The description types every reader builds: joints, the robot, and the error they raise.

The TOML reader (:mod:`derive.description`), the DH tables (:mod:`derive.dh`) and the URDF
import (:mod:`derive.urdf`) all produce these; the validator in :mod:`derive.description`
consumes them. This module imports nothing from the readers, so data flows one way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .transforms import Matrix3, Transform, Vector3

__all__ = ["DescriptionError", "Joint", "Matrix3", "RobotDescription", "Vector3"]


class DescriptionError(ValueError):
    """A robot description broke a rule; the message names file, field and rule."""

    def __init__(self, source: str, field: str, rule: str):
        self.source = source
        self.field = field
        self.rule = rule
        super().__init__(f"{source}: {field}: {rule}")


@dataclass(frozen=True)
class Joint:
    """One joint and the link it moves.

    Frames: joint frame i is its parent's frame (joint frame i − 1, or the base frame for
    i = 1) moved by the fixed ``origin`` (translation ``origin_xyz``, then rotation
    R = Rz(y) Ry(p) Rx(r) of ``origin_rpy``), then by the joint motion: a rotation by q_i
    about ``axis`` (revolute, continuous) or a translation by q_i along it (prismatic).
    The link's ``com`` and ``inertia`` (3x3, about the COM) are in joint frame i.

    For a planar chain, joint frame i sits on joint axis i with x along the link towards
    joint i + 1: ``origin_xyz = (l_{i-1}, 0, 0)``, ``axis = (0, 0, 1)``.
    """

    name: str
    type: str
    origin_xyz: Vector3
    origin_rpy: Vector3
    axis: Vector3
    mass: float
    com: Vector3
    inertia: Matrix3
    rotor_inertia: float
    viscous_friction: float
    coulomb_friction: float
    lower: float
    upper: float
    velocity_limit: float
    torque_per_volt: float
    voltage_limit: float
    encoder_counts: int
    sources: tuple[tuple[str, str], ...]

    @property
    def origin(self) -> Transform:
        return Transform.from_xyz_rpy(self.origin_xyz, self.origin_rpy)

    @property
    def revolute(self) -> bool:
        return self.type != "prismatic"

    @property
    def encoder_resolution(self) -> float:
        """One encoder count in joint units: 2π / ``encoder_counts`` rad (counts per
        revolution) for a revolute joint, 1 / ``encoder_counts`` m (counts per metre)
        for a prismatic one."""
        return (2.0 * math.pi if self.revolute else 1.0) / self.encoder_counts


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (immutable, SI units).

    ``tool_xyz``/``tool_rpy``: the tool frame (whose origin and orientation x(q)
    describes) in the last joint frame. ``locked``: URDF joints held fixed (joint name,
    value), either by ``lock = {...}`` or because they are off the base-to-tool path;
    ``notices``: what the import decided on its own (tool frame rule, locked joints,
    renamed robot, inconsistent inertias), for the caller to print.
    """

    name: str
    title: str
    chain: str
    task: str
    gravity: float
    gravity_direction: tuple[int, int, int]
    joints: tuple[Joint, ...]
    tool_xyz: Vector3
    tool_rpy: Vector3
    sources: tuple[tuple[str, str], ...]
    path: str
    sha256: str
    urdf_path: str = ""  # URDF imports: the file and the link whose frame is the tool
    mjcf_path: str = ""  # MJCF imports: the file (tool_link: the body, or site:<name>)
    tool_link: str = ""
    locked: tuple[tuple[str, float], ...] = ()
    notices: tuple[str, ...] = ()

    @property
    def dof(self) -> int:
        return len(self.joints)

    @property
    def tool(self) -> Transform:
        return Transform.from_xyz_rpy(self.tool_xyz, self.tool_rpy)

    @property
    def link_lengths(self) -> tuple[float, ...]:
        """Planar chains: l_i, the distance from joint i to joint i + 1 (or the tool)."""
        ends = [j.origin_xyz[0] for j in self.joints[1:]] + [self.tool_xyz[0]]
        return tuple(ends)
