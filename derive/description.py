"""Robot descriptions: a TOML (or URDF) file in, a validated, frozen description out.

The description is the only input of the pipeline (DESIGN.md). It holds the chain, the
rigid-body parameters the plant and the tests need, the actuator and sensor data of the
simulated arm, and the provenance of every number. Loading validates all of it and
raises :class:`DescriptionError` naming the file, the field and the rule broken.

Four ways to write the chain (``[robot] chain``), one description out:

- ``planar``: revolute joints about parallel z axes, links along x (Arteaga's arm);
- ``dh`` / ``mdh``: a standard (distal) or modified (Craig, proximal) Denavit–Hartenberg
  table, :mod:`derive.dh`;
- ``urdf``: a URDF file named by the TOML (or given directly), :mod:`derive.urdf`.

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
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .task import parse_task
from .transforms import Transform

CHAIN_KINDS = ("planar", "dh", "mdh", "urdf")
JOINT_TYPES = ("revolute", "continuous", "prismatic")
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}

Vector3 = tuple[float, float, float]
Matrix3 = tuple[Vector3, Vector3, Vector3]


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


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (immutable, SI units).

    ``tool_xyz``/``tool_rpy``: the tool frame (whose origin and orientation x(q)
    describes) in the last joint frame.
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
    tool_link: str = ""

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
_URDF_ROBOT_KEYS = {**_ROBOT_KEYS, "urdf": "required", "tool_link": "optional"}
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
    "sources": "optional",
}
_NAME_RULE = "must be a lower-case identifier (letters, digits, '_'; starting with a letter)"


class _Reader:
    """Reads typed fields out of parsed TOML, raising DescriptionError by field path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, rule: str) -> DescriptionError:
        return DescriptionError(self.source, field, rule)

    def keys(self, table: Any, spec: dict[str, str], where: str) -> None:
        if not isinstance(table, dict):
            raise self.fail(where, "must be a table")
        for key in sorted(table):
            if key not in spec:
                allowed = ", ".join(sorted(spec))
                raise self.fail(f"{where}.{key}", f"unknown key (allowed: {allowed})")
        for key, need in spec.items():
            if need == "required" and key not in table:
                raise self.fail(f"{where}.{key}", "missing required key")

    def number(self, value: Any, field: str, *, positive: bool = False,
               nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f"must be a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(field, "must be finite (no nan or inf)")
        if positive and not value > 0.0:
            raise self.fail(field, f"must be > 0, got {value!r}")
        if nonnegative and value < 0.0:
            raise self.fail(field, f"must be >= 0, got {value!r}")
        return value

    def vector(self, value: Any, field: str, length: int) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(field, f"must be a list of {length} numbers")
        if len(value) != length:
            raise self.fail(field, f"must have {length} entries, got {len(value)}")
        return tuple(self.number(v, f"{field}[{i}]") for i, v in enumerate(value))

    def text(self, value: Any, field: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(field, "must be a non-empty string")
        return value

    def name(self, value: Any, field: str) -> str:
        value = self.text(value, field)
        ok = value.isascii() and value[0].isalpha() and value.replace("_", "").isalnum()
        if not ok or value != value.lower():
            raise self.fail(field, _NAME_RULE + f", got {value!r}")
        return value

    def choice(self, value: Any, field: str, options: tuple[str, ...]) -> str:
        if value not in options:
            raise self.fail(field, f"must be one of {', '.join(options)}; got {value!r}")
        return value

    def counts(self, value: Any, field: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise self.fail(field, "must be a positive integer (counts/rev)")
        return value

    def sources(self, value: Any, field: str, allowed: dict[str, str]) -> tuple:
        if not isinstance(value, dict):
            raise self.fail(field, "must be a table of field = provenance text")
        out = []
        for key in sorted(value):
            if key not in allowed or key == "sources":
                raise self.fail(f"{field}.{key}", "names no field of this table")
            out.append((key, self.text(value[key], f"{field}.{key}")))
        return tuple(out)


def check_inertia(inertia: Matrix3, fail, field: str) -> None:
    """An inertia tensor about the COM: symmetric and positive definite."""
    for r in range(3):
        for k in range(3):
            if not math.isfinite(inertia[r][k]):
                raise fail(field, "must be finite (no nan or inf)")
            if abs(inertia[r][k] - inertia[k][r]) > 1e-12 * (1.0 + abs(inertia[r][k])):
                raise fail(field, "must be symmetric")
    # Sylvester's criterion: the leading principal minors are positive.
    a = inertia
    m1 = a[0][0]
    m2 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    m3 = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
          - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
          + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    if not (m1 > 0.0 and m2 > 0.0 and m3 > 0.0):
        raise fail(field, f"inertia tensor about the COM must be positive definite, got {a}")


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
        encoder_counts=reader.counts(raw["encoder_counts"], f"{where}.encoder_counts"),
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
    from .dh import DhRow, dh_chain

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


def parse_description(data: dict, source: str, sha256: str = "") -> RobotDescription:
    """Validate parsed TOML ``data``; ``source`` names the file in error messages."""
    reader = _Reader(source)
    reader.keys(data, {"robot": "required", "joints": "optional"}, "<top level>")
    robot = data["robot"]
    if not isinstance(robot, dict):
        raise reader.fail("robot", "must be a table")
    if "chain" not in robot:
        raise reader.fail("robot.chain", "missing required key")
    chain = reader.choice(robot["chain"], "robot.chain", CHAIN_KINDS)
    spec = {"planar": _ROBOT_KEYS, "dh": _DH_ROBOT_KEYS, "mdh": _DH_ROBOT_KEYS,
            "urdf": _URDF_ROBOT_KEYS}[chain]
    reader.keys(robot, spec, "robot")
    angle = _angle_factor(reader, robot)
    direction = _gravity_direction(reader, robot["gravity_direction"])
    if chain == "planar" and direction[2] != 0:
        raise reader.fail("robot.gravity_direction",
                          "a planar chain moves in the base x-y plane: gravity must lie in it")
    joints_raw = data.get("joints", [])
    if chain != "urdf" and (not isinstance(joints_raw, list) or not joints_raw):
        raise reader.fail("joints", "must be a non-empty array of tables ([[joints]])")
    urdf_path, tool_link = "", ""
    if chain == "planar":
        joints, tool = _planar_chain(reader, joints_raw, angle)
    elif chain in ("dh", "mdh"):
        joints, tool = _dh_chain(reader, robot, joints_raw, angle, chain == "mdh")
    else:
        from .urdf import urdf_chain

        path = Path(source).parent / reader.text(robot["urdf"], "robot.urdf")
        urdf_path = str(path)
        if not isinstance(joints_raw, list):
            raise reader.fail("joints", "must be an array of tables ([[joints]])")
        overrides = {}
        for i, raw in enumerate(joints_raw):
            reader.keys(raw, _URDF_JOINT_KEYS, f"joints[{i}]")
            overrides[reader.text(raw["name"], f"joints[{i}].name")] = (i, raw)
        joints, tool, tool_link = urdf_chain(path, robot.get("tool_link"), overrides, reader)
    _check_names(reader, joints)
    task = _check_task(reader, robot["task"], joints, chain)
    return RobotDescription(
        name=reader.name(robot["name"], "robot.name"),
        title=reader.text(robot["title"], "robot.title"),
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
        urdf_path=urdf_path,
        tool_link=tool_link,
    )


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise DescriptionError(str(path), "<file>", f"cannot be read ({exc.strerror})") from None


def load_description(path: str | Path) -> RobotDescription:
    """Read and validate a TOML robot description file, or a bare URDF file.

    A bare ``.urdf`` gets the defaults of :func:`derive.urdf.bare_urdf_description`
    (task from the number of joints, gravity 9.81 m/s² along −z); a TOML wrapper with
    ``chain = "urdf"`` sets them explicitly and adds actuator data and provenance.
    """
    path = Path(path)
    source = str(path)
    raw = _read(path)
    if path.suffix.lower() == ".urdf":
        from .urdf import bare_urdf_description

        return bare_urdf_description(path, raw)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DescriptionError(source, "<file>", "must be UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(source, "<file>", f"is not valid TOML ({exc})") from None
    digest = hashlib.sha256(raw)
    robot = data.get("robot")
    if isinstance(robot, dict) and robot.get("chain") == "urdf" and isinstance(
            robot.get("urdf"), str):
        # The hash covers both files: editing the URDF changes the description.
        urdf = path.parent / robot["urdf"]
        if urdf.is_file():
            digest.update(b"\0" + _read(urdf))
    return parse_description(data, source, digest.hexdigest())


def shipped_descriptions() -> dict[str, Path]:
    """The descriptions shipped with the package, by robot name (file stem)."""
    folder = Path(__file__).parent / "robots"
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}
