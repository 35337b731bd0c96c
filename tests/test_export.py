"""URDF and MJCF export (`derive.export`): simulators read the arm the generated code is.

For every shipped robot, at random states:
- MuJoCo on the exported MJCF (``generated/<robot>/<robot>.mjcf.xml``) against the
  generated functions: H (`mj_fullM`, with ``armature``), C q̇ + g (``qfrc_bias``), the
  tool site's position and orientation against f(q), the site Jacobian against J;
- Pinocchio on the exported URDF (`buildModelFromUrdf`, armature and gravity from the
  TOML wrapper's description): H (`crba`), C q̇ + g (RNEA at q̈ = 0), the tool link;
- the MJCF's actuator, friction and solver settings against the description;
- the round trip URDF → description → URDF → description is identical.
A hand-written URDF with a compound rotation (three non-zero rpy angles) and a full
inertia tensor checks the rotation convention of both writers against Pinocchio reading
the original file.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from generated_robots import artifacts_root, load_shipped
from pinocchio_reference import rotation_of

import derive
from derive.export import (
    MJCF_TIMESTEP,
    SOLIMP_FRICTION,
    SOLREF_FRICTION,
    TOOL_SITE,
    export_files,
    export_names,
    link_names,
    mjcf_text,
)

mujoco = pytest.importorskip("mujoco", reason="the MJCF check needs MuJoCo (pip 'mujoco')")
pin = pytest.importorskip("pinocchio", reason="the URDF check needs Pinocchio (pip 'pin')")

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = sorted(derive.shipped_descriptions())
TOL = 1e-9
STATES = 40


def states(desc, count=STATES, seed=150):
    rng = np.random.default_rng(seed)
    low = np.array([-math.pi if j.revolute else j.lower for j in desc.joints])
    high = np.array([math.pi if j.revolute else j.upper for j in desc.joints])
    speed = np.array([j.velocity_limit for j in desc.joints])
    return rng.uniform(low, high, (count, desc.dof)), rng.uniform(-speed, speed,
                                                                   (count, desc.dof))


def exported(desc, kind: str) -> Path:
    return artifacts_root(desc) / desc.name / export_names(desc.name)[kind]


def tool_pose_error(desc, x: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> float:
    """Largest difference between f(q) and the task coordinates of a tool pose."""
    task = desc.task
    if task.startswith("planar"):
        err = max(np.abs(x[:2] - position[:2]).max(), abs(position[2]))
        if task == "planar":
            phi = math.atan2(rotation[1, 0], rotation[0, 0])
            err = max(err, abs(np.angle(np.exp(1j * (x[2] - phi)))))
        return err
    err = np.abs(x[:3] - position).max()
    if task in ("spatial_zyz", "spatial_rpy"):
        err = max(err, np.abs(rotation_of(task.split("_")[1], x[3:]) - rotation).max())
    return err


def mujoco_model(xml: str | Path):
    model = (mujoco.MjModel.from_xml_path(str(xml)) if isinstance(xml, Path)
             else mujoco.MjModel.from_xml_string(xml))
    return model, mujoco.MjData(model)


@pytest.fixture(scope="module", params=ROBOTS)
def shipped(request):
    return load_shipped(request.param)


def test_mujoco_on_the_mjcf_matches_the_generated_functions(shipped):
    desc, robot = shipped
    model, data = mujoco_model(exported(desc, "mjcf"))
    site = model.site(TOOL_SITE).id
    n = desc.dof
    worst = dict(H=0.0, bias=0.0, tool=0.0, J=0.0)
    for q, qd in zip(*states(desc)):
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        H = np.zeros((n, n))
        mujoco.mj_fullM(model, data, H)
        worst["H"] = max(worst["H"], np.abs(H - robot.inertia(q)).max())
        bias = robot.coriolis(q, qd) @ qd + robot.gravity(q)
        worst["bias"] = max(worst["bias"], np.abs(data.qfrc_bias - bias).max())
        worst["tool"] = max(worst["tool"], tool_pose_error(
            desc, robot.fk(q), data.site_xpos[site], data.site_xmat[site].reshape(3, 3)))
        jp, jr = np.zeros((3, n)), np.zeros((3, n))
        mujoco.mj_jacSite(model, data, jp, jr, site)
        J = robot.jacobian(q)
        rows = 2 if desc.task.startswith("planar") else 3
        worst["J"] = max(worst["J"], np.abs(J[:rows] - jp[:rows]).max())
        if desc.task == "planar":
            worst["J"] = max(worst["J"], np.abs(J[2] - jr[2]).max())
    assert max(worst.values()) < TOL, worst


def test_mjcf_carries_actuators_friction_and_solver_settings(shipped):
    desc, _ = shipped
    model, _ = mujoco_model(exported(desc, "mjcf"))
    joints = desc.joints
    column = np.array
    np.testing.assert_array_equal(model.dof_armature, column([j.rotor_inertia for j in joints]))
    np.testing.assert_array_equal(model.dof_damping, column([j.viscous_friction for j in joints]))
    np.testing.assert_array_equal(model.dof_frictionloss,
                                  column([j.coulomb_friction for j in joints]))
    np.testing.assert_array_equal(model.actuator_gear[:, 0],
                                  column([j.torque_per_volt for j in joints]))
    np.testing.assert_array_equal(model.actuator_ctrlrange,
                                  column([[-j.voltage_limit, j.voltage_limit] for j in joints]))
    assert model.actuator_ctrllimited.all()
    limited = [math.isfinite(j.lower) for j in joints]
    np.testing.assert_array_equal(model.jnt_limited.astype(bool), limited)
    np.testing.assert_array_equal(model.jnt_range[limited],
                                  column([[j.lower, j.upper] for j in joints])[limited])
    np.testing.assert_array_equal(model.jnt_type, [mujoco.mjtJoint.mjJNT_SLIDE
                                                   if j.type == "prismatic" else
                                                   mujoco.mjtJoint.mjJNT_HINGE for j in joints])
    assert model.opt.timestep == MJCF_TIMESTEP
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    np.testing.assert_allclose(model.opt.gravity,
                               desc.gravity * np.array(desc.gravity_direction), atol=0)
    np.testing.assert_array_equal(model.dof_solref, [SOLREF_FRICTION] * desc.dof)
    np.testing.assert_array_equal(model.dof_solimp, [SOLIMP_FRICTION] * desc.dof)


def pinocchio_model(urdf: Path, desc):
    model = pin.buildModelFromUrdf(str(urdf))
    assert [model.names[i] for i in range(1, model.njoints)] == [j.name for j in desc.joints]
    model.armature = np.array([j.rotor_inertia for j in desc.joints])
    model.gravity = pin.Motion(desc.gravity * np.array(desc.gravity_direction, float),
                               np.zeros(3))
    return model, model.createData(), model.getFrameId(link_names(desc)["tool"])


def test_pinocchio_on_the_urdf_matches_the_generated_functions(shipped):
    desc, robot = shipped
    wrapped = derive.load_description(exported(desc, "urdf_wrapper"))
    model, data, tool = pinocchio_model(exported(desc, "urdf"), wrapped)
    worst = dict(H=0.0, bias=0.0, tool=0.0)
    for q, qd in zip(*states(desc)):
        H = np.triu(pin.crba(model, data, q))
        H = H + np.triu(H, 1).T
        worst["H"] = max(worst["H"], np.abs(H - robot.inertia(q)).max())
        bias = pin.rnea(model, data, q, qd, np.zeros(desc.dof))
        worst["bias"] = max(worst["bias"], np.abs(
            bias - robot.coriolis(q, qd) @ qd - robot.gravity(q)).max())
        pin.framesForwardKinematics(model, data, q)
        pose = data.oMf[tool]
        worst["tool"] = max(worst["tool"], tool_pose_error(desc, robot.fk(q), pose.translation,
                                                           pose.rotation))
    assert max(worst.values()) < TOL, worst


def _strip(desc):
    return dataclasses.replace(desc, path="", sha256="", urdf_path="")


def _through_urdf(desc, folder: Path):
    folder.mkdir()
    files = export_files(desc, ("urdf",))
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return derive.load_description(folder / export_names(desc.name)["urdf_wrapper"]), files


@pytest.mark.parametrize("name", ROBOTS)
def test_urdf_round_trip_is_identical(name, tmp_path):
    """URDF₁ = export(d₀) → d₁ → URDF₂ → d₂: d₁ = d₂ and URDF₂ = URDF₃ byte for byte; d₁
    is d₀ up to the URDF reader's rounding of m·c/m (≤ 1 ulp) and, for planar chains, the
    lamina completion I_xx = I_yy = I_zz / 2 (derive.export)."""
    d0 = derive.load_description(derive.shipped_descriptions()[name])
    d1, _ = _through_urdf(d0, tmp_path / "1")
    d2, urdf2 = _through_urdf(d1, tmp_path / "2")
    _, urdf3 = _through_urdf(d2, tmp_path / "3")
    assert _strip(d1) == _strip(d2)
    assert urdf2 == urdf3
    assert (d1.task, d1.gravity, d1.gravity_direction, d1.tool_xyz, d1.tool_rpy) == (
        d0.task, d0.gravity, d0.gravity_direction, d0.tool_xyz, d0.tool_rpy)
    for j0, j1 in zip(d0.joints, d1.joints, strict=True):
        same = ("name", "type", "origin_xyz", "origin_rpy", "axis", "mass", "rotor_inertia",
                "viscous_friction", "coulomb_friction", "lower", "upper", "velocity_limit",
                "torque_per_volt", "voltage_limit", "encoder_counts")
        assert [getattr(j0, f) for f in same] == [getattr(j1, f) for f in same]
        np.testing.assert_allclose(j1.com, j0.com, rtol=2.3e-16, atol=0)
        inertia0 = np.array(j0.inertia)
        if d0.chain == "planar":
            inertia0[0, 0] = inertia0[1, 1] = inertia0[2, 2] / 2
        np.testing.assert_array_equal(np.array(j1.inertia), inertia0)


COMPOUND_URDF = """<?xml version="1.0"?>
<robot name="tilted">
  <link name="base"/>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 -0.05 0.3" rpy="0.3 -0.7 1.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
  <link name="l1"><inertial><origin xyz="0.05 0.02 -0.01" rpy="0.2 0.4 -0.6"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0.003" ixz="-0.002" iyy="0.03" iyz="0.001" izz="0.025"/>
  </inertial></link>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0.01 0.0" rpy="-1.2 0.5 0.25"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
  <link name="l2"><inertial><origin xyz="0.1 0 0.02"/><mass value="1.2"/>
    <inertia ixx="0.004" ixy="0.0005" ixz="0" iyy="0.012" iyz="-0.0007" izz="0.011"/>
  </inertial></link>
  <joint name="c" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.25 0 0" rpy="0.9 0.1 -0.4"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" effort="50" velocity="0.5"/></joint>
  <link name="l3"><inertial><origin xyz="-0.03 0.01 0"/><mass value="0.7"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.003"/></inertial></link>
  <joint name="mount" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0.08 0.02 -0.01" rpy="0.6 -0.3 0.8"/></joint>
  <link name="tip"/>
</robot>
"""


def write_tilted_task(folder: Path) -> Path:
    """``folder``/tilted.toml: COMPOUND_URDF with the task chosen by coordinate names."""
    (folder / "tilted.urdf").write_text(COMPOUND_URDF)
    path = folder / "tilted.toml"
    path.write_text(
        '[robot]\nname = "tilted"\ntitle = "tilted"\nchain = "urdf"\nurdf = "tilted.urdf"\n'
        'tool_link = "tip"\ntask = ["px", "pz", "q:c"]\ngravity = 9.81\n'
        'gravity_direction = [0, 0, -1]\n')
    return path


def test_compound_rotations_and_full_inertia_match_pinocchio_on_the_original(tmp_path):
    """Three non-zero rpy angles per origin (the order of rotations matters), a rotated
    inertial frame and a full tensor: both exports against Pinocchio reading the original."""
    original = tmp_path / "tilted.urdf"
    original.write_text(COMPOUND_URDF)
    desc = derive.load_description(original)
    ref = pin.buildModelFromUrdf(str(original))
    ref_data, ref_tool = ref.createData(), ref.getFrameId("tip")
    (tmp_path / "out").mkdir()
    urdf = tmp_path / "out" / "tilted.urdf"
    urdf.write_bytes(export_files(desc, ("urdf",))["tilted.urdf"])
    ours, ours_data, ours_tool = pinocchio_model(urdf, desc)
    model, data = mujoco_model(mjcf_text(desc))
    site = model.site(TOOL_SITE).id
    for q, qd in zip(*states(desc, 20)):
        H_ref = pin.crba(ref, ref_data, q)
        H_ref = np.triu(H_ref) + np.triu(H_ref, 1).T
        bias_ref = pin.rnea(ref, ref_data, q, qd, np.zeros(3))
        pin.framesForwardKinematics(ref, ref_data, q)
        tool_ref = ref_data.oMf[ref_tool]
        H_ours = pin.crba(ours, ours_data, q)
        np.testing.assert_allclose(np.triu(H_ours) + np.triu(H_ours, 1).T, H_ref, atol=TOL)
        np.testing.assert_allclose(pin.rnea(ours, ours_data, q, qd, np.zeros(3)), bias_ref,
                                   atol=TOL)
        pin.framesForwardKinematics(ours, ours_data, q)
        np.testing.assert_allclose(ours_data.oMf[ours_tool].homogeneous,
                                   tool_ref.homogeneous, atol=TOL)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        H = np.zeros((3, 3))
        mujoco.mj_fullM(model, data, H)
        np.testing.assert_allclose(H, H_ref, atol=TOL)
        np.testing.assert_allclose(data.qfrc_bias, bias_ref, atol=TOL)
        np.testing.assert_allclose(data.site_xpos[site], tool_ref.translation, atol=TOL)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), tool_ref.rotation,
                                   atol=TOL)


def test_generated_folder_holds_the_exports():
    desc = derive.load_description(derive.shipped_descriptions()["a465_planar"])
    for name, data in export_files(desc).items():
        assert (ROOT / "generated" / "a465_planar" / name).read_bytes() == data, name



@pytest.mark.parametrize("name", sorted(derive.shipped_descriptions()))
def test_the_generated_readme_names_every_file_of_its_folder(name):
    """The folder's README.md table, against the files its manifest lists (subfolders by
    name: demo/, target/)."""
    folder = ROOT / "generated" / name
    files = json.loads((folder / "manifest.json").read_text())["files"]
    readme = (folder / "README.md").read_text()
    named = {f for f in files if f"`{f}`" in readme or f"`{f.split('/')[0]}/`" in readme}
    assert set(files) - named == {"README.md"}

def test_export_command_writes_the_format_asked_and_rejects_bad_input(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "derive.export", *args], cwd=ROOT,
                              capture_output=True, text=True, timeout=120)

    done = run("mjcf", "--robot", "two_link_planar", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["two_link_planar.mjcf.xml"]
    bad = tmp_path / "bad.toml"
    bad.write_text((ROOT / "derive" / "robots" / "two_link_planar.toml").read_text()
                   .replace("mass = 0.8", "mass = -0.8"))
    refused = run("urdf", "--spec", str(bad), "--out", str(tmp_path / "no"))
    assert refused.returncode == 2
    assert "joints[1].mass: must be > 0" in refused.stderr
    assert not (tmp_path / "no").exists()



def test_export_to_a_folder_that_cannot_be_made_is_exit_2_naming_it(tmp_path, capsys):
    from derive.export import main

    plain = tmp_path / "a_file"
    plain.write_text("not a folder\n")
    for out in (plain, plain / "below"):
        assert main(["urdf", "--robot", "two_link_planar", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --out {out}: ") and "Traceback" not in err
    assert plain.read_text() == "not a folder\n"

def test_a_continuous_joint_is_exported_without_limits(tmp_path):
    source = tmp_path / "tilted.urdf"
    source.write_text(COMPOUND_URDF.replace('name="a" type="revolute"',
                                            'name="a" type="continuous"'))
    desc = derive.load_description(source)
    assert desc.joints[0].type == "continuous" and desc.joints[0].lower == -math.inf
    model, _ = mujoco_model(mjcf_text(desc))
    assert model.jnt_limited.tolist() == [0, 1, 1]
    d1, _ = _through_urdf(desc, tmp_path / "1")
    d2, _ = _through_urdf(d1, tmp_path / "2")
    assert _strip(d1) == _strip(d2) and d1.joints[0].type == "continuous"


def test_a_task_chosen_by_coordinate_names_survives_the_round_trip(tmp_path):
    d0 = derive.load_description(write_tilted_task(tmp_path))
    d1, _ = _through_urdf(d0, tmp_path / "1")
    d2, _ = _through_urdf(d1, tmp_path / "2")
    assert d0.task == d1.task == "px,pz,q:c" and _strip(d1) == _strip(d2)


def test_joint_names_that_collide_with_exported_names_get_a_suffix(tmp_path):
    """A joint named ``base`` (link ``base_link``) or ``tool0_mount``: every exported name
    stays unique, and the round trip still holds."""
    text = (COMPOUND_URDF.replace('name="a"', 'name="base"').replace('"b"', '"tool0_mount"')
            .replace('name="c"', 'name="tool0"'))
    (tmp_path / "tilted.urdf").write_text(text)
    desc = derive.load_description(tmp_path / "tilted.urdf")
    names = link_names(desc)
    assert names == {"base": "base_link_2", "tool": "tool0", "mount": "tool0_mount_2",
                     "bodies": ["base_link", "tool0_mount_link", "tool0_link"]}
    d1, _ = _through_urdf(desc, tmp_path / "1")
    d2, _ = _through_urdf(d1, tmp_path / "2")
    assert _strip(d1) == _strip(d2) and d1.tool_link == "tool0"
    mujoco_model(mjcf_text(desc))  # MuJoCo accepts the names
