"""Robot descriptions: a TOML (or URDF) file in, a validated, frozen description out.

The description is the only input of the pipeline (docs/DESIGN.md). It holds the chain, the
rigid-body parameters the plant and the tests need, the actuator and sensor data of the
simulated arm, and the provenance of every number. Loading validates all of it and
raises :class:`DescriptionError` naming the file, the field and the rule broken.

Four ways to write the chain (``[robot] chain``), one description out:

- ``planar``: revolute joints about parallel z axes, links along x (Arteaga's arm);
- ``dh`` / ``mdh``: a standard (distal) or modified (Craig, proximal) Denavit–Hartenberg
  table, :mod:`derive.dh`;
- ``urdf``: a URDF file named by the TOML (or given directly), :mod:`derive.urdf`: the
  arm from the root link to ``tool_link``, joints off that path and those of
  ``lock = {joint = value}`` held fixed, what the import decided in ``notices``;
- ``mjcf``: an MJCF (MuJoCo) file named by the TOML (or given directly, ``.xml`` or
  ``.mjcf``), :mod:`derive.mjcf`: the same rules, the tool a site or a body
  (``tool_site``, ``tool_body``), gravity from ``<option gravity>`` unless the TOML says.

The readers build the types of :mod:`derive.description_types` with the field reader of
:mod:`derive.fields`; this module validates what they give (task and joint count, names,
H(q) > 0 at a few configurations, :mod:`derive.rigid_bodies`), so data flow one way.
Text that reaches generated files (the title, the description's file name) is limited
to :data:`derive.fields.TEXT_CHARACTERS`; robot names that would shadow C headers are
reserved; no file is read past :data:`MAX_FILE_BYTES`.

Whatever the input, every :class:`Joint` carries the exact origin of its frame in its
parent joint's frame (xyz + rpy, URDF convention, at q = 0), its axis and type, and the
link it moves as mass, centre of mass and inertia about the COM *in the joint frame*.

Units are SI throughout, except that angle fields may be written in degrees when the
``[robot]`` table says ``angle_unit = "deg"``; :func:`_angle_factor` is the one place
where that conversion happens (URDF angles are radians by the URDF standard).
"""

from __future__ import annotations

import hashlib
import math
import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .description_types import DescriptionError, Joint, Matrix3, RobotDescription, Vector3
from .dh import DhRow, dh_chain
from .fields import (
    MAX_ROBOT_NAME,
    MAX_TORQUE_PER_VOLT,
    MAX_VOLTAGE,
    RESERVED_NAMES,
    TEXT_CHARACTERS,
    TEXT_RULE,
    check_inertia,
    identifier,
    is_name,
)
from .fields import FieldReader as _Reader
from .rigid_bodies import mass_matrix_problem
from .task import parse_task
from .transforms import Transform

CHAIN_KINDS = ("planar", "dh", "mdh", "urdf", "mjcf")
#: file suffixes read as a bare MJCF
MJCF_SUFFIXES = (".xml", ".mjcf")
JOINT_TYPES = ("revolute", "continuous", "prismatic")
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}

__all__ = ["DescriptionError", "Joint", "Matrix3", "RobotDescription", "Vector3",
           "check_inertia", "load_description", "parse_description", "shipped_descriptions"]


_ROBOT_KEYS = {
    "name": "required",
    "title": "required",
    "chain": "required",
    "task": "required",
    "angle_unit": "optional",
    "gravity": "required",
    "gravity_direction": "required",
    "sources": "optional",
}
_DH_ROBOT_KEYS = {**_ROBOT_KEYS, "tool": "optional"}
_URDF_ROBOT_KEYS = {**_ROBOT_KEYS, "name": "optional", "urdf": "required",
                    "tool_link": "optional", "lock": "optional"}
_MJCF_ROBOT_KEYS = {**_ROBOT_KEYS, "name": "optional", "mjcf": "required",
                    "gravity": "optional", "gravity_direction": "optional",
                    "tool_site": "optional", "tool_body": "optional", "lock": "optional"}
_TOOL_KEYS = {"xyz": "optional", "rpy": "optional"}
_ACTUATOR_KEYS = {
    "rotor_inertia": "required",
    "viscous_friction": "required",
    "coulomb_friction": "required",
    "limits": "required",
    "velocity_limit": "required",
    "torque_per_volt": "required",
    "voltage_limit": "required",
    "encoder_counts": "required",
}
_JOINT_KEYS = {
    "name": "required",
    "length": "required",
    "mass": "required",
    "com": "required",
    "inertia_zz": "required",
    **_ACTUATOR_KEYS,
    "sources": "optional",
}
_DH_JOINT_KEYS = {
    "name": "required",
    "type": "optional",
    "a": "required",
    "alpha": "required",
    "d": "required",
    "theta": "required",
    "mass": "required",
    "com": "required",
    "inertia": "required",
    **_ACTUATOR_KEYS,
    "sources": "optional",
}
_URDF_JOINT_KEYS = {
    "name": "required",
    "rotor_inertia": "optional",
    "torque_per_volt": "optional",
    "voltage_limit": "optional",
    "encoder_counts": "optional",
    "limits": "optional",
    "velocity_limit": "optional",
    "viscous_friction": "optional",
    "coulomb_friction": "optional",
    "sources": "optional",
}
def _angle_factor(reader: _Reader, robot: dict) -> float:
    """The single place where configured angle units become radians."""
    unit = robot.get("angle_unit", "rad")
    return ANGLE_UNITS[reader.choice(unit, "robot.angle_unit", tuple(ANGLE_UNITS))]


def _actuator(reader: _Reader, raw: dict, where: str, angle: float, revolute: bool) -> dict:
    """The fields every joint of a TOML chain carries besides its geometry and body."""
    limits = reader.vector(raw["limits"], f"{where}.limits", 2)
    scale = angle if revolute else 1.0
    lower, upper = limits[0] * scale, limits[1] * scale
    if not lower < upper:
        raise reader.fail(f"{where}.limits", f"lower limit must be below upper, got {limits}")
    return dict(
        rotor_inertia=reader.number(raw["rotor_inertia"], f"{where}.rotor_inertia",
                                    nonnegative=True),
        viscous_friction=reader.number(raw["viscous_friction"], f"{where}.viscous_friction",
                                       nonnegative=True),
        coulomb_friction=reader.number(raw["coulomb_friction"], f"{where}.coulomb_friction",
                                       nonnegative=True),
        lower=lower,
        upper=upper,
        velocity_limit=reader.number(raw["velocity_limit"], f"{where}.velocity_limit",
                                     positive=True) * scale,
        torque_per_volt=reader.number(raw["torque_per_volt"], f"{where}.torque_per_volt",
                                      positive=True),
        voltage_limit=reader.number(raw["voltage_limit"], f"{where}.voltage_limit",
                                    positive=True),
        encoder_counts=reader.counts(raw["encoder_counts"], f"{where}.encoder_counts",
                                     revolute),
    )


def _planar_joint(reader: _Reader, raw: Any, index: int, angle: float,
                  offset: float) -> tuple[Joint, float]:
    """Joint ``index`` of a planar chain and the length of its link."""
    where = f"joints[{index}]"
    reader.keys(raw, _JOINT_KEYS, where)
    com = reader.vector(raw["com"], f"{where}.com", 2)
    izz = reader.number(raw["inertia_zz"], f"{where}.inertia_zz", positive=True)
    actuator = _actuator(reader, raw, where, angle, revolute=True)
    joint = Joint(
        name=reader.name(raw["name"], f"{where}.name"),
        type="revolute",
        origin_xyz=(offset, 0.0, 0.0),
        origin_rpy=(0.0, 0.0, 0.0),
        axis=(0.0, 0.0, 1.0),
        mass=reader.number(raw["mass"], f"{where}.mass", positive=True),
        com=(com[0], com[1], 0.0),
        inertia=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, izz)),
        **actuator,
        sources=reader.sources(raw.get("sources", {}), f"{where}.sources", _JOINT_KEYS),
    )
    return joint, reader.number(raw["length"], f"{where}.length", positive=True)


def _planar_chain(reader: _Reader, joints_raw: list, angle: float) -> tuple[tuple, tuple]:
    joints, offset = [], 0.0
    for i, raw in enumerate(joints_raw):
        joint, length = _planar_joint(reader, raw, i, angle, offset)
        joints.append(joint)
        offset = length
    return tuple(joints), ((offset, 0.0, 0.0), (0.0, 0.0, 0.0))


def _dh_chain(reader: _Reader, robot: dict, joints_raw: list, angle: float,
              modified: bool) -> tuple[tuple, tuple]:
    rows = []
    for i, raw in enumerate(joints_raw):
        where = f"joints[{i}]"
        reader.keys(raw, _DH_JOINT_KEYS, where)
        kind = reader.choice(raw.get("type", "revolute"), f"{where}.type", JOINT_TYPES)
        revolute = kind != "prismatic"
        inertia = reader.vector(raw["inertia"], f"{where}.inertia", 6)
        ixx, iyy, izz, ixy, ixz, iyz = inertia
        tensor = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        check_inertia(tensor, reader.fail, f"{where}.inertia")
        rows.append(DhRow(
            name=reader.name(raw["name"], f"{where}.name"),
            type=kind,
            a=reader.number(raw["a"], f"{where}.a"),
            alpha=reader.number(raw["alpha"], f"{where}.alpha") * angle,
            d=reader.number(raw["d"], f"{where}.d"),
            theta=reader.number(raw["theta"], f"{where}.theta") * angle,
            mass=reader.number(raw["mass"], f"{where}.mass", positive=True),
            com=reader.vector(raw["com"], f"{where}.com", 3),
            inertia=tensor,
            actuator=_actuator(reader, raw, where, angle, revolute),
            sources=reader.sources(raw.get("sources", {}), f"{where}.sources",
                                   _DH_JOINT_KEYS),
        ))
    tool = robot.get("tool", {})
    reader.keys(tool, _TOOL_KEYS, "robot.tool")
    tool_xyz = reader.vector(tool.get("xyz", [0.0, 0.0, 0.0]), "robot.tool.xyz", 3)
    tool_rpy = tuple(a * angle for a in reader.vector(tool.get("rpy", [0.0, 0.0, 0.0]),
                                                      "robot.tool.rpy", 3))
    joints, tool_frame = dh_chain(rows, Transform.from_xyz_rpy(tool_xyz, tool_rpy), modified)
    return joints, tool_frame.xyz_rpy()


def _gravity_direction(reader: _Reader, direction: Any) -> tuple[int, int, int]:
    if (not isinstance(direction, list) or len(direction) != 3
            or any(isinstance(v, bool) or v not in (-1, 0, 1) for v in direction)
            or sum(abs(v) for v in direction) != 1):
        raise reader.fail("robot.gravity_direction",
                          "must be a unit axis of the base frame, e.g. [0, -1, 0]")
    return tuple(int(v) for v in direction)


def _check_task(reader: _Reader, task, joints: tuple, chain: str) -> str:
    """``[robot] task`` checked against the chain (derive.task); its canonical text."""
    return parse_task(task, joints, chain, reader.fail)


def _check_names(reader: _Reader, joints: tuple) -> None:
    names = [j.name for j in joints]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise reader.fail(f"joints[{i}].name", f"duplicate joint name {name!r}")


@dataclass
class _Chain:
    """The joints and tool of a description's chain, and what a file-based chain adds."""

    robot: dict  # the robot table (an MJCF may supply its gravity)
    joints: tuple
    tool: tuple  # (xyz, rpy)
    name: str | None
    notices: list
    urdf_path: str = ""
    mjcf_path: str = ""
    tool_link: str = ""
    locked: tuple = ()


def _chain(reader: _Reader, chain: str, robot: dict, joints_raw, angle: float, source: str,
           urdf_raw: bytes | None, mjcf_raw: bytes | None) -> _Chain:
    """Read the chain of kind ``chain``: planar or DH tables from the TOML, or the arm of
    the URDF or MJCF file it names (its tool, locks and notices)."""
    name = robot.get("name")
    if chain == "planar":
        return _Chain(robot, *_planar_chain(reader, joints_raw, angle), name, [])
    if chain in ("dh", "mdh"):
        return _Chain(robot, *_dh_chain(reader, robot, joints_raw, angle, chain == "mdh"),
                      name, [])
    key = chain  # "urdf" or "mjcf": robot.urdf / robot.mjcf names the file
    path = Path(source).parent / reader.text(robot[key], f"robot.{key}")
    if chain == "urdf":
        arm, urdf_raw = _urdf_arm(reader, robot, joints_raw, path, urdf_raw, angle)
    else:
        arm, mjcf_raw = _mjcf_arm(reader, robot, joints_raw, path, mjcf_raw, angle)
    notices = list(arm.notices)
    if name is None and chain == "urdf":
        from .urdf import robot_name

        name = _urdf_robot_name(reader, robot_name(path, urdf_raw), notices)
    elif name is None:
        from .mjcf import robot_name as mjcf_robot_name

        name = _urdf_robot_name(reader, mjcf_robot_name(path, mjcf_raw), notices,
                                "the MJCF's <mujoco model>")
    if chain == "mjcf":
        robot = _mjcf_gravity(reader, robot, arm.gravity, notices)
    return _Chain(robot, arm.joints, (arm.tool_xyz, arm.tool_rpy), name, notices,
                  urdf_path=str(path) if chain == "urdf" else "",
                  mjcf_path=str(path) if chain == "mjcf" else "",
                  tool_link=arm.tool_link, locked=arm.locked)


def parse_description(data: dict, source: str, sha256: str = "", *,
                      urdf_raw: bytes | None = None, bare: bool = False,
                      mjcf_raw: bytes | None = None) -> RobotDescription:
    """Validate parsed TOML ``data``; ``source`` names the file in error messages.

    ``urdf_raw`` (``mjcf_raw``): the bytes of the URDF (MJCF) that ``robot.urdf``
    (``robot.mjcf``) names, when already read; ``bare``: the data stand for a bare URDF or
    MJCF file (no ``task``: chosen by joint count).
    """
    reader = _Reader(source)
    reader.keys(data, {"robot": "required", "joints": "optional"}, "<top level>")
    robot = data["robot"]
    if not isinstance(robot, dict):
        raise reader.fail("robot", "must be a table")
    if "chain" not in robot:
        raise reader.fail("robot.chain", "missing required key")
    chain = reader.choice(robot["chain"], "robot.chain", CHAIN_KINDS)
    spec = {"planar": _ROBOT_KEYS, "dh": _DH_ROBOT_KEYS, "mdh": _DH_ROBOT_KEYS,
            "urdf": _URDF_ROBOT_KEYS, "mjcf": _MJCF_ROBOT_KEYS}[chain]
    reader.keys(robot, dict(spec, task="optional") if bare else spec, "robot")
    angle = _angle_factor(reader, robot)
    joints_raw = data.get("joints", [])
    if chain not in ("urdf", "mjcf") and (not isinstance(joints_raw, list) or not joints_raw):
        raise reader.fail("joints", "must be a non-empty array of tables ([[joints]])")
    c = _chain(reader, chain, robot, joints_raw, angle, source, urdf_raw, mjcf_raw)
    robot, joints, tool, name, notices = c.robot, c.joints, c.tool, c.name, c.notices
    direction = _gravity_direction(reader, robot["gravity_direction"])
    if chain == "planar" and direction[2] != 0:
        raise reader.fail("robot.gravity_direction",
                          "a planar chain moves in the base x-y plane: gravity must lie in it")
    if len(joints) > MAX_JOINTS:
        raise reader.fail("joints", f"at most {MAX_JOINTS} joints, got {len(joints)}: the "
                          "derivation's time grows about as the square of the joints (a "
                          "24-joint general chain takes about a minute of CPU), and a "
                          "square task Jacobian needs a task coordinate per joint")
    _check_names(reader, joints)
    _check_actuators(reader, joints)
    _check_mass_matrix(reader, joints, chain in ("urdf", "mjcf"))
    raw_task = (_bare_task(source, len(joints), chain.upper()) if bare else robot["task"])
    task = _check_task(reader, raw_task, joints, chain)
    return RobotDescription(
        name=reader.robot_name(name, "robot.name"),
        title=reader.safe_text(robot["title"], "robot.title"),
        chain=chain,
        task=task,
        gravity=reader.number(robot["gravity"], "robot.gravity", nonnegative=True),
        gravity_direction=direction,
        joints=joints,
        tool_xyz=tool[0],
        tool_rpy=tool[1],
        sources=reader.sources(robot.get("sources", {}), "robot.sources", spec),
        path=source,
        sha256=sha256,
        urdf_path=c.urdf_path,
        mjcf_path=c.mjcf_path,
        tool_link=c.tool_link,
        locked=c.locked,
        notices=tuple(notices),
    )


def _urdf_arm(reader: _Reader, robot: dict, joints_raw, path: Path,
              urdf_raw: bytes | None, angle: float):
    """(arm, URDF bytes) of a ``chain = "urdf"`` description: its ``[[joints]]``
    overrides, ``robot.lock`` and ``robot.tool_link`` read, then
    :func:`derive.urdf.urdf_chain`."""
    if not isinstance(joints_raw, list):
        raise reader.fail("joints", "must be an array of tables ([[joints]])")
    overrides = {}
    for i, raw in enumerate(joints_raw):
        reader.keys(raw, _URDF_JOINT_KEYS, f"joints[{i}]")
        overrides[reader.text(raw["name"], f"joints[{i}].name")] = (i, raw)
    if urdf_raw is None:
        urdf_raw = read_bounded(path)
    lock = robot.get("lock", {})
    if not isinstance(lock, dict):
        raise reader.fail("robot.lock", "must be a table of joint = value")
    lock = {key: (f"robot.lock.{key}", reader.number(value, f"robot.lock.{key}"))
            for key, value in lock.items()}
    tool_link = robot.get("tool_link")
    if tool_link is not None:
        tool_link = reader.text(tool_link, "robot.tool_link")
    from .urdf import urdf_chain

    return urdf_chain(path, tool_link, overrides, reader, urdf_raw, lock, angle), urdf_raw


def _mjcf_arm(reader: _Reader, robot: dict, joints_raw, path: Path,
              mjcf_raw: bytes | None, angle: float):
    """(arm, MJCF bytes) of a ``chain = "mjcf"`` description, read as :func:`_urdf_arm`
    reads a URDF's, then :func:`derive.mjcf.mjcf_chain`."""
    if not isinstance(joints_raw, list):
        raise reader.fail("joints", "must be an array of tables ([[joints]])")
    overrides = {}
    for i, raw in enumerate(joints_raw):
        reader.keys(raw, _URDF_JOINT_KEYS, f"joints[{i}]")
        overrides[reader.text(raw["name"], f"joints[{i}].name")] = (i, raw)
    if mjcf_raw is None:
        mjcf_raw = read_bounded(path)
    lock = robot.get("lock", {})
    if not isinstance(lock, dict):
        raise reader.fail("robot.lock", "must be a table of joint = value")
    lock = {key: (f"robot.lock.{key}", reader.number(value, f"robot.lock.{key}"))
            for key, value in lock.items()}
    if "tool_site" in robot and "tool_body" in robot:
        raise reader.fail("robot.tool_site", "give tool_site or tool_body, not both")
    tool = None
    if "tool_site" in robot:
        tool = ("robot.tool_site", "site:" + reader.text(robot["tool_site"], "robot.tool_site"))
    elif "tool_body" in robot:
        tool = ("robot.tool_body", reader.text(robot["tool_body"], "robot.tool_body"))
    from .mjcf import mjcf_chain

    return mjcf_chain(path, tool, overrides, reader, mjcf_raw, lock, angle), mjcf_raw


def _mjcf_gravity(reader: _Reader, robot: dict, gravity, notices: list) -> dict:
    """``robot`` with ``gravity`` and ``gravity_direction`` from the MJCF's ``<option
    gravity>`` where the TOML does not give them (it must then lie along a base axis)."""
    given = [k for k in ("gravity", "gravity_direction") if k in robot]
    axes = [k for k, v in enumerate(gravity) if v != 0.0]
    magnitude = math.sqrt(sum(v * v for v in gravity))
    direction = [0, 0, -1]
    if len(axes) == 1:
        direction = [int(math.copysign(1, gravity[k])) if k == axes[0] else 0
                     for k in range(3)]
    said = " ".join(f"{v:g}" for v in gravity)
    if len(given) == 2:
        if robot["gravity"] != magnitude or robot["gravity_direction"] != direction:
            notices.append(f"gravity: the TOML's {robot['gravity']} along "
                           f"{robot['gravity_direction']} is used; the MJCF's <option "
                           f"gravity> is {said}")
        return robot
    if given:
        raise reader.fail(f"robot.{given[0]}", "give gravity and gravity_direction together, "
                          "or neither (then the MJCF's <option gravity> is used)")
    if len(axes) > 1:
        raise reader.fail("robot.gravity_direction", f"the MJCF's <option gravity> {said} "
                          "does not lie along a base axis: give gravity and "
                          "gravity_direction in a TOML wrapper")
    return {**robot, "gravity": magnitude, "gravity_direction": direction}


def _bare_task(source: str, joint_count: int, kind: str = "URDF"):
    """The task of a bare URDF (or MJCF), chosen by its count of moving joints."""
    if joint_count not in BARE_TASKS:
        raise DescriptionError(source, "<robot>" if kind == "URDF" else "<mujoco>",
                               f"{joint_count} moving joints: a bare "
                               f"{kind} needs 3 (task spatial_position) or 6 (spatial_rpy); "
                               "wrap it in a TOML description to choose the task, or "
                               "to lock joints (robot.lock)")
    return BARE_TASKS[joint_count]


def _urdf_robot_name(reader: _Reader, name: str, notices: list,
                     what: str = "the URDF's <robot name>") -> str:
    """The URDF's ``<robot name>``, made an identifier (with a notice) when it is none."""
    if is_name(name) and name not in RESERVED_NAMES and len(name) <= MAX_ROBOT_NAME:
        return name
    made = identifier(name)
    notices.append(f"robot name: {what} {name!r} is not a lower-case, "
                   f"unreserved identifier; using {made!r} (set robot.name to choose)")
    return made


def _check_actuators(reader: _Reader, joints: tuple) -> None:
    """Every joint's amplifier and motor constant within MAX_VOLTAGE and
    MAX_TORQUE_PER_VOLT (from a TOML description, a URDF's effort or a wrapper)."""
    for k, joint in enumerate(joints):
        for key, limit in (("voltage_limit", MAX_VOLTAGE),
                           ("torque_per_volt", MAX_TORQUE_PER_VOLT)):
            value = getattr(joint, key)
            if not value <= limit:
                raise reader.fail(f"joints[{k}].{key}", f"must be at most {limit:g} (the float "
                                  f"firmware holds it and k·V in single precision), got "
                                  f"{value!r}")


def _check_mass_matrix(reader: _Reader, joints: tuple, urdf: bool = False) -> None:
    """H(q) > 0 (Property 1) at a few configurations, naming the joint that breaks it,
    and the lines that fix it (a rotor inertia; for a URDF, a lock too)."""
    problem = mass_matrix_problem(joints)
    if problem is not None:
        k, q = problem
        at = ", ".join(f"{v:.4g}" for v in q)
        joint = joints[k]
        held = 0.0 if joint.lower <= 0.0 <= joint.upper else 0.5 * (joint.lower + joint.upper)
        lock = (f", or lock it (robot.lock = {{ {joint.name} = {held!r} }})" if urdf
                else ", or remove it")
        raise reader.fail(f"joints[{k}]", f"H(q) is not positive definite at q = [{at}]: "
                          f"joint {joint.name!r} moves no mass or inertia that the "
                          "joints before it do not already move (give the links it carries "
                          f"mass or rotor inertia: [[joints]] name = \"{joint.name}\"; "
                          f"rotor_inertia = r (kg m^2){lock})")


#: task of a bare URDF (no TOML wrapper), by its number of moving joints
BARE_TASKS = {3: "spatial_position", 6: "spatial_rpy"}
#: no arm has more joints (the validator factors H(q), n x n, at a few configurations)
MAX_JOINTS = 32
#: no description or URDF file is longer (bounds reads of /dev/zero and the like)
MAX_FILE_BYTES = 16 * 1024 * 1024


def read_bounded(path: Path) -> bytes:
    """The bytes of ``path``; a file that cannot be read, is no regular file (a device,
    a FIFO: reading it may never end) or is longer than MAX_FILE_BYTES is a
    DescriptionError."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise DescriptionError(str(path), "<file>", "is not a regular file (a device, FIFO "
                                   "or folder: reading it may never end)")
        with open(path, "rb") as stream:
            raw = stream.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise DescriptionError(str(path), "<file>", f"cannot be read ({exc.strerror})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise DescriptionError(str(path), "<file>", f"is longer than {MAX_FILE_BYTES} bytes "
                               "(the limit for a description or URDF file)")
    return raw


def _bare_urdf(path: Path, raw: bytes) -> RobotDescription:
    """A bare URDF: task by joint count, gravity 9.81 m/s² along −z, no actuator data."""
    title = f"imported from {path.name}"
    if not set(title) <= TEXT_CHARACTERS:
        title = "imported from a bare URDF file"
    robot = {"title": title, "chain": "urdf",
             "urdf": path.name, "gravity": 9.81, "gravity_direction": [0, 0, -1],
             "sources": {"task": "default for a bare URDF"}}
    return parse_description({"robot": robot}, str(path), hashlib.sha256(raw).hexdigest(),
                             urdf_raw=raw, bare=True)


def _bare_mjcf(path: Path, raw: bytes) -> RobotDescription:
    """A bare MJCF: task by joint count, gravity from its ``<option gravity>``, the
    defaults for what MJCF lacks."""
    title = f"imported from {path.name}"
    if not set(title) <= TEXT_CHARACTERS:
        title = "imported from a bare MJCF file"
    robot = {"title": title, "chain": "mjcf", "mjcf": path.name,
             "sources": {"task": "default for a bare MJCF"}}
    return parse_description({"robot": robot}, str(path), hashlib.sha256(raw).hexdigest(),
                             mjcf_raw=raw, bare=True)


def load_description(path: str | Path) -> RobotDescription:
    """Read and validate a TOML robot description file, or a bare URDF file.

    A bare ``.urdf`` gets defaults (task from the number of joints, gravity 9.81 m/s²
    along −z); a TOML wrapper with ``chain = "urdf"`` sets them explicitly and adds
    actuator data and provenance.
    """
    path = Path(path)
    source = str(path)
    raw = read_bounded(path)
    bad = sorted(set(path.name) - TEXT_CHARACTERS)
    if bad:  # the file name is quoted in MODEL.md and manifest.json
        raise DescriptionError(source, "<file name>", f"{TEXT_RULE}; got {''.join(bad)!r}")
    if path.suffix.lower() == ".urdf":
        return _bare_urdf(path, raw)
    if path.suffix.lower() in MJCF_SUFFIXES:
        return _bare_mjcf(path, raw)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DescriptionError(source, "<file>", "must be UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(source, "<file>", f"is not valid TOML ({exc})") from None
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        raise DescriptionError(source, "<file>", "nests arrays or tables too deeply to be "
                               "a description") from None
    digest = hashlib.sha256(raw)
    robot = data.get("robot")
    urdf_raw = None
    if isinstance(robot, dict) and robot.get("chain") == "urdf" and isinstance(
            robot.get("urdf"), str):
        # The hash covers both files: editing the URDF changes the description.
        urdf = path.parent / robot["urdf"]
        if urdf.exists():
            urdf_raw = read_bounded(urdf)
            digest.update(b"\0" + urdf_raw)
    mjcf_raw = None
    if isinstance(robot, dict) and robot.get("chain") == "mjcf" and isinstance(
            robot.get("mjcf"), str):
        mjcf = path.parent / robot["mjcf"]  # hashed with the TOML, as a URDF is
        if mjcf.exists():
            mjcf_raw = read_bounded(mjcf)
            digest.update(b"\0" + mjcf_raw)
    return parse_description(data, source, digest.hexdigest(), urdf_raw=urdf_raw,
                             mjcf_raw=mjcf_raw)


def shipped_descriptions() -> dict[str, Path]:
    """The descriptions shipped with the package, by robot name (file stem)."""
    folder = Path(__file__).parent / "robots"
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}
