"""Pinocchio as referee: a shipped robot description rebuilt as a `pinocchio.Model`.

The model is built from the `RobotDescription` alone, never from `derive`'s symbolic
model, so that agreement with the generated functions means something. The planar chain
maps onto Pinocchio one to one: joint i is a revolute-Z joint whose frame is link frame i
(placed at the previous link's length along the previous link's x axis), the link's body
is appended to it with its mass, centre of mass and inertia about the centre of mass, the
reflected rotor inertia goes to ``model.armature`` (added to the diagonal of H by
`pinocchio.crba` and to the torque by `pinocchio.rnea`), and an operational frame sits at
the tool point. Viscous friction is left out: Pinocchio's RNEA has no D q̇ term.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from derive import RobotDescription

TOOL_FRAME = "tool"


def _translation_x(length: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))


def build_model(desc: RobotDescription) -> pin.Model:
    """The Pinocchio model of a planar chain description, with a ``tool`` frame."""
    if desc.chain != "planar":
        raise ValueError(f"{desc.path}: chain {desc.chain!r}: only 'planar' is mapped")
    model = pin.Model()
    model.name = desc.name
    joint_id = 0  # the universe
    offset = 0.0  # link frame i sits at the previous link's length along its x axis
    for joint in desc.joints:
        joint_id = model.addJoint(joint_id, pin.JointModelRZ(), _translation_x(offset),
                                  joint.name)
        inertia = pin.Inertia(joint.mass, np.array(joint.com), np.array(joint.inertia))
        model.appendBodyToJoint(joint_id, inertia, pin.SE3.Identity())
        offset = joint.length
    model.armature = np.array([joint.rotor_inertia for joint in desc.joints])
    model.gravity = pin.Motion(desc.gravity * np.array(desc.gravity_direction, dtype=float),
                               np.zeros(3))
    tool = pin.Frame(TOOL_FRAME, joint_id, _translation_x(offset), pin.FrameType.OP_FRAME)
    model.addFrame(tool, False)
    return model


@dataclass
class Reference:
    """A Pinocchio model with its workspace: numpy-in, numpy-out like the generated API."""

    model: pin.Model
    data: pin.Data
    tool: int

    @classmethod
    def from_description(cls, desc: RobotDescription) -> Reference:
        model = build_model(desc)
        return cls(model, model.createData(), model.getFrameId(TOOL_FRAME))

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

    def tool_placement(self, q: np.ndarray) -> pin.SE3:
        """Placement of the tool frame in the base frame."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[self.tool])

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x n geometric Jacobian of the tool point, LOCAL_WORLD_ALIGNED: [v; ω]."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)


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
