"""Pinocchio as referee: a shipped robot description rebuilt as a `pinocchio.Model`.

The model is built from the `RobotDescription` alone, never from `derive`'s symbolic
model, so that agreement with the generated functions means something; a robot imported
from URDF is built by `pinocchio.buildModelFromUrdf` straight from the same URDF file,
so that Pinocchio's own parser checks ours as well.

Every description maps onto Pinocchio one to one: joint i is a revolute (or prismatic)
joint about (along) its axis, placed at its origin (xyz and rpy, Pinocchio's own
`rpyToMatrix`) in its parent joint's frame; the link's body is appended to it with its
mass, centre of mass and inertia about the centre of mass; the reflected rotor inertia
goes to ``model.armature`` (added to the diagonal of H by `pinocchio.crba` and to the
torque by `pinocchio.rnea`), and an operational frame sits at the tool frame. Viscous
friction is left out: Pinocchio's RNEA has no D q̇ term.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from derive import RobotDescription

TOOL_FRAME = "tool"


def _placement(xyz, rpy) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*(float(a) for a in rpy)), np.array(xyz, dtype=float))


def _joint_model(joint) -> pin.JointModel:
    axis = np.array(joint.axis, dtype=float)
    if joint.type == "prismatic":
        return pin.JointModelPrismaticUnaligned(axis)
    if tuple(joint.axis) == (0.0, 0.0, 1.0):
        return pin.JointModelRZ()
    return pin.JointModelRevoluteUnaligned(axis)


def build_model(desc: RobotDescription, from_urdf: bool = True) -> pin.Model:
    """The Pinocchio model of a description, with a ``tool`` frame; a URDF import is read
    from its file by Pinocchio unless ``from_urdf`` is false."""
    if desc.chain == "urdf" and from_urdf:
        return _from_urdf(desc)
    model = pin.Model()
    model.name = desc.name
    joint_id = 0  # the universe
    for joint in desc.joints:
        joint_id = model.addJoint(joint_id, _joint_model(joint),
                                  _placement(joint.origin_xyz, joint.origin_rpy), joint.name)
        inertia = pin.Inertia(joint.mass, np.array(joint.com), np.array(joint.inertia))
        model.appendBodyToJoint(joint_id, inertia, pin.SE3.Identity())
    return _finish(model, desc, joint_id, _placement(desc.tool_xyz, desc.tool_rpy))


def _from_urdf(desc: RobotDescription) -> pin.Model:
    """`buildModelFromUrdf` of the description's URDF, its locked joints (fingers, mimic
    joints, ``lock = {...}``) removed at their values by `buildReducedModel`; tool = the
    frame of its tool link (Pinocchio keeps every URDF link as a frame on its joint)."""
    model = pin.buildModelFromUrdf(desc.urdf_path)
    if desc.locked:
        links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
        ids = {name: model.getJointId(name) for name, _ in desc.locked}
        q_locked = pin.neutral(model)
        for name, value in desc.locked:
            joint = model.joints[ids[name]]
            assert joint.nq == 1, f"{name}: a locked joint with {joint.nq} coordinates"
            q_locked[joint.idx_q] = value
        for i, frame in enumerate(model.frames):  # a joint named like a link (SO-ARM100's
            if frame.type == pin.FrameType.JOINT and frame.name in links:  # "gripper"):
                model.names[model.getJointId(frame.name)] = frame.name + "#joint"
                frame.name += "#joint"  # buildReducedModel looks frames up by name alone
                model.frames[i] = frame
        model = pin.buildReducedModel(model, list(ids.values()), q_locked)
    assert [model.names[i] for i in range(1, model.njoints)] == [j.name for j in desc.joints]
    frame = model.frames[model.getFrameId(desc.tool_link)]
    return _finish(model, desc, frame.parentJoint, pin.SE3(frame.placement))


def _finish(model: pin.Model, desc: RobotDescription, joint_id: int,
            tool: pin.SE3) -> pin.Model:
    model.armature = np.array([joint.rotor_inertia for joint in desc.joints])
    model.gravity = pin.Motion(desc.gravity * np.array(desc.gravity_direction, dtype=float),
                               np.zeros(3))
    model.addFrame(pin.Frame(TOOL_FRAME, joint_id, tool, pin.FrameType.OP_FRAME), False)
    return model


@dataclass
class Reference:
    """A Pinocchio model with its workspace: numpy-in, numpy-out like the generated API."""

    model: pin.Model
    data: pin.Data
    tool: int

    @classmethod
    def from_description(cls, desc: RobotDescription, from_urdf: bool = True) -> Reference:
        model = build_model(desc, from_urdf)
        return cls(model, model.createData(), model.getFrameId(TOOL_FRAME))

    def with_tool_mass(self, mass: float) -> Reference:
        """The same arm carrying a point mass at the tool frame's origin (a payload)."""
        model = self.model.copy()
        tool = model.frames[self.tool]
        model.appendBodyToJoint(tool.parentJoint,
                                pin.Inertia(mass, tool.placement.translation, np.zeros((3, 3))),
                                pin.SE3.Identity())
        return Reference(model, model.createData(), self.tool)

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """H(q) incl. armature; `crba` fills the upper triangle only, so symmetrise."""
        upper = np.triu(pin.crba(self.model, self.data, q))
        return upper + np.triu(upper, 1).T

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) of the Lagrangian dynamics (`computeCoriolisMatrix`)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, qd).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (`computeGeneralizedGravity`)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def coriolis_gravity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + g(q): RNEA at zero acceleration."""
        return pin.rnea(self.model, self.data, q, qd, np.zeros(self.model.nv)).copy()

    def inertia_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Ḣ(q, q̇) exactly: column j is ∂(H(q) eⱼ)/∂q · q̇, the RNEA derivative at v = 0,
        a = eⱼ without gravity (the armature is constant)."""
        n = self.model.nv
        weightless = self.model.copy()
        weightless.gravity = pin.Motion.Zero()
        data = weightless.createData()
        out = np.empty((n, n))
        for j in range(n):
            dtau_dq, _, _ = pin.computeRNEADerivatives(weightless, data, q, np.zeros(n),
                                                       np.eye(n)[j])
            out[:, j] = dtau_dq @ qd
        return out

    def tool_placement(self, q: np.ndarray) -> pin.SE3:
        """Placement of the tool frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.tool])

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x n geometric Jacobian of the tool point, LOCAL_WORLD_ALIGNED: [v; ω]."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)


def rotation_of(representation: str, angles: np.ndarray) -> np.ndarray:
    """R from ZYZ Euler angles or roll-pitch-yaw (written here independently of derive)."""
    def rx(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    if representation == "zyz":
        return rz(angles[0]) @ ry(angles[1]) @ rz(angles[2])
    if representation == "rpy":
        return rz(angles[2]) @ ry(angles[1]) @ rx(angles[0])
    raise ValueError(representation)


def angular_rate_map(representation: str, angles: np.ndarray) -> np.ndarray:
    """T(φ) with ω = T(φ) φ̇: the textbook closed forms (Siciliano et al., Sec. 3.6)."""
    if representation == "zyz":
        f, t, _ = angles
        return np.array([[0.0, -math.sin(f), math.cos(f) * math.sin(t)],
                         [0.0, math.cos(f), math.sin(f) * math.sin(t)],
                         [1.0, 0.0, math.cos(t)]])
    _, p, y = angles
    return np.array([[math.cos(y) * math.cos(p), -math.sin(y), 0.0],
                     [math.sin(y) * math.cos(p), math.cos(y), 0.0],
                     [-math.sin(p), 0.0, 1.0]])


def time_pinocchio_batch(desc: RobotDescription,
                         states: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    """Seconds Pinocchio takes for a batch, one Python-level call per state.

    ``states`` is ``(q, qd)``, each an (N, n) array. Keys: ``"H"`` (`crba`), ``"C_qd"``
    (C q̇ as RNEA at zero acceleration on a copy of the model without gravity: Pinocchio's
    O(n) way to it), ``"C"`` (the matrix, `computeCoriolisMatrix`) and ``"g"``
    (`computeGeneralizedGravity`). Workspaces are allocated before the clocks start.
    """
    q_all, qd_all = (np.ascontiguousarray(a, dtype=float) for a in states)
    model = build_model(desc)
    weightless = build_model(desc)
    weightless.gravity = pin.Motion.Zero()
    data, weightless_data = model.createData(), weightless.createData()
    zero = np.zeros(model.nv)
    rows = list(zip(q_all, qd_all, strict=True))

    def clock(step) -> float:
        start = time.perf_counter()
        for q, qd in rows:
            step(q, qd)
        return time.perf_counter() - start

    return {
        "H": clock(lambda q, qd: pin.crba(model, data, q)),
        "C_qd": clock(lambda q, qd: pin.rnea(weightless, weightless_data, q, qd, zero)),
        "C": clock(lambda q, qd: pin.computeCoriolisMatrix(model, data, q, qd)),
        "g": clock(lambda q, qd: pin.computeGeneralizedGravity(model, data, q)),
    }
