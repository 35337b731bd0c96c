"""Robot descriptions: a TOML file in, a validated, frozen description out.

The description is the only input of the pipeline (DESIGN.md). It holds the chain, the
rigid-body parameters the plant and the tests need, the actuator and sensor data of the
simulated arm, and the provenance of every number. Loading validates all of it and
raises :class:`DescriptionError` naming the file, the field and the rule broken.

Units are SI throughout, except that angle fields may be written in degrees when the
``[robot]`` table says ``angle_unit = "deg"``; :func:`_angle_factor` is the one place
where that conversion happens.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

CHAIN_KINDS = ("planar",)
TASK_KINDS = ("planar", "planar_position")
_TASK_DOF = {"planar": 3, "planar_position": 2}
ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}


class DescriptionError(ValueError):
    """A robot description broke a rule; the message names file, field and rule."""

    def __init__(self, source: str, field: str, rule: str):
        self.source = source
        self.field = field
        self.rule = rule
        super().__init__(f"{source}: {field}: {rule}")


@dataclass(frozen=True)
class Joint:
    """One revolute joint and the link it moves (planar chain: link along its x axis).

    Frames: link frame i sits on joint axis i, x along the link towards joint i+1,
    z along the joint axis. ``com`` and ``inertia`` are in that frame; ``inertia`` is
    the 3x3 inertia tensor about the centre of mass.
    """

    name: str
    length: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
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


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (immutable, SI units)."""

    name: str
    title: str
    chain: str
    task: str
    gravity: float
    gravity_direction: tuple[int, int, int]
    joints: tuple[Joint, ...]
    sources: tuple[tuple[str, str], ...]
    path: str
    sha256: str

    @property
    def dof(self) -> int:
        return len(self.joints)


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
_JOINT_KEYS = {
    "name": "required",
    "length": "required",
    "mass": "required",
    "com": "required",
    "inertia_zz": "required",
    "rotor_inertia": "required",
    "viscous_friction": "required",
    "coulomb_friction": "required",
    "limits": "required",
    "velocity_limit": "required",
    "torque_per_volt": "required",
    "voltage_limit": "required",
    "encoder_counts": "required",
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

    def sources(self, value: Any, field: str, allowed: dict[str, str]) -> tuple:
        if not isinstance(value, dict):
            raise self.fail(field, "must be a table of field = provenance text")
        out = []
        for key in sorted(value):
            if key not in allowed or key == "sources":
                raise self.fail(f"{field}.{key}", "names no field of this table")
            out.append((key, self.text(value[key], f"{field}.{key}")))
        return tuple(out)


def _angle_factor(reader: _Reader, robot: dict) -> float:
    """The single place where configured angle units become radians."""
    unit = robot.get("angle_unit", "rad")
    return ANGLE_UNITS[reader.choice(unit, "robot.angle_unit", tuple(ANGLE_UNITS))]


def _joint(reader: _Reader, raw: Any, index: int, angle: float) -> Joint:
    where = f"joints[{index}]"
    reader.keys(raw, _JOINT_KEYS, where)
    com = reader.vector(raw["com"], f"{where}.com", 2)
    izz = reader.number(raw["inertia_zz"], f"{where}.inertia_zz", positive=True)
    limits = reader.vector(raw["limits"], f"{where}.limits", 2)
    lower, upper = limits[0] * angle, limits[1] * angle
    if not lower < upper:
        raise reader.fail(f"{where}.limits", f"lower limit must be below upper, got {limits}")
    counts = raw["encoder_counts"]
    if isinstance(counts, bool) or not isinstance(counts, int) or counts <= 0:
        raise reader.fail(f"{where}.encoder_counts", "must be a positive integer (counts/rev)")
    return Joint(
        name=reader.name(raw["name"], f"{where}.name"),
        length=reader.number(raw["length"], f"{where}.length", positive=True),
        mass=reader.number(raw["mass"], f"{where}.mass", positive=True),
        com=(com[0], com[1], 0.0),
        inertia=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, izz)),
        rotor_inertia=reader.number(raw["rotor_inertia"], f"{where}.rotor_inertia",
                                    nonnegative=True),
        viscous_friction=reader.number(raw["viscous_friction"], f"{where}.viscous_friction",
                                       nonnegative=True),
        coulomb_friction=reader.number(raw["coulomb_friction"], f"{where}.coulomb_friction",
                                       nonnegative=True),
        lower=lower,
        upper=upper,
        velocity_limit=reader.number(raw["velocity_limit"], f"{where}.velocity_limit",
                                     positive=True) * angle,
        torque_per_volt=reader.number(raw["torque_per_volt"], f"{where}.torque_per_volt",
                                      positive=True),
        voltage_limit=reader.number(raw["voltage_limit"], f"{where}.voltage_limit",
                                    positive=True),
        encoder_counts=counts,
        sources=reader.sources(raw.get("sources", {}), f"{where}.sources", _JOINT_KEYS),
    )


def parse_description(data: dict, source: str, sha256: str = "") -> RobotDescription:
    """Validate parsed TOML ``data``; ``source`` names the file in error messages."""
    reader = _Reader(source)
    reader.keys(data, {"robot": "required", "joints": "required"}, "<top level>")
    robot = data["robot"]
    reader.keys(robot, _ROBOT_KEYS, "robot")
    angle = _angle_factor(reader, robot)
    direction = robot["gravity_direction"]
    if (not isinstance(direction, list) or len(direction) != 3
            or any(isinstance(v, bool) or v not in (-1, 0, 1) for v in direction)
            or sum(abs(v) for v in direction) != 1):
        raise reader.fail("robot.gravity_direction",
                          "must be a unit axis of the base frame, e.g. [0, -1, 0]")
    chain = reader.choice(robot["chain"], "robot.chain", CHAIN_KINDS)
    if chain == "planar" and direction[2] != 0:
        raise reader.fail("robot.gravity_direction",
                          "a planar chain moves in the base x-y plane: gravity must lie in it")
    joints_raw = data["joints"]
    if not isinstance(joints_raw, list) or not joints_raw:
        raise reader.fail("joints", "must be a non-empty array of tables ([[joints]])")
    joints = tuple(_joint(reader, raw, i, angle) for i, raw in enumerate(joints_raw))
    names = [j.name for j in joints]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise reader.fail(f"joints[{i}].name", f"duplicate joint name {name!r}")
    task = reader.choice(robot["task"], "robot.task", TASK_KINDS)
    if len(joints) != _TASK_DOF[task]:
        raise reader.fail("joints", f"task {task!r} has {_TASK_DOF[task]} coordinates: the "
                          f"square analytical Jacobian needs {_TASK_DOF[task]} joints, "
                          f"got {len(joints)}")
    return RobotDescription(
        name=reader.name(robot["name"], "robot.name"),
        title=reader.text(robot["title"], "robot.title"),
        chain=chain,
        task=task,
        gravity=reader.number(robot["gravity"], "robot.gravity", nonnegative=True),
        gravity_direction=tuple(int(v) for v in direction),
        joints=joints,
        sources=reader.sources(robot.get("sources", {}), "robot.sources", _ROBOT_KEYS),
        path=source,
        sha256=sha256,
    )


def load_description(path: str | Path) -> RobotDescription:
    """Read and validate a TOML robot description file."""
    path = Path(path)
    source = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DescriptionError(source, "<file>", f"cannot be read ({exc.strerror})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DescriptionError(source, "<file>", "must be UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(source, "<file>", f"is not valid TOML ({exc})") from None
    return parse_description(data, source, hashlib.sha256(raw).hexdigest())


def shipped_descriptions() -> dict[str, Path]:
    """The descriptions shipped with the package, by robot name (file stem)."""
    folder = Path(__file__).parent / "robots"
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}
