"""Published URDFs as they are: derived, then refereed by Pinocchio reading the same file.

The files in tests/data/urdf/ are vendored unedited (NOTICE there names source, version
and licence). Pinocchio builds its model with its own URDF parser
(`buildModelFromUrdf`) and removes the joints our import locks (fingers, mimic joints,
``lock = {...}``) with `buildReducedModel` at the same values (`pinocchio_reference`).
At random states within the limits, H, C q̇ + g, g, the tool pose and the Jacobian of
the derived model must agree with it to 1e-9. Robots: UR5 (tool0 by the rule), the Panda
with its gripper as seven axes (augmented task [pose; q3]) and with joint 3 locked, the
five-axis SO-ARM100 (px, py, pz, roll, pitch; the jaw locked) and as three axes, a
two-joint arm, the Unitree G1's left arm (pelvis fixed, waist, legs and the other arm
locked; augmented task [pose; q3]), and a made-up seven-joint chain with general
geometry (general7.urdf: arbitrary rpy and axes, the case of the straight-line
kinematics).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from cso_codegen.codegen.functions import build_functions
from derive import derive_model, load_description
from derive.fields import FieldReader
from derive.rigid_bodies import joint_space_inertia
from derive.urdf import urdf_chain

pytest.importorskip("pinocchio", reason="the referee needs Pinocchio (pip package 'pin')")

import pinocchio as pin  # noqa: E402
from pinocchio_reference import Reference, angular_rate_map, rotation_of  # noqa: E402

DATA = Path(__file__).parent / "data" / "urdf"
TOL = 1e-9
STATES = 25
#: (spec file, dof, tool link, locked joints)
ROBOTS = {
    "ur5": ("ur5_robot.urdf", 6, "tool0", ()),
    "panda_augmented": ("panda_augmented.toml", 7, "panda_hand_tcp",
                        ("panda_finger_joint1", "panda_finger_joint2")),
    "panda_locked": ("panda_locked.toml", 6, "panda_hand_tcp",
                     ("panda_finger_joint1", "panda_finger_joint2", "panda_joint3")),
    "so100": ("so100.toml", 5, "gripper", ("gripper",)),
    "so100_position": ("so100_position.toml", 3, "gripper",
                       ("gripper", "wrist_flex", "wrist_roll")),
    "twodofs": ("twodofs.toml", 2, "Tip", ()),
    # the G1 humanoid's left arm, pelvis fixed, the waist locked (augmented task); the
    # legs and the right arm are off the path, locked at 0 by the reader
    "g1_left_arm": ("g1_left_arm.toml", 7, "left_rubber_hand", tuple(sorted(
        [f"{side}_{j}_joint" for side in ("left", "right")
         for j in ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")]
        + [f"right_{j}_joint" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw",
                                        "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")]
        + [f"waist_{j}_joint" for j in ("yaw", "roll", "pitch")]))),
    # made up (derive.bench.general_arm): arbitrary rpy, axes and inertias, 7 joints
    "general7": ("general7.toml", 7, "tool0", ()),
}


def states(desc, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    low = np.array([max(j.lower, -math.pi) for j in desc.joints])
    high = np.array([min(j.upper, math.pi) for j in desc.joints])
    speed = np.array([j.velocity_limit for j in desc.joints])
    return (rng.uniform(low, high, (count, desc.dof)),
            rng.uniform(-speed, speed, (count, desc.dof)))


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    spec, dof, tool, locked = ROBOTS[request.param]
    desc = load_description(DATA / spec)
    assert (desc.name, desc.dof, desc.tool_link) == (request.param, dof, tool)
    assert tuple(name for name, _ in desc.locked) == locked
    fns = build_functions(derive_model(desc), desc.name)
    q, qd = states(desc, STATES, seed=len(desc.name))
    return desc, fns, Reference.from_description(desc), q, qd


def value(fn: ca.Function, *args) -> np.ndarray:
    return np.array(fn(*args), dtype=float)


def agree(ours, theirs, what: str) -> None:
    np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=TOL, err_msg=what)


def test_dynamics_match_pinocchio(robot):
    desc, fns, ref, q, qd = robot
    for qi, qdi in zip(q, qd, strict=True):
        agree(value(fns["inertia"], qi), ref.inertia(qi), "H vs crba")
        agree(value(fns["gravity"], qi).ravel(), ref.gravity(qi), "g vs generalized gravity")
        agree((value(fns["coriolis_velocity"], qi, qdi) + value(fns["gravity"], qi)).ravel(),
              ref.coriolis_gravity(qi, qdi), "C qd + g vs rnea(q, qd, 0)")
    assert np.abs(ref.gravity(q[0])).max() > 1e-2, "g vanishes: the check would be empty"


def test_tool_pose_and_jacobian_match_pinocchio(robot):
    desc, fns, ref, q, _ = robot
    checked = 0
    for qi in q:
        x, J = value(fns["fk"], qi).ravel(), value(fns["jacobian"], qi)
        pose, geometric = ref.tool_placement(qi), ref.tool_jacobian(qi)
        if desc.task == "planar_position":
            agree(x, pose.translation[:2], "tool point (px, py) vs oMf")
            agree(J, geometric[:2], "J vs LOCAL_WORLD_ALIGNED v (x, y rows)")
            checked += 1
            continue
        agree(x[:3], pose.translation, "tool point vs oMf")
        agree(J[:3], geometric[:3], "J (p rows) vs LOCAL_WORLD_ALIGNED v")
        if desc.task.startswith(("spatial_rpy", "px,py,pz,roll,pitch,yaw")):
            agree(rotation_of("rpy", x[3:6]), pose.rotation, "R(rpy of fk) vs oMf rotation")
            if abs(math.cos(x[4])) > 0.1:  # away from the representation singularity
                agree(angular_rate_map("rpy", x[3:6]) @ J[3:6], geometric[3:],
                      "T(phi) J_A (angle rows) vs w")
        if desc.task.endswith(",q:panda_joint3"):  # the augmented row: x_7 = q_3, J_7 = e_3
            agree(x[6], qi[2], "q3 coordinate")
            agree(J[6], np.eye(desc.dof)[2], "augmented Jacobian row e_3")
        if desc.task == "px,py,pz,roll,pitch":  # five of the six: rows of T(phi)^-1 w
            rpy = pin.rpy.matrixToRpy(pose.rotation)
            agree(x[3:], rpy[:2], "roll, pitch of fk vs matrixToRpy(oMf rotation)")
            if abs(math.cos(rpy[1])) > 0.1:
                rates = np.linalg.solve(angular_rate_map("rpy", rpy), geometric[3:])
                agree(J[3:], rates[:2], "J (roll, pitch rows) vs T(phi)^-1 w")
        checked += 1
    assert checked >= STATES // 2


def test_panda_fingers_are_carried_by_link_7():
    """Joint 7's body holds panda_link7 (0.735522 kg), the marker panda_link8 (mass 0,
    inertia 0), the hand (0.73 kg) and the locked fingers (2 x 0.015 kg); the tool sits
    0.107 m (panda_joint8) + 0.1034 m (panda_hand_tcp_joint) along link 7's z axis."""
    desc = load_description(DATA / "panda_locked.toml")
    joint7 = desc.joints[-1]
    assert joint7.name == "panda_joint7"
    assert joint7.mass == pytest.approx(0.735522 + 0.0 + 0.73 + 2 * 0.015, abs=1e-12)
    assert desc.tool_xyz == pytest.approx((0.0, 0.0, 0.107 + 0.1034), abs=1e-12)


def _arm(spec: str, tool_link: str | None, lock: dict | None = None):
    path = DATA / spec
    lock = {k: (f"robot.lock.{k}", v) for k, v in (lock or {}).items()}
    return urdf_chain(path, tool_link, {}, FieldReader(str(path)), path.read_bytes(), lock)


@pytest.mark.parametrize("spec, tool_link", [("so100.urdf", "gripper"),
                                             ("panda.urdf", None)],
                         ids=["so100-5-dof", "panda-7-dof"])
def test_plain_float_inertia_matches_crba(spec, tool_link):
    """The validator's own H(q) (derive.rigid_bodies), on arms of 5 and 7 joints."""
    arm = _arm(spec, tool_link)
    template = load_description(DATA / "ur5_robot.urdf")
    desc = dataclasses.replace(template, joints=arm.joints, locked=arm.locked,
                               tool_link=arm.tool_link, urdf_path=str(DATA / spec))
    ref = Reference.from_description(desc)
    q, _ = states(desc, 10, seed=5)
    for qi in q:
        agree(np.array(joint_space_inertia(arm.joints, qi)), ref.inertia(qi), "plain H vs crba")
