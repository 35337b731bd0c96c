"""The MJCF reader (derive/mjcf.py) against MuJoCo and Pinocchio on the same files.

Each arm of tests/data/mjcf/ (see its NOTICE: published MuJoCo Menagerie and robosuite
files as published, and one hand-written file that uses every frame and default rule)
is derived into a temporary folder with `python -m derive --spec`, loaded with
`cso_codegen.load_robot`, and compared at random configurations with

- MuJoCo on the same file: H(q) with ``mj_fullM``, g(q) and C(q, q̇) q̇ + g(q) with
  ``qfrc_bias`` (at zero and at random velocity), the tool's pose with ``site_xpos`` /
  ``site_xmat`` (``xpos`` / ``xmat`` for a tool body);
- Pinocchio's MJCF reader (``buildModelFromMJCF``): ``crba`` (armature included),
  ``computeGeneralizedGravity``, ``nonLinearEffects`` and the tool frame's placement;

all to 1e-9. Locked joints (fingers) are held at their lock values in the referees'
models, whose arm-joint block is then the locked arm's. The published files reference
meshes that are not vendored: the referees load them with mesh geoms and assets taken
out (:func:`without_meshes`); every body the arm carries has an ``<inertial>``, so its
dynamics are unchanged (the reader itself reads the files as published).

Also: the project's own MJCF exports read back into the same description and export
byte-identically; broken files are refused naming the element and the rule, with
nothing written; and the referees catch a flipped axis or sign.
"""

from __future__ import annotations

import json
import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import derive
from derive import DescriptionError, load_description
from derive.__main__ import main
from derive.export import mjcf_text

mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).parent / "data" / "mjcf"
BAD = DATA / "bad"
#: arm id -> (the description derived, the MJCF file the referees load)
ARMS = {
    "menagerie_ur5e": ("menagerie_ur5e.xml", "menagerie_ur5e.xml"),
    "robosuite_iiwa": ("robosuite_iiwa.toml", "robosuite_iiwa.xml"),
    "robosuite_panda": ("robosuite_panda.toml", "robosuite_panda.xml"),
    "robosuite_jaco": ("robosuite_jaco.toml", "robosuite_jaco.xml"),
    "robosuite_xarm7": ("robosuite_xarm7.toml", "robosuite_xarm7.xml"),
    "robosuite_kinova3": ("robosuite_kinova3.toml", "robosuite_kinova3.xml"),
    "robosuite_sawyer": ("robosuite_sawyer.toml", "robosuite_sawyer.xml"),
    "features_arm": ("features_arm.toml", "features_arm.xml"),
}
TOLERANCE = 1e-9
SAMPLES = 12


def without_meshes(text: str) -> str:
    """The MJCF without ``<asset>``, mesh geoms and materials (files not vendored)."""
    root = ET.fromstring(text)
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "asset" or (child.tag == "geom" and (
                    child.get("mesh") or child.get("type") in ("mesh", "hfield", "sdf"))):
                parent.remove(child)
    for node in root.iter():
        for key in ("material", "meshdir", "texturedir", "assetdir"):
            node.attrib.pop(key, None)
    return ET.tostring(root, encoding="unicode")


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


_DERIVED: dict[str, tuple] = {}


def derived(arm: str, tmp_path_factory):
    """(description, robot) of ``arm``, derived once per session through the CLI."""
    if arm not in _DERIVED:
        from cso_codegen import load_robot

        spec = DATA / ARMS[arm][0]
        desc = load_description(spec)
        out = tmp_path_factory.mktemp(f"mjcf-{arm}")
        assert main(["--spec", str(spec), "--out", str(out), "--quiet"]) == 0
        _DERIVED[arm] = desc, load_robot(desc.name, root=out)
    return _DERIVED[arm]


def samples(desc, count: int = SAMPLES, seed: int = 2006):
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower if math.isfinite(j.lower) else -math.pi for j in desc.joints])
    upper = np.array([j.upper if math.isfinite(j.upper) else math.pi for j in desc.joints])
    for _ in range(count):
        yield rng.uniform(lower, upper), rng.uniform(-1.5, 1.5, desc.dof)


def derived_values(robot, desc, q, qd) -> dict:
    n = desc.dof
    x = np.array(robot.fk(q), dtype=float).ravel()
    return {"H": np.array(robot.inertia(q), dtype=float).reshape(n, n),
            "g": np.array(robot.gravity(q), dtype=float).ravel(),
            "bias": np.array(robot.nonlinear_effects(q, qd), dtype=float).ravel(),
            "p": x[:3], "R": rpy_matrix(*x[3:6]) if desc.task.startswith(
                "px,py,pz,roll,pitch,yaw") or desc.task == "spatial_rpy" else None}


class MujocoReferee:
    """MuJoCo on the same file: the arm's block of M, qfrc_bias and the tool's pose."""

    def __init__(self, desc, mjcf: Path):
        self.desc = desc
        self.m = mujoco.MjModel.from_xml_string(without_meshes(mjcf.read_text()))
        self.d = mujoco.MjData(self.m)
        ids = [self.id("JOINT", j.name) for j in desc.joints]
        self.qadr = [self.m.jnt_qposadr[i] for i in ids]
        self.dadr = [self.m.jnt_dofadr[i] for i in ids]

    def id(self, kind: str, name: str) -> int:
        i = mujoco.mj_name2id(self.m, getattr(mujoco.mjtObj, f"mjOBJ_{kind}"), name)
        assert i >= 0, f"MuJoCo has no {kind.lower()} {name!r}"
        return i

    def values(self, q, qd) -> dict:
        m, d = self.m, self.d
        d.qpos[:] = m.qpos0
        d.qvel[:] = 0.0
        for name, value in self.desc.locked:
            d.qpos[m.jnt_qposadr[self.id("JOINT", name)]] = value
        d.qpos[self.qadr] = q
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        out = {"H": M[np.ix_(self.dadr, self.dadr)], "g": d.qfrc_bias[self.dadr].copy()}
        tool = self.desc.tool_link
        if tool.startswith("site:"):
            i = self.id("SITE", tool[5:])
            out["p"], out["R"] = d.site_xpos[i].copy(), d.site_xmat[i].reshape(3, 3).copy()
        else:
            i = self.id("BODY", tool)
            out["p"], out["R"] = d.xpos[i].copy(), d.xmat[i].reshape(3, 3).copy()
        d.qvel[self.dadr] = qd
        mujoco.mj_forward(m, d)
        out["bias"] = d.qfrc_bias[self.dadr].copy()
        return out


class PinocchioReferee:
    """Pinocchio's MJCF reader on the same file (meshes out, as for MuJoCo).

    Pinocchio 4.1's reader places the top body of the tree at the world's origin: it
    drops that body's ``pos`` and ``quat`` (the UR5e's base is turned by
    ``quat="0 0 0 -1"``; checked on a two-body file). Its poses are therefore taken back
    into the world through that fixed body's placement as MuJoCo computes it. Nor does it
    read an actuator's own ``armature`` (MuJoCo adds gear² times it to the joint's): that
    term, as MuJoCo compiles it, is added to Pinocchio's H."""

    def __init__(self, desc, mjcf: Path, folder: Path):
        import pinocchio as pin

        self.pin, self.desc = pin, desc
        mj = MujocoReferee(desc, mjcf)
        body = (mj.m.site_bodyid[mj.id("SITE", desc.tool_link[5:])]
                if desc.tool_link.startswith("site:") else mj.id("BODY", desc.tool_link))
        while mj.m.body_parentid[body] != 0:
            body = mj.m.body_parentid[body]
        assert mj.m.body_jntnum[body] == 0, "the top body moves: no fixed placement"
        mujoco.mj_forward(mj.m, mj.d)
        self.top = mj.d.xpos[body].copy(), mj.d.xmat[body].reshape(3, 3).copy()
        m = mj.m
        self.rotors = np.array([sum(m.actuator_gear[a, 0] ** 2 * m.actuator_armature[a]
                                    for a in range(m.nu)
                                    if m.actuator_trnid[a, 0] == mj.id("JOINT", j.name))
                                for j in desc.joints])
        path = folder / mjcf.name
        path.write_text(without_meshes(mjcf.read_text()))
        self.model = pin.buildModelFromMJCF(str(path))
        self.data = self.model.createData()
        names = list(self.model.names)
        self.index = {name: self.model.joints[names.index(name)].idx_q for name in names[1:]}
        self.vindex = {name: self.model.joints[names.index(name)].idx_v for name in names[1:]}
        assert self.model.nq == self.model.nv
        tool = desc.tool_link[5:] if desc.tool_link.startswith("site:") else desc.tool_link
        self.frame = self.model.getFrameId(tool)
        assert self.frame < len(self.model.frames), f"Pinocchio has no frame {tool!r}"

    def values(self, q, qd) -> dict:
        pin, model, data = self.pin, self.model, self.data
        full_q, full_v = np.zeros(model.nq), np.zeros(model.nv)
        for name, value in self.desc.locked:
            full_q[self.index[name]] = value
        arm = [self.vindex[j.name] for j in self.desc.joints]
        full_q[[self.index[j.name] for j in self.desc.joints]] = q
        full_v[arm] = qd
        H = pin.crba(model, data, full_q)
        H = np.triu(H) + np.triu(H, 1).T  # crba fills the upper triangle, armature in
        g = pin.computeGeneralizedGravity(model, data, full_q)
        bias = pin.nonLinearEffects(model, data, full_q, full_v)
        pin.framesForwardKinematics(model, data, full_q)
        placement = data.oMf[self.frame]
        p0, R0 = self.top
        return {"H": H[np.ix_(arm, arm)] + np.diag(self.rotors), "g": g[arm], "bias": bias[arm],
                "p": p0 + R0 @ placement.translation, "R": R0 @ placement.rotation}


def disagreement(desc, robot, referee) -> dict:
    """Largest |difference| of H, g, C q̇ + g and the pose over the samples."""
    worst = {"H": 0.0, "g": 0.0, "bias": 0.0, "pose": 0.0}
    for q, qd in samples(desc):
        mine, theirs = derived_values(robot, desc, q, qd), referee.values(q, qd)
        for key in ("H", "g", "bias"):
            worst[key] = max(worst[key], float(np.abs(mine[key] - theirs[key]).max()))
        pose = float(np.abs(mine["p"] - theirs["p"]).max())
        if mine["R"] is not None:
            pose = max(pose, float(np.abs(mine["R"] - theirs["R"]).max()))
        worst["pose"] = max(worst["pose"], pose)
    return worst


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_agrees_with_mujoco(arm, tmp_path_factory):
    desc, robot = derived(arm, tmp_path_factory)
    worst = disagreement(desc, robot, MujocoReferee(desc, DATA / ARMS[arm][1]))
    print(f"{arm} vs MuJoCo: {worst}")
    assert max(worst.values()) < TOLERANCE, worst


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_joint_fields_agree_with_mujoco(arm):
    """What H and the bias do not show: limits, rotor inertia, friction, and the motor's
    gear x gain and ctrl range as MuJoCo compiled them."""
    desc = load_description(DATA / ARMS[arm][0])
    referee = MujocoReferee(desc, DATA / ARMS[arm][1])
    m = referee.m
    for joint, dof in zip(desc.joints, referee.dadr):
        i = referee.id("JOINT", joint.name)
        if m.jnt_limited[i]:
            assert (joint.lower, joint.upper) == pytest.approx(tuple(m.jnt_range[i]), abs=1e-15)
        else:
            assert joint.type == "continuous" and joint.lower == -math.inf
        mine = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == i]
        gear2 = [m.actuator_gear[a, 0] ** 2 for a in mine]  # MuJoCo adds gear² x these
        assert joint.rotor_inertia == pytest.approx(m.dof_armature[dof] + sum(
            g * m.actuator_armature[a] for g, a in zip(gear2, mine)), rel=1e-15)
        assert joint.viscous_friction == pytest.approx(m.dof_damping[dof] + sum(
            g * m.actuator_damping[a] for g, a in zip(gear2, mine)), rel=1e-15)
        assert joint.coulomb_friction == m.dof_frictionloss[dof]
        motors = [a for a in range(m.nu) if m.actuator_trnid[a, 0] == i
                  and m.actuator_biastype[a] == 0 and m.actuator_dyntype[a] == 0
                  and m.actuator_gaintype[a] == 0]
        if motors and "torque_per_volt" not in dict(joint.sources):
            (a,) = motors
            assert joint.torque_per_volt == m.actuator_gear[a, 0] * m.actuator_gainprm[a, 0]
            assert joint.voltage_limit == m.actuator_ctrlrange[a, 1]


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_agrees_with_pinocchio(arm, tmp_path_factory, tmp_path):
    pytest.importorskip("pinocchio")
    desc, robot = derived(arm, tmp_path_factory)
    try:
        referee = PinocchioReferee(desc, DATA / ARMS[arm][1], tmp_path)
    except (RuntimeError, ValueError) as exc:  # pragma: no cover - reader limits
        pytest.skip(f"Pinocchio's MJCF reader does not load {arm}: {exc}")
    worst = disagreement(desc, robot, referee)
    print(f"{arm} vs Pinocchio: {worst}")
    assert max(worst.values()) < TOLERANCE, worst


def test_the_referees_see_a_flipped_axis_and_a_flipped_sign(tmp_path):
    """A wrong reading would not pass: the UR5e read with one joint axis flipped, or
    with one body's quaternion turned the other way, disagrees with MuJoCo at once."""
    from cso_codegen import load_robot

    original = (DATA / "menagerie_ur5e.xml").read_text()
    mutants = {
        "axis": original.replace('<joint name="wrist_2_joint" axis="0 0 1"',
                                 '<joint name="wrist_2_joint" axis="0 0 -1"'),
        "quat": original.replace('<body name="wrist_1_link" pos="0 0 0.392" quat="1 0 1 0">',
                                 '<body name="wrist_1_link" pos="0 0 0.392" quat="1 0 -1 0">'),
        "com": original.replace('pos="0 0 0.196"', 'pos="0 0 -0.196"'),
    }
    for what, text in mutants.items():
        assert text != original, what
        folder = tmp_path / what
        folder.mkdir()
        (folder / "ur5e.xml").write_text(text)
        desc = load_description(folder / "ur5e.xml")
        out = folder / "out"
        assert main(["--spec", str(folder / "ur5e.xml"), "--out", str(out), "--quiet"]) == 0
        robot = load_robot(desc.name, root=out)
        referee = MujocoReferee(desc, DATA / "menagerie_ur5e.xml")
        worst = disagreement(desc, robot, referee)
        assert max(worst.values()) > 1e-3, (what, worst)


# -- the project's own exports ---------------------------------------------------------


@pytest.mark.parametrize("robot", sorted(derive.shipped_descriptions()))
def test_export_reads_back_and_exports_identically(robot, tmp_path):
    """MJCF → description → MJCF is byte-identical for the shipped robots (title, name
    and task, which MJCF does not hold, come from a wrapper), and the description read
    back has the exported numbers: geometry, body, limits, rotor, friction, actuator."""
    original = load_description(derive.shipped_descriptions()[robot])
    text = mjcf_text(original)
    (tmp_path / "arm.mjcf.xml").write_text(text)
    task = original.task if "," not in original.task else original.task.split(",")
    (tmp_path / "arm.toml").write_text(
        f'[robot]\nname = "{original.name}"\ntitle = {json.dumps(original.title)}\n'
        f'chain = "mjcf"\nmjcf = "arm.mjcf.xml"\ntask = {json.dumps(task)}\n')
    back = load_description(tmp_path / "arm.toml")
    assert mjcf_text(back) == text
    assert (back.gravity, back.gravity_direction) == (original.gravity,
                                                      original.gravity_direction)
    assert back.tool_link == "site:tool"
    assert (back.tool_xyz, back.tool_rpy) == (original.tool_xyz, original.tool_rpy)
    for a, b in zip(original.joints, back.joints):
        for key in ("name", "type", "origin_xyz", "origin_rpy", "axis", "mass", "com",
                    "lower", "upper", "rotor_inertia", "viscous_friction",
                    "coulomb_friction", "torque_per_volt", "voltage_limit"):
            assert getattr(a, key) == getattr(b, key), (robot, a.name, key)
        if original.chain != "planar":  # a planar link is exported as a lamina
            assert a.inertia == b.inertia


# -- the reader's rules ----------------------------------------------------------------


def test_tool_choice_rules_and_locks_are_reported():
    desc = load_description(DATA / "features_arm.toml")
    assert desc.tool_link == "site:hand_tcp"
    assert desc.locked == (("finger_left_joint", 0.0), ("finger_right_joint", 0.0))
    assert any(n.startswith("tool frame: site 'hand_tcp' (the body or site named by the "
                            "rule *tool0, *_tcp, *flange") for n in desc.notices)
    assert "locked joint 'finger_right_joint' at 0 (mimics 'finger_left_joint': 1·q + 0)" \
        in desc.notices
    j1, j2, j3, j4 = desc.joints
    assert (j1.torque_per_volt, j1.voltage_limit) == (100.0, 12.0)  # motor gear, ctrlrange
    assert (j3.torque_per_volt, j3.voltage_limit) == (40.0, 24.0)  # general: gear x gain
    assert (j3.lower, j3.upper) == (math.radians(-120), math.radians(135))  # degrees
    # joint armature, plus the motor's armature through its gear: 0.2 + 100² x 1e-5
    assert j1.rotor_inertia == pytest.approx(0.3, rel=1e-15)
    assert (j1.coulomb_friction, j1.viscous_friction) == (1.5, 0.5)
    assert (j2.rotor_inertia, j3.rotor_inertia, j4.rotor_inertia) == (0.2, 0.2, 0.2)
    assert (j4.type, j4.coulomb_friction) == ("prismatic", 2.0)
    assert j4.viscous_friction == pytest.approx(3.0 + 400**2 * 1e-5, rel=1e-15)
    assert dict(j4.sources)["encoder_counts"].startswith("assumed (MJCF has no encoder")
    assert j4.encoder_counts == 100_000 and j1.encoder_counts == 2**18


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


ARM_TEMPLATE = """<mujoco model="t">
  <compiler angle="radian"/>
  <worldbody>
    <body name="l1" pos="0 0 0.1">
      <joint name="a" axis="0 0 1" range="-3 3"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="b" axis="0 1 0" range="-3 3"/>
        <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
        <body name="l3" pos="0.3 0 0">
          <joint name="c" axis="0 1 0" range="-3 3"/>
          <inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
          {tip}
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="a" gear="50" ctrlrange="-10 10"/>
    <motor joint="b" gear="50" ctrlrange="-10 10"/>
    <motor joint="c" gear="50" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
"""


@pytest.mark.parametrize("tip, tool", [
    ('<site name="s1" pos="0.2 0 0"/>', "site:s1"),  # the only leaf
    ('<site name="s1"/><body name="plate" pos="0.2 0 0"/>', "l3"),  # two leaves
    ('<site name="s1"/><body name="my_flange" pos="0.2 0 0"/>', "my_flange"),  # named
    ('<body name="x"><site name="ur_tool0"/></body><site name="a_tcp"/>', "site:ur_tool0"),
    ("", "l3"),  # nothing fixed to it: the last joint's body
])
def test_tool_rule(tmp_path, tip, tool):
    desc = load_description(write(tmp_path, "t.xml", ARM_TEMPLATE.format(tip=tip)))
    assert desc.tool_link == tool
    assert desc.task == "spatial_position" and desc.dof == 3


def test_wrapper_names_the_tool_and_locks(tmp_path):
    write(tmp_path, "t.xml", ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>'))
    wrapper = write(tmp_path, "w.toml", '[robot]\ntitle = "t"\nchain = "mjcf"\n'
                    'mjcf = "t.xml"\ntask = "planar_position"\ntool_body = "l3"\n'
                    'lock = { a = 0.5 }\ngravity = 9.81\ngravity_direction = [0, 0, -1]\n')
    # a locked, b and c about y: a planar arm in the x-z plane (planar_position refused)
    with pytest.raises(DescriptionError):
        load_description(wrapper)
    wrapper.write_text(wrapper.read_text().replace('"planar_position"', '["px", "pz"]'))
    desc = load_description(wrapper)
    assert [j.name for j in desc.joints] == ["b", "c"]
    assert desc.locked == (("a", 0.5),) and desc.tool_link == "l3"
    wrapper.write_text(wrapper.read_text().replace('tool_body = "l3"', 'tool_site = "nope"'))
    with pytest.raises(DescriptionError, match=r"robot.tool_site: names no site of t.xml: "
                                               r"'nope'"):
        load_description(wrapper)


def test_gripper_jaw_as_last_joint_is_refused_with_the_ways_on(tmp_path):
    tip = ('<body name="jaw" pos="0.1 0 0"><joint name="jaw" axis="0 0 1" range="0 1"/>'
           '<inertial pos="0.03 0.02 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/></body>')
    with pytest.raises(DescriptionError, match=r"joint 'jaw': the last joint of the chain "
                       r"looks like a gripper jaw .*robot.lock = \{ jaw = 0.0 \}.*"
                       r"robot.tool_body = 'l3'.*robot.tool_body = 'jaw'"):
        load_description(write(tmp_path, "t.xml", ARM_TEMPLATE.format(tip=tip)))


#: broken MJCF files of tests/data/mjcf/bad/: the element and the rule each is refused with
BAD_CASES = {
    "unknown_joint_type": "joint 'b' type='spherical': unknown joint type (supported: "
                          "hinge, slide)",
    "ball_joint_in_arm": "joint 'b' type='ball': in body 'l2': a ball joint has no single "
                         "coordinate",
    "negative_mass": "body 'l2' <inertial mass>: must be >= 0, got -1.0",
    "slide_without_range": "joint 'c' range: missing: a slide joint needs limits",
    "bad_number": "body 'l2' pos: must be 3 finite numbers (ASCII digits, optional sign, "
                  "point and exponent), got '0.3 0 0,1'",
    "zero_quat": "body 'l2' quat: must not be the zero vector, got (0.0, 0.0, 0.0, 0.0)",
    "include": "<include file='other.xml'>: is not supported",
    "equality_on_arm": "<equality><joint>: couples arm joint 'c'",
    "two_joints_one_body": "body 'l2': has 2 joints ('b', 'b2'): one joint per body",
    "missing_inertial": "body 'l2' <inertial>: missing, and its geoms ('#0') would give it "
                        "mass",
    "unknown_compiler": "<compiler fitmesh>: is an unknown compiler setting here",
    "settotalmass": "<compiler settotalmass>: rescales the file's masses",
    "negative_inertia": "body 'l2' <inertial>: inertia about the COM must be positive "
                        "semi-definite",
    "servo_without_effort": "joint 'c': its actuator 'p' is a <position> actuator (a servo, "
                            "not a torque source), and neither a forcerange nor "
                            "actuatorfrcrange gives its effort",
    "stiffness_in_arm": "joint 'b' stiffness: is 5.0: a joint spring is not in the model",
    "not_mujoco": "<file>: the root element must be <mujoco>, got <robot>",
    "tendon_on_arm": "<tendon><fixed name='couple'>: runs over the arm",
    "gravcomp_on_arm": "body 'l3' gravcomp: MuJoCo's gravity compensation changes the plant",
    "frame_element": "<frame> in body 'l3': is not supported",
    "unknown_attribute": "body 'l3' class: is no attribute of <body> (MuJoCo's schema)",
    "actuator_delay": "<motor name='ma'> delay: an input delay is not in the plant",
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_broken_file_is_refused_naming_element_and_rule(case, tmp_path, capsys):
    spec = BAD / f"{case}.xml"
    out = tmp_path / "out"
    status = main(["--spec", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.startswith(f"error: {spec}: {BAD_CASES[case]}"), err
    assert "Traceback" not in err and not out.exists()


def test_every_broken_file_has_its_case():
    assert {p.stem for p in BAD.glob("*.xml")} == set(BAD_CASES)


def test_description_hash_covers_the_mjcf(tmp_path):
    for name in ("features_arm.xml", "features_arm.toml"):
        shutil.copy(DATA / name, tmp_path)
    before = load_description(tmp_path / "features_arm.toml").sha256
    xml = tmp_path / "features_arm.xml"
    xml.write_text(xml.read_text().replace('mass="0.8"', 'mass="0.9"'))
    assert load_description(tmp_path / "features_arm.toml").sha256 != before


def test_bare_mjcf_suffix_gravity_and_wrapper_gravity(tmp_path):
    text = ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>')
    sideways = text.replace('<compiler angle="radian"/>',
                            '<compiler angle="radian"/>\n  <option gravity="0 -3.7 0"/>')
    desc = load_description(write(tmp_path, "t.mjcf", sideways))
    assert (desc.gravity, desc.gravity_direction) == (3.7, (0, -1, 0))
    assert desc.chain == "mjcf" and desc.name == "t" and desc.mjcf_path.endswith("t.mjcf")
    tilted = text.replace('<compiler angle="radian"/>',
                          '<compiler angle="radian"/>\n  <option gravity="0 -3 -4"/>')
    with pytest.raises(DescriptionError, match=r"robot.gravity_direction: the MJCF's <option "
                                               r"gravity> 0 -3 -4 does not lie along"):
        load_description(write(tmp_path, "tilted.xml", tilted))
    wrapper = write(tmp_path, "w.toml", '[robot]\ntitle = "t"\nchain = "mjcf"\n'
                    'mjcf = "tilted.xml"\ntask = "spatial_position"\ngravity = 9.81\n'
                    'gravity_direction = [0, 0, -1]\n')
    desc = load_description(wrapper)
    assert (desc.gravity, desc.gravity_direction) == (9.81, (0, 0, -1))
    assert any(n.startswith("gravity: the TOML's 9.81 along [0, 0, -1] is used") for n in
               desc.notices)
    wrapper.write_text(wrapper.read_text() + 'tool_site = "s1"\ntool_body = "l3"\n')
    with pytest.raises(DescriptionError, match="give tool_site or tool_body, not both"):
        load_description(wrapper)


def test_free_object_is_skipped_and_a_weld_across_the_arm_refused(tmp_path):
    free = ('<body name="box" pos="1 0 0"><freejoint/><inertial pos="0 0 0" mass="1" '
            'diaginertia="1 1 1"/></body>\n  </worldbody>')
    text = ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>').replace(
        "</worldbody>", free, 1)
    desc = load_description(write(tmp_path, "t.xml", text))
    assert desc.dof == 3 and any(n.startswith("skipped body 'box': a free body at the top")
                                 for n in desc.notices)
    welded = text.replace("<actuator>", '<equality><weld body1="l1" body2="l3"/></equality>\n'
                          "  <actuator>")
    with pytest.raises(DescriptionError, match=r"<equality><weld>: ties l1, l3 across the "
                                               r"arm's links"):
        load_description(write(tmp_path, "w.xml", welded))


def test_servo_with_forcerange_takes_it_as_the_effort(tmp_path):
    text = ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>').replace(
        '<motor joint="c" gear="50" ctrlrange="-10 10"/>',
        '<position name="p" joint="c" kp="100" ctrlrange="-3 3" forcerange="-30 30"/>')
    desc = load_description(write(tmp_path, "t.xml", text))
    c = desc.joints[2]
    assert (c.torque_per_volt, c.voltage_limit) == (3.0, 10.0)
    assert dict(c.sources)["torque_per_volt"] == "default: the MJCF's effort 30 over +-10 V"
    assert any(n.startswith("actuator 'p' on joint 'c': ignored, a <position> actuator")
               for n in desc.notices)


def test_branching_arm_is_refused_naming_the_tools(tmp_path):
    arm = ('<body name="{n}" pos="0.1 0 0"><joint name="{n}1" axis="0 1 0" range="-1 1"/>'
           '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>'
           '<body name="{n}_tip" pos="0.2 0 0"><joint name="{n}2" axis="0 1 0" range="-1 1"/>'
           '<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body></body>')
    text = ARM_TEMPLATE.format(tip=arm.format(n="left") + arm.format(n="right"))
    with pytest.raises(DescriptionError, match=r"body 'l3': branches into \['left1', "
                       r"'right1'\]: not a serial chain .*robot.tool_body = 'left_tip' or "
                       r"robot.tool_body = 'right_tip'"):
        load_description(write(tmp_path, "t.xml", text))


def test_autolimits_false_needs_limited(tmp_path):
    text = ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>').replace(
        '<compiler angle="radian"/>', '<compiler angle="radian" autolimits="false"/>')
    with pytest.raises(DescriptionError, match=r"joint 'a' range: is given without "
                                               r'limited="true" under <compiler '
                                               r'autolimits="false">'):
        load_description(write(tmp_path, "t.xml", text))
    text = text.replace('range="-3 3"', 'limited="true" range="-3 3"').replace(
        'ctrlrange="-10 10"', 'ctrllimited="true" ctrlrange="-10 10"')
    desc = load_description(write(tmp_path, "t.xml", text))
    assert [(j.lower, j.upper, j.voltage_limit) for j in desc.joints] == [(-3, 3, 10)] * 3


def test_wrapper_override_of_a_joint_off_the_arm_is_refused(tmp_path):
    write(tmp_path, "t.xml", ARM_TEMPLATE.format(tip='<site name="s1" pos="0.2 0 0"/>'))
    wrapper = write(tmp_path, "w.toml", '[robot]\ntitle = "t"\nchain = "mjcf"\n'
                    'mjcf = "t.xml"\ntask = "spatial_position"\n\n[[joints]]\n'
                    'name = "z"\ntorque_per_volt = 2.0\n')
    with pytest.raises(DescriptionError, match=r"joints\[0\].name: names no moving joint of "
                                               r"the arm in t.xml: 'z' \(arm: a, b, c\)"):
        load_description(wrapper)
    wrapper.write_text(wrapper.read_text().replace('"z"', '"b"'))
    b = load_description(wrapper).joints[1]
    assert (b.torque_per_volt, b.voltage_limit) == (2.0, 10.0)


def test_mutated_files_load_or_are_refused_never_crash(tmp_path):
    """Random edits of the feature arm (numbers made bad or extreme, attributes dropped,
    tags renamed): each file is read or refused with a DescriptionError, nothing else."""
    import random

    original = (DATA / "features_arm.xml").read_text()
    values = ["", "nan", "inf", "1e400", "-1", "0", "0 0 0 0", "x", "1 2", "-1e-300",
              "1e30", "true", "auto", "ball", "free", "main", "nope", "-170 170"]
    tags = ["joint", "body", "site", "geom", "inertial", "freejoint", "frame", "motor",
            "position", "default", "equality", "include", "tendon"]
    rng = random.Random(20061)
    attributes = list(ET.fromstring(original).iter())
    refused = 0
    for k in range(150):
        root = ET.fromstring(original)
        nodes = list(root.iter())
        for _ in range(rng.randint(1, 3)):
            node = rng.choice(nodes)
            action = rng.random()
            if action < 0.6 and node.attrib:
                node.set(rng.choice(sorted(node.attrib)), rng.choice(values))
            elif action < 0.8 and node.attrib:
                del node.attrib[rng.choice(sorted(node.attrib))]
            elif node is not root:
                node.tag = rng.choice(tags)
        path = tmp_path / f"m{k}.xml"
        path.write_text(ET.tostring(root, encoding="unicode"))
        wrapper = write(tmp_path, f"m{k}.toml", (DATA / "features_arm.toml").read_text()
                        .replace('"features_arm.xml"', f'"m{k}.xml"'))
        try:
            load_description(wrapper)
        except DescriptionError:
            refused += 1
    assert attributes and 30 < refused < 150


def test_mutated_files_both_readers_accept_agree(tmp_path):
    """Differential: frames, axes, limits, inertials, classes and compiler settings of the
    feature arm and the UR5e changed at random; wherever both this reader and MuJoCo take
    the file, H(q) (plain floats, derive.rigid_bodies) and the tool pose agree with
    MuJoCo's to 1e-9 (over 40 of the 300 files are taken by both)."""
    import random

    from derive.rigid_bodies import joint_space_inertia
    from derive.transforms import Transform, axis_rotation

    values = ["-1", "0", "0.3", "2", "0 0 1", "1 0 0", "0 1 1", "0.1 0.2 0.3", "1 0 0 0",
              "0.5 0.5 0.5 0.5", "0.2 -0.3 0.4 0.1", "true", "false", "auto", "hinge",
              "slide", "-170 170", "-1 2", "45", "30 20 10", "1 0 0 0 1 0", "0 1 0 -1 0 0",
              "big", "finger", "main", "xyz", "ZYX", "XYZ", "degree", "radian",
              "0.01 0.02 0.03 0.001 0.002 0.003"]
    keys = ["pos", "quat", "euler", "axisangle", "xyaxes", "zaxis", "axis", "ref", "range",
            "limited", "armature", "class", "childclass", "mass", "diaginertia",
            "fullinertia", "type", "angle", "eulerseq"]
    rng = random.Random(2006)
    compared = 0
    for source in ("features_arm", "menagerie_ur5e"):
        original = (DATA / f"{source}.xml").read_text()
        for k in range(150):
            root = ET.fromstring(original)
            rng.choice(list(root.iter())).set(rng.choice(keys), rng.choice(values))
            path = write(tmp_path, f"{source}_{k}.xml", ET.tostring(root, encoding="unicode"))
            spec = path
            if source == "features_arm":
                spec = write(tmp_path, f"{source}_{k}.toml", (DATA / "features_arm.toml")
                             .read_text().replace('"features_arm.xml"', f'"{path.name}"'))
            try:
                desc = load_description(spec)
                referee = MujocoReferee(desc, path)
            except (DescriptionError, ValueError):
                continue
            compared += 1
            for q, _ in samples(desc, 2, seed=k):
                theirs = referee.values(q, np.zeros(desc.dof))
                frame = Transform()
                for joint, value in zip(desc.joints, q):
                    motion = (Transform(rotation=axis_rotation(joint.axis, value))
                              if joint.revolute else
                              Transform(translation=tuple(value * a for a in joint.axis)))
                    frame = frame @ joint.origin @ motion
                frame = frame @ desc.tool
                H = np.array(joint_space_inertia(desc.joints, q))
                assert np.abs(H - theirs["H"]).max() < TOLERANCE, path
                assert np.abs(np.array(frame.translation) - theirs["p"]).max() < TOLERANCE
                assert np.abs(np.array(frame.rotation) - theirs["R"]).max() < TOLERANCE
    assert compared > 40, compared
