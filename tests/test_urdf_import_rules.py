"""The URDF import's own decisions, accepted side: what it reports, lumps and overrides.

Refusals are in the corpus (test_description_corpus.py); here the import must accept a
file and say what it did: the tool-frame rule with the candidates it did not choose,
robot names made identifiers, inertias that break the triangle inequality, mimic
values, TOML overrides applied before validation, and `python -m derive` printing the
notices and refusing to write two descriptions into one folder.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from derive import load_description
from derive.__main__ import main

DATA = Path(__file__).parent / "data" / "urdf"


def edited(tmp_path: Path, source: str, *edits: tuple[str, str], name: str = "") -> Path:
    text = (DATA / source).read_text()
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / (name or source)
    path.write_text(text)
    return path


def test_ur5_tool_frame_rule_is_reported_with_the_candidates():
    desc = load_description(DATA / "ur5_robot.urdf")
    assert desc.tool_link == "tool0"
    assert desc.notices == ("tool frame: link 'tool0' (the link named by the rule *tool0, "
                            "*_tcp, *flange (in that order); the chain ends; no tool_link "
                            "given); not chosen: wrist_3_link, ee_link",)


@pytest.mark.parametrize("name", ["ur_tool0", "hand_tcp", "tool_flange"])
def test_conventional_tool_names_are_chosen_by_their_ending(tmp_path, name):
    """ur3e's ur_tool0 (and a *_tcp, a *flange) is the tool by the rule, not ee_link."""
    path = edited(tmp_path, "ur5_robot.urdf", ('<link name="tool0">', f'<link name="{name}">'),
                  ('<child link="tool0"/>', f'<child link="{name}"/>'))
    desc = load_description(path)
    assert desc.tool_link == name
    assert "by the rule *tool0, *_tcp, *flange" in desc.notices[0]


def test_all_zero_limits_are_read_as_absent_and_asked_for(tmp_path, capsys):
    """The SolidWorks exporter's lower = upper = effort = velocity = 0 (example-robot-data's
    double pendulum, vendored): refused naming the TOML lines the plant needs; with them
    given the pendulum derives, and the reading is printed."""
    shutil.copy(DATA / "double_pendulum.urdf", tmp_path)
    spec = tmp_path / "pendulum.toml"
    head = ('[robot]\nname = "pendulum"\ntitle = "Double pendulum"\nchain = "urdf"\n'
            'urdf = "double_pendulum.urdf"\ntool_link = "link2"\ntask = ["py", "roll"]\n'
            'gravity = 9.81\ngravity_direction = [0, 0, -1]\n')
    spec.write_text(head + '[[joints]]\nname = "joint1"\nlimits = [-3.0, 3.0]\n')
    assert main(["--spec", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("joint 'joint1' <limit>: lower = upper = effort = velocity = 0, the exporter's "
            "\"not given\" (SolidWorks): read as absent; the plant needs velocity_limit, "
            "torque_per_volt: give them in its table joints[0]: [[joints]] name = \"joint1\"; "
            "velocity_limit = v_max; torque_per_volt = k (effort per volt)") in err
    joint = '[[joints]]\nname = "{}"\nlimits = [-3.0, 3.0]\nvelocity_limit = 5.0\n' \
            'torque_per_volt = 0.5\n'
    spec.write_text(head + joint.format("joint1") + joint.format("joint2"))
    desc = load_description(spec)
    assert [j.torque_per_volt for j in desc.joints] == [0.5, 0.5]
    assert any("all zero (the exporter's \"not given\"), read as absent" in n
               for n in desc.notices)
    assert main(["--spec", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 0


def test_an_arm_axis_above_a_locked_jaw_is_not_a_jaw(tmp_path):
    """SO-101's case: with the jaw locked, wrist_roll is the last joint and its child link
    (named gripper here) carries the jaw: not a leaf, so an arm axis, whatever the names."""
    shutil.copy(DATA / "so100.urdf", tmp_path)
    spec = tmp_path / "so100_locked.toml"
    spec.write_text('[robot]\nname = "so100_locked"\ntitle = "SO-ARM100, jaw locked"\n'
                    'chain = "urdf"\nurdf = "so100.urdf"\n'
                    'task = ["px", "py", "pz", "roll", "pitch"]\ngravity = 9.81\n'
                    'gravity_direction = [0, 0, -1]\nlock = { gripper = 0.0 }\n')
    desc = load_description(spec)
    assert [j.name for j in desc.joints][-1] == "wrist_roll"
    assert desc.tool_link == "gripper"


@pytest.mark.parametrize("urdf, jaw", [("so100.urdf", "gripper"), ("z1.urdf", "jointGripper"),
                                       ("kuka_iiwa.toml", None),
                                       ("xarm6_robot.urdf", None)])
def test_a_light_leaf_is_a_jaw_only_if_it_swings(urdf, jaw):
    """A light leaf link with nothing attached is a jaw if it swings about its joint (its
    centre of mass off the axis: SO-ARM100 30 mm, Z1 13.7 mm), an arm axis if it turns
    about its own centre (the iiwa's and the xArm6's last links, which the first jaw
    rule refused, carry no tool frame in these files)."""
    from derive.description_types import DescriptionError

    if jaw is None:
        desc = load_description(DATA / urdf)
        assert len(desc.joints) in (6, 7)
        return
    with pytest.raises(DescriptionError, match=rf"joint '{jaw}': the last joint of the chain "
                       r"looks like a gripper jaw \(.* and swings: its centre of mass is "
                       r"[0-9.]+ mm off the joint's axis, over 10 mm\)"):
        load_description(DATA / urdf)


@pytest.mark.parametrize("urdf_name, made", [("UF_ROBOT", "uf_robot"), ("casadi", "casadi_robot"),
                                             ("7-axis arm", "robot_7_axis_arm")])
def test_robot_name_is_made_an_identifier_with_a_notice(tmp_path, urdf_name, made):
    path = edited(tmp_path, "ur5_robot.urdf", ('<robot name="ur5"', f'<robot name="{urdf_name}"'))
    desc = load_description(path)
    assert desc.name == made
    assert (f"robot name: the URDF's <robot name> {urdf_name!r} is not a lower-case, "
            f"unreserved identifier; using {made!r} (set robot.name to choose)") in desc.notices


def test_effort_zero_is_fine_when_the_toml_gives_torque_per_volt(tmp_path):
    """Overrides apply before validation: effort 0 only matters for the default."""
    edited(tmp_path, "TwoDofs.urdf", ('<limit effort="30" velocity="1.0" lower="-3.14"',
                                      '<limit effort="0" velocity="1.0" lower="-3.14"'))
    toml = (DATA / "twodofs.toml").read_text() + (
        '\n[[joints]]\nname = "J1"\ntorque_per_volt = 2.5\nlimits = [-1.0, 1.5]\n'
        'velocity_limit = 0.5\n')
    (tmp_path / "twodofs.toml").write_text(toml)
    desc = load_description(tmp_path / "twodofs.toml")
    j1, j2 = desc.joints
    assert (j1.torque_per_volt, j1.lower, j1.upper, j1.velocity_limit) == (2.5, -1.0, 1.5, 0.5)
    assert (j2.torque_per_volt, j2.lower, j2.upper) == (3.0, -3.14, 3.14)  # 30 N m / 10 V


def test_triangle_inequality_violation_is_a_warning(tmp_path):
    path = edited(tmp_path, "TwoDofs.urdf", (
        '<inertia ixx="0.001" iyy="0.001" izz="0.001"',
        '<inertia ixx="0.001" iyy="0.001" izz="0.003"'))
    (tmp_path / "twodofs.toml").write_text((DATA / "twodofs.toml").read_text())
    desc = load_description(tmp_path / "twodofs.toml")
    assert path.exists() and ("warning: link 'Link1' <inertia>: principal moments violate the "
                              "triangle inequality (I1 + I2 >= I3): no rigid body has this "
                              "inertia") in desc.notices
    assert not any("warning" in n for n in load_description(DATA / "twodofs.toml").notices)


def test_semidefinite_inertia_and_marker_links_are_accepted(tmp_path):
    """A thin rod (no inertia about its own axis) and the published massless Tip."""
    edited(tmp_path, "TwoDofs.urdf", ('<inertia ixx="0.001" iyy="0.001" izz="0.001"',
                                      '<inertia ixx="0.001" iyy="0" izz="0.001"'))
    (tmp_path / "twodofs.toml").write_text((DATA / "twodofs.toml").read_text())
    desc = load_description(tmp_path / "twodofs.toml")
    assert desc.joints[0].inertia[1][1] == 0.0 and desc.tool_link == "Tip"


def test_mimic_value_is_multiplier_times_value_plus_offset(tmp_path):
    edited(tmp_path, "panda.urdf", ('<mimic joint="panda_finger_joint1"/>',
                                    '<mimic joint="panda_finger_joint1" multiplier="-0.5" '
                                    'offset="0.035"/>'))
    shutil.copy(DATA / "panda_locked.toml", tmp_path)
    locked = dict(load_description(tmp_path / "panda_locked.toml").locked)
    assert locked["panda_finger_joint1"] == 0.02
    assert locked["panda_finger_joint2"] == pytest.approx(-0.5 * 0.02 + 0.035, abs=1e-15)


def test_derive_prints_notices_and_keeps_two_descriptions_apart(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--spec", str(DATA / "twodofs.toml"), "--out", str(out)]) == 0
    assert ("  tool frame: link 'Tip' (the only leaf link fixed to joint 'J2'; the chain ends; "
            "no tool_link given); not chosen: Link2\n") in capsys.readouterr().out
    other = tmp_path / "other.toml"
    other.write_text((DATA / "twodofs.toml").read_text().replace(
        'urdf = "TwoDofs.urdf"', f'urdf = "{DATA / "TwoDofs.urdf"}"'))
    before = (out / "twodofs" / "manifest.json").read_bytes()
    assert main(["--spec", str(other), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"error: {out / 'twodofs'}: <folder>: was generated from 'twodofs.toml'; 'other.toml' "
        "is another description named 'twodofs': refusing to write over it (give one of them "
        "another robot.name, or remove the folder)\n")
    assert (out / "twodofs" / "manifest.json").read_bytes() == before
    assert main(["--spec", str(DATA / "twodofs.toml"), "--out", str(out), "--quiet"]) == 0


def test_symmetric_eigenvalues_match_numpy():
    import numpy as np

    from derive.rigid_bodies import symmetric_eigenvalues

    rng = np.random.default_rng(7)
    for _ in range(200):
        a = rng.normal(size=(3, 3))
        a = a + a.T if rng.random() < 0.8 else np.diag(rng.normal(size=3))
        ours = symmetric_eigenvalues(tuple(tuple(float(v) for v in row) for row in a))
        np.testing.assert_allclose(ours, np.linalg.eigvalsh(a), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("text, name", [("UF_ROBOT", "uf_robot"), ("ur5", "ur5"),
                                        ("--Panda  Arm--", "panda_arm"), ("7dof", "robot_7dof"),
                                        ("", "robot"), ("stdio", "stdio"),
                                        ("casadi", "casadi_robot"),
                                        ("Stäubli TX2", "st_ubli_tx2")])
def test_identifier(text, name):
    from derive.fields import identifier, is_name

    assert identifier(text) == name and is_name(name)


def test_two_descriptions_of_one_name_in_one_run_are_refused(tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text((DATA / "twodofs.toml").read_text().replace(
        'urdf = "TwoDofs.urdf"', f'urdf = "{DATA / "TwoDofs.urdf"}"'))
    out = tmp_path / "out"
    first = DATA / "twodofs.toml"
    assert main(["--spec", str(first), "--spec", str(other), "--out", str(out), "--quiet"]) == 2
    assert capsys.readouterr().err == (
        f"error: {other}: robot.name: robot 'twodofs' is given twice in this run (also by "
        f"{first}): two descriptions never write into one folder\n")
    assert not out.exists()


def test_reads_are_bounded(tmp_path):
    """A FIFO is refused before it is opened (open would wait for a writer); a regular
    file longer than MAX_FILE_BYTES is refused after reading one byte past the bound."""
    import os

    from derive import DescriptionError
    from derive.description import MAX_FILE_BYTES

    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(DescriptionError) as info:
        load_description(fifo)
    assert str(info.value) == (f"{fifo}: <file>: is not a regular file (a device, FIFO or "
                               "folder: reading it may never end)")
    big = tmp_path / "big.urdf"
    with open(big, "wb") as stream:
        stream.truncate(MAX_FILE_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(DescriptionError) as info:
        load_description(big)
    assert str(info.value) == (f"{big}: <file>: is longer than {MAX_FILE_BYTES} bytes (the "
                               "limit for a description or URDF file)")


def test_deep_and_wide_urdfs_are_refused_not_recursed(tmp_path):
    from derive import DescriptionError

    def chain(n: int) -> str:
        links = "".join(f'<link name="l{i}"/>' for i in range(n))
        joints = "".join(f'<joint name="j{i}" type="fixed"><parent link="l{i}"/>'
                         f'<child link="l{i + 1}"/></joint>' for i in range(n - 1))
        return f'<robot name="deep">{links}{joints}</robot>'

    path = tmp_path / "deep.urdf"
    for n, rule in ((3000, "link 'l257': is more than 256 joints from the root (the limit for "
                     "a URDF here)"),
                    (10_001, "<robot>: has 10001 links, more than 10000 (the limit for a URDF "
                     "here)")):
        path.write_text(chain(n))
        with pytest.raises(DescriptionError) as info:
            load_description(path)
        assert str(info.value) == f"{path}: {rule}"


def test_massless_arm_link_is_accepted_and_agrees_with_pinocchio(tmp_path):
    """rrp_arm's boom without <inertial>: the shoulder still moves the slider, so H(q) > 0;
    the validator's H(q) matches Pinocchio's crba on the same edited file."""
    import numpy as np

    pytest.importorskip("pinocchio")
    from pinocchio_reference import Reference

    import derive
    from derive.rigid_bodies import joint_space_inertia

    robots = Path(derive.__file__).parent / "robots"
    text = (robots / "rrp_arm.urdf").read_text()
    start = text.index('<link name="boom">')
    end = text.index("</link>", start)
    (tmp_path / "rrp_arm.urdf").write_text(text[:start] + '<link name="boom">' + text[end:])
    (tmp_path / "rrp_arm.toml").write_text((robots / "rrp_arm.toml").read_text())
    desc = load_description(tmp_path / "rrp_arm.toml")
    assert desc.joints[1].mass == 0.0
    ref = Reference.from_description(desc)
    for q in np.random.default_rng(2).uniform([-2, -1, 0], [2, 1, 0.3], (10, 3)):
        np.testing.assert_allclose(joint_space_inertia(desc.joints, q), ref.inertia(q),
                                   rtol=0.0, atol=1e-12)


def test_lock_and_overrides_follow_the_angle_unit(tmp_path):
    import math

    shutil.copy(DATA / "panda.urdf", tmp_path)
    text = (DATA / "panda_locked.toml").read_text()
    deg = 0.5 * 180.0 / math.pi
    (tmp_path / "panda_locked.toml").write_text(text.replace(
        "lock = { panda_joint3 = 0.5,", f'angle_unit = "deg"\nlock = {{ panda_joint3 = {deg!r},')
        + '\n[[joints]]\nname = "panda_joint1"\nlimits = [-90.0, 90.0]\nvelocity_limit = 90.0\n')
    degrees, radians = load_description(tmp_path / "panda_locked.toml"), load_description(
        DATA / "panda_locked.toml")
    assert dict(degrees.locked)["panda_joint3"] == pytest.approx(0.5, abs=1e-15)
    assert degrees.joints[1:] == radians.joints[1:]
    j1 = degrees.joints[0]
    assert (j1.lower, j1.upper, j1.velocity_limit) == pytest.approx(
        (-math.pi / 2, math.pi / 2, math.pi / 2), abs=1e-15)


def test_placeholder_effort_is_flagged_with_how_to_give_actuator_data(tmp_path):
    """iCub's 50000 (and Jaco's 2000) in <limit effort> would become the plant's gain:
    an effort over 1000x what the joint's own links could ever need (gravity and inertia
    bounds for every configuration, derive.urdf.effort_bound) is reported, naming the
    TOML lines; the published UR5's own efforts are not."""
    assert not [n for n in load_description(DATA / "ur5_robot.urdf").notices
                if "placeholder" in n]
    path = edited(tmp_path, "ur5_robot.urdf",
                  ('<limit effort="28.0" lower="-6.28318530718" upper="6.28318530718" '
                   'velocity="3.2"/>\n    <dynamics damping="0.0" friction="0.0"/>\n  </joint>\n'
                   '  <link name="wrist_2_link">',
                   '<limit effort="50000" lower="-6.28318530718" upper="6.28318530718" '
                   'velocity="3.2"/>\n    <dynamics damping="0.0" friction="0.0"/>\n  </joint>\n'
                   '  <link name="wrist_2_link">'))
    flagged = [n for n in load_description(path).notices if "placeholder" in n]
    assert len(flagged) == 1 and flagged[0].startswith(
        "joint 'wrist_2_joint': <limit effort> 50000 N m is over 1000x what its own links "
        "could ever need (")
    assert ('torque_per_volt = 5000 N m/V. Give the actuator\'s own data in the TOML: '
            '[[joints]] name = "wrist_2_joint"; torque_per_volt = ') in flagged[0]
