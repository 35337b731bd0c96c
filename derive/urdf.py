"""URDF import: a serial chain out of a URDF file (``xml.etree``, standard library only).

What is read: ``revolute``, ``continuous`` and ``prismatic`` joints with their
``<origin xyz rpy>``, ``<axis>``, ``<limit lower upper effort velocity>`` and
``<dynamics damping friction>`` (viscous and Coulomb friction), and every link's
``<inertial>`` (origin, mass, inertia). ``fixed`` joints are folded: the links they
attach become part of their parent's rigid body (masses, COMs and inertias combined) and
their origins are composed into the next joint's origin or into the tool frame.

The base frame is the root link's frame (as `pinocchio.buildModelFromUrdf` takes it);
the tool frame is ``tool_link`` if given, else the end of the chain: the last moving
link, followed along fixed joints while there is exactly one (e.g. a ``tool0`` link).

Rejected, with a :class:`~derive.description.DescriptionError` naming the element: an
unknown or unsupported joint type (``floating``, ``planar``, mimic joints), a link with
two parents or a cycle (a loop), a branching chain, a moving link without ``<inertial>``
or with a non-positive mass, an inertia tensor that is not positive definite, and
missing or malformed limits. Links attached by fixed joints may have no ``<inertial>``
(common for ``tool0``-style frames): they add nothing.

Not in URDF, from the TOML wrapper's ``[[joints]]`` (or the defaults below): reflected
rotor inertia, torque per volt, amplifier voltage limit and encoder counts.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from .description_types import DescriptionError, Joint
from .fields import check_inertia
from .transforms import Transform, combine_bodies

DEFAULT_VOLTAGE_LIMIT = 10.0
DEFAULT_ENCODER_COUNTS = 4096
MOVING = ("revolute", "continuous", "prismatic")
#: fields a TOML wrapper may give provenance for, per joint
SOURCE_FIELDS = {k: "optional" for k in (
    "name", "rotor_inertia", "torque_per_volt", "voltage_limit", "encoder_counts", "mass",
    "com", "inertia", "viscous_friction", "coulomb_friction", "limits", "velocity_limit")}
SUPPORTED = MOVING + ("fixed",)


class _Urdf:
    """Element lookups that fail with a DescriptionError naming the element."""

    def __init__(self, path: Path):
        self.source = str(path)

    def fail(self, element: str, rule: str) -> DescriptionError:
        return DescriptionError(self.source, element, rule)

    def numbers(self, text: str | None, count: int, element: str, default=None) -> tuple:
        if text is None:
            if default is None:
                raise self.fail(element, "missing")
            return default
        try:
            values = tuple(float(v) for v in text.split())
        except ValueError:
            raise self.fail(element, f"must be {count} numbers, got {text!r}") from None
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise self.fail(element, f"must be {count} finite numbers, got {text!r}")
        return values

    def origin(self, parent: ET.Element, where: str) -> tuple[tuple, tuple]:
        node = parent.find("origin")
        if node is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        xyz = self.numbers(node.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
        rpy = self.numbers(node.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
        return xyz, rpy


def _body(urdf: _Urdf, link: ET.Element, name: str, required: bool):
    """(mass, COM, inertia about the COM) of a link in its own frame, or None."""
    where = f"link {name!r}"
    inertial = link.find("inertial")
    if inertial is None:
        if required:
            raise urdf.fail(f"{where} <inertial>", "missing: a link moved by a joint needs "
                            "mass and inertia")
        return None
    mass_node = inertial.find("mass")
    if mass_node is None:
        raise urdf.fail(f"{where} <inertial><mass>", "missing")
    (mass,) = urdf.numbers(mass_node.get("value"), 1, f"{where} <mass value>")
    if mass < 0.0 or (required and not mass > 0.0):
        raise urdf.fail(f"{where} <mass value>", f"must be > 0, got {mass!r}")
    node = inertial.find("inertia")
    if node is None:
        raise urdf.fail(f"{where} <inertial><inertia>", "missing")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    values = {}
    for key in keys:
        (values[key],) = urdf.numbers(node.get(key), 1, f"{where} <inertia {key}>")
    tensor = ((values["ixx"], values["ixy"], values["ixz"]),
              (values["ixy"], values["iyy"], values["iyz"]),
              (values["ixz"], values["iyz"], values["izz"]))
    if mass == 0.0:
        return None
    check_inertia(tensor, urdf.fail, f"{where} <inertia>")
    xyz, rpy = urdf.origin(inertial, f"{where} <inertial>")
    frame = Transform.from_xyz_rpy(xyz, rpy)
    return mass, tuple(xyz), frame.rotate_inertia(tensor)


def _joint_element(urdf: _Urdf, node: ET.Element, links: dict) -> dict:
    name = node.get("name")
    if not name:
        raise urdf.fail("<joint>", "has no name attribute")
    where = f"joint {name!r}"
    kind = node.get("type")
    if kind not in SUPPORTED:
        raise urdf.fail(where, f"unknown or unsupported joint type {kind!r} "
                        f"(supported: {', '.join(SUPPORTED)})")
    if node.find("mimic") is not None:
        raise urdf.fail(f"{where} <mimic>", "mimic joints are not supported (a serial chain "
                        "has one coordinate per joint)")
    ends = {}
    for tag in ("parent", "child"):
        element = node.find(tag)
        link = element.get("link") if element is not None else None
        if link is None:
            raise urdf.fail(f"{where} <{tag}>", "missing (needs a link attribute)")
        if link not in links:
            raise urdf.fail(f"{where} <{tag} link>", f"names no link of the file: {link!r}")
        ends[tag] = link
    xyz, rpy = urdf.origin(node, where)
    return {"name": name, "type": kind, "parent": ends["parent"], "child": ends["child"],
            "origin": Transform.from_xyz_rpy(xyz, rpy), "xyz": xyz, "rpy": rpy,
            "node": node}


def _parse(path: Path, raw: bytes | None = None):
    urdf = _Urdf(path)
    try:
        root = ET.fromstring(raw if raw is not None else path.read_bytes())
    except ET.ParseError as exc:
        raise urdf.fail("<file>", f"is not valid XML ({exc})") from None
    except OSError as exc:
        raise urdf.fail("<file>", f"cannot be read ({exc.strerror})") from None
    if root.tag != "robot":
        raise urdf.fail("<file>", f"the root element must be <robot>, got <{root.tag}>")
    links = {}
    for node in root.findall("link"):
        name = node.get("name")
        if not name:
            raise urdf.fail("<link>", "has no name attribute")
        if name in links:
            raise urdf.fail(f"link {name!r}", "defined twice")
        links[name] = node
    if not links:
        raise urdf.fail("<robot>", "has no <link>")
    joints = [_joint_element(urdf, node, links) for node in root.findall("joint")]
    return urdf, root, links, joints


def _tree(urdf: _Urdf, links: dict, joints: list) -> tuple[str, dict, dict]:
    """Root link, parent joint of each link, child joints of each link (loops rejected)."""
    parent_of: dict[str, dict] = {}
    children: dict[str, list] = {name: [] for name in links}
    names = set()
    for joint in joints:
        if joint["name"] in names:
            raise urdf.fail(f"joint {joint['name']!r}", "defined twice")
        names.add(joint["name"])
        child = joint["child"]
        if child in parent_of:
            raise urdf.fail(f"joint {joint['name']!r}",
                            f"link {child!r} already has parent joint "
                            f"{parent_of[child]['name']!r}: a kinematic loop (URDF is a tree)")
        parent_of[child] = joint
        children[joint["parent"]].append(joint)
    for joint in joints:  # a cycle: walking up from a joint's parent comes back to it
        seen, link = set(), joint["parent"]
        while link in parent_of:
            if link in seen or link == joint["child"]:
                raise urdf.fail(f"joint {joint['name']!r}", "closes a loop in the link graph")
            seen.add(link)
            link = parent_of[link]["parent"]
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise urdf.fail("<robot>", f"must have exactly one root link, got {sorted(roots)}")
    return roots[0], parent_of, children


def _moving_below(link: str, children: dict) -> bool:
    return any(j["type"] in MOVING or _moving_below(j["child"], children)
               for j in children[link])


def _rigid_group(urdf: _Urdf, link: str, children: dict, links: dict, frame: Transform,
                 required: bool, out: list) -> None:
    """Bodies of ``link`` and every link fixed to it, in the frame of the group's head."""
    body = _body(urdf, links[link], link, required)
    if body is not None:
        mass, com, inertia = body
        out.append((mass, frame.point(com), frame.rotate_inertia(inertia)))
    for joint in children[link]:
        if joint["type"] == "fixed":
            _rigid_group(urdf, joint["child"], children, links, frame @ joint["origin"],
                         False, out)


def urdf_chain(path: Path, tool_link: str | None, overrides: dict, reader=None,
               raw: bytes | None = None):
    """Joints, (tool_xyz, tool_rpy) and the tool link's name from the URDF at ``path``.

    ``overrides``: joint name → (index, table) of the TOML wrapper's ``[[joints]]``.
    """
    urdf, _, links, joints = _parse(path, raw)
    root, _, children = _tree(urdf, links, joints)
    chain = []  # (joint, fixed transform from the previous moving link to its origin)
    link, offset = root, Transform()
    while True:
        branches = [j for j in children[link]
                    if j["type"] in MOVING or _moving_below(j["child"], children)]
        if len(branches) > 1:
            raise urdf.fail(f"link {link!r}", "branches into "
                            f"{sorted(j['name'] for j in branches)}: not a serial chain")
        if not branches:
            break
        joint = branches[0]
        if joint["type"] == "fixed":
            offset = offset @ joint["origin"]
        else:
            chain.append((joint, offset))
            offset = Transform()
        link = joint["child"]
    if not chain:
        raise urdf.fail("<robot>", "has no revolute, continuous or prismatic joint")
    # the tool frame: follow a single fixed path from the last moving link, or tool_link
    tool, tool_frame = link, offset
    if tool_link is None:
        while len(children[tool]) == 1 and children[tool][0]["type"] == "fixed":
            tool_frame = tool_frame @ children[tool][0]["origin"]
            tool = children[tool][0]["child"]
    else:
        tool, tool_frame = _find_tool(urdf, reader, tool_link, link, offset, children)

    movable = {j["name"] for j, _ in chain}
    for name, (index, _) in overrides.items():
        if name not in movable:
            raise reader.fail(f"joints[{index}].name", f"names no moving joint of "
                              f"{path.name}: {name!r} (moving: {', '.join(sorted(movable))})")
    out = []
    for joint, fixed in chain:
        bodies: list = []
        _rigid_group(urdf, joint["child"], children, links, Transform(), True, bodies)
        mass, com, inertia = combine_bodies(bodies)
        if fixed == Transform():
            xyz, rpy = tuple(joint["xyz"]), tuple(joint["rpy"])
        else:
            xyz, rpy = (fixed @ joint["origin"]).xyz_rpy()
        out.append(Joint(name=joint["name"], type=joint["type"], origin_xyz=xyz,
                         origin_rpy=rpy, axis=_axis(urdf, joint), mass=mass, com=com,
                         inertia=inertia,
                         **_limits(urdf, joint, overrides.get(joint["name"]), reader)))
    return tuple(out), tool_frame.xyz_rpy(), tool


def _find_tool(urdf, reader, tool_link, last, offset, children):
    """The frame of ``tool_link``, which must be fixed to the last moving link."""
    stack = [(last, offset)]
    while stack:
        link, frame = stack.pop()
        if link == tool_link:
            return link, frame
        stack.extend((j["child"], frame @ j["origin"]) for j in children[link]
                     if j["type"] == "fixed")
    rule = f"names no link fixed to the last moving link {last!r}: {tool_link!r}"
    raise (reader.fail("robot.tool_link", rule) if reader is not None
           else urdf.fail("tool_link", rule))


def _axis(urdf: _Urdf, joint: dict) -> tuple[float, float, float]:
    where = f"joint {joint['name']!r} <axis xyz>"
    node = joint["node"].find("axis")
    axis = urdf.numbers(node.get("xyz") if node is not None else None, 3, where,
                        (1.0, 0.0, 0.0))
    norm = math.sqrt(sum(v * v for v in axis))
    if not norm > 0.0:
        raise urdf.fail(where, "must not be the zero vector")
    if abs(norm - 1.0) <= 1e-12:
        return tuple(float(v) for v in axis)
    return tuple(v / norm for v in axis)


def _limits(urdf: _Urdf, joint: dict, override, reader) -> dict:
    where = f"joint {joint['name']!r}"
    node = joint["node"].find("limit")
    if node is None:
        raise urdf.fail(f"{where} <limit>", "missing (effort and velocity are needed)")

    def value(key: str, positive: bool = False) -> float:
        (v,) = urdf.numbers(node.get(key), 1, f"{where} <limit {key}>")
        if positive and not v > 0.0:
            raise urdf.fail(f"{where} <limit {key}>", f"must be > 0, got {v!r}")
        return v

    effort, velocity = value("effort", True), value("velocity", True)
    if joint["type"] == "continuous":
        lower, upper = -math.inf, math.inf
    else:
        lower, upper = value("lower"), value("upper")
        if not lower < upper:
            raise urdf.fail(f"{where} <limit>", f"lower must be below upper, got "
                            f"{lower!r}, {upper!r}")
    damping, friction = 0.0, 0.0
    dyn = joint["node"].find("dynamics")
    if dyn is not None:
        for key in ("damping", "friction"):
            if dyn.get(key) is not None:
                (v,) = urdf.numbers(dyn.get(key), 1, f"{where} <dynamics {key}>")
                if v < 0.0:
                    raise urdf.fail(f"{where} <dynamics {key}>", f"must be >= 0, got {v!r}")
                damping, friction = (v, friction) if key == "damping" else (damping, v)
    extra = {"rotor_inertia": 0.0, "voltage_limit": DEFAULT_VOLTAGE_LIMIT,
             "encoder_counts": DEFAULT_ENCODER_COUNTS}
    sources = [("rotor_inertia", "default 0 (URDF has no rotor inertia)"),
               ("torque_per_volt", f"default: URDF effort over +-{DEFAULT_VOLTAGE_LIMIT:g} V")]
    torque_per_volt = None
    if override is not None:
        index, table = override
        at = f"joints[{index}]"
        if "rotor_inertia" in table:
            extra["rotor_inertia"] = reader.number(table["rotor_inertia"],
                                                   f"{at}.rotor_inertia", nonnegative=True)
        if "voltage_limit" in table:
            extra["voltage_limit"] = reader.number(table["voltage_limit"],
                                                   f"{at}.voltage_limit", positive=True)
        if "encoder_counts" in table:
            extra["encoder_counts"] = reader.counts(table["encoder_counts"],
                                                    f"{at}.encoder_counts")
        if "torque_per_volt" in table:
            torque_per_volt = reader.number(table["torque_per_volt"], f"{at}.torque_per_volt",
                                            positive=True)
        given = reader.sources(table.get("sources", {}), f"{at}.sources", SOURCE_FIELDS)
        sources = [s for s in sources if s[0] not in dict(given) and s[0] not in table]
        sources += list(given)
    if torque_per_volt is None:
        torque_per_volt = effort / extra["voltage_limit"]
    return dict(rotor_inertia=extra["rotor_inertia"], viscous_friction=damping,
                coulomb_friction=friction, lower=lower, upper=upper, velocity_limit=velocity,
                torque_per_volt=torque_per_volt, voltage_limit=extra["voltage_limit"],
                encoder_counts=extra["encoder_counts"], sources=tuple(sorted(sources)))


def robot_name(path: Path, raw: bytes) -> str:
    """The ``<robot name>`` attribute of the URDF (empty when missing)."""
    _, root, _, _ = _parse(path, raw)
    return root.get("name") or ""
