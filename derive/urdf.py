"""URDF import: the arm of a published URDF file (``xml.etree``, standard library only).

The arm is the path of joints from the root link (the base frame, as
`pinocchio.buildModelFromUrdf` takes it) to the tool link; its ``revolute``,
``continuous`` and ``prismatic`` joints are the joints of the description. Everything
else is folded into the arm's rigid bodies:

- ``fixed`` joints, and joints locked by the TOML's ``lock = {joint = value}``, compose
  their (locked) transform into the next arm joint's origin or into the tool frame;
- moving joints off the path (fingers, jaws, sensors) are locked: at ``value`` of the
  joint they mimic (``q = multiplier·value + offset``), else at 0, or at the middle of
  their limits when 0 is outside them; each lock is reported in ``notices``;
- the mass of every link a rigid group holds is lumped into the arm link that carries it
  (masses, COMs and inertias combined, :func:`derive.transforms.combine_bodies`).

The tool link is ``tool_link`` when given. Otherwise the chain is followed from the root
while exactly one child subtree holds free joints; the arm ends at the last free joint
before the chain ends or branches into subtrees of at most one joint each (a gripper's
fingers: a mimic joint does not count; any other branch is refused). The tool is, among
the links fixed to that joint's link by fixed joints: the first link whose name ends in
``tool0``, ``_tcp`` or ``flange`` (in that order: ROS-Industrial's ``tool0`` or
``ur_tool0``, a tool centre point, a flange), else the only leaf, else the joint's link
itself. The choice, the rule and the candidates not chosen are reported. A chain whose
last joint is a gripper jaw by what it is (another joint mimics it, it is one of a pair
of prismatic joints on one link, or its link is a leaf with nothing attached, swinging
about the joint's axis (centre of mass over 10 mm off it), that holds
under 10 % of the robot's mass) is refused
without ``tool_link``, naming the three ways on (lock it, end the arm before it, keep it
as an axis): a jaw is not an arm axis. Names are never looked at.

Read per arm joint: ``<origin xyz rpy>``, ``<axis>``, ``<limit lower upper effort
velocity>``, ``<dynamics damping friction>``; per link: ``<inertial>`` (origin, mass,
inertia). A link without ``<inertial>`` is massless; a zero or semi-definite inertia is
accepted (the validator checks that H(q) stays positive definite), an inertia that
violates the triangle inequality is reported. Numbers follow a strict grammar
(:data:`NUMBER`): ASCII decimal digits only, no ``_``, no ``nan`` or ``inf``.

Refused, with a :class:`~derive.description_types.DescriptionError` naming the element:
an unknown or unsupported joint type (``floating``, ``planar``), a ``<mimic>`` joint
inside the arm (its coordinate is not independent), a joint off the arm whose mimic
follows an arm joint (the body it moves is not rigid with any arm link), a link with two
parents or a cycle, a negative mass, an inertia with a negative eigenvalue, blank or
non-ASCII joint names, arm joint names outside ``[A-Za-z0-9_.-]``, and missing or
malformed limits that the TOML does not override.

Not in URDF, from the TOML wrapper's ``[[joints]]`` (or the defaults below): reflected
rotor inertia, torque per volt, amplifier voltage limit and encoder counts (per
revolution, default 2^18 = 262,144, an assumption stated in the joint's sources; per metre
for a prismatic joint, default 100,000). The TOML may
also override limits, velocity limit and friction; overrides apply before validation, so
``<limit effort="0">`` is fine when ``torque_per_volt`` is given.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from .description_types import DescriptionError, Joint, Vector3
from .rigid_bodies import is_semidefinite, violates_triangle_inequality
from .transforms import Transform, axis_rotation, combine_bodies

DEFAULT_VOLTAGE_LIMIT = 10.0
# per revolution: 24 µrad per count, an 18-bit joint encoder (an assumption: a URDF has no
# sensor data; a hobby servo reads 4096, a motor encoder through a 100:1 gear far finer)
DEFAULT_ENCODER_COUNTS = 2**18
DEFAULT_LINEAR_ENCODER_COUNTS = 100_000  # per metre (prismatic joints): 10 µm per count
#: the source a defaulted encoder carries into the manifest (the default experiment says it)
ENCODER_ASSUMPTION = ("assumed (URDF has no encoder data): set encoder_counts in the TOML "
                      "wrapper's [[joints]]")
MOVING = ("revolute", "continuous", "prismatic")
SUPPORTED = MOVING + ("fixed",)
#: a URDF number: ASCII digits, optional sign, point and exponent (what URDF parsers take)
NUMBER = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
_SPACE = re.compile(r"[ \t\r\n]+")
#: arm joint names reach C comments, Markdown tables and JSON: a safe character set
JOINT_NAME = re.compile(r"[A-Za-z0-9_.-]+")
#: link names the tool frame is chosen by, in this order (ROS-Industrial's tool0 and
#: e.g. ur_tool0, a tool centre point panda_hand_tcp, a flange)
TOOL_SUFFIXES = ("tool0", "_tcp", "flange")
#: a leaf body lighter than this fraction of the robot is a jaw (SO-ARM100 1.3 %, SO-101
#: 1.9 %, Unitree Z1 5.3 %; a double pendulum's second link 47 %)
JAW_MASS_FRACTION = 0.10
#: ... and swings: its centre of mass further than this off the joint's axis [m]
JAW_SWING = 0.010
#: bounds on the link tree (the walks below recurse along it)
MAX_LINKS = 10_000
MAX_DEPTH = 256
#: fields a TOML wrapper may give provenance for, per joint
SOURCE_FIELDS = {k: "optional" for k in (
    "name", "rotor_inertia", "torque_per_volt", "voltage_limit", "encoder_counts", "mass",
    "com", "inertia", "viscous_friction", "coulomb_friction", "limits", "velocity_limit")}


@dataclass(frozen=True)
class UrdfJoint:
    """A ``<joint>`` element as read (any type)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: Vector3
    rpy: Vector3
    node: ET.Element
    mimic: tuple[str, float, float] | None  # (joint, multiplier, offset)

    @property
    def origin(self) -> Transform:
        return Transform.from_xyz_rpy(self.xyz, self.rpy)


@dataclass(frozen=True)
class UrdfChain:
    """The arm read from a URDF: joints, tool frame, locked joints and what was decided."""

    joints: tuple[Joint, ...]
    tool_xyz: Vector3
    tool_rpy: Vector3
    tool_link: str
    locked: tuple[tuple[str, float], ...]
    notices: tuple[str, ...]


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
        words = [w for w in _SPACE.split(text) if w]
        if len(words) != count or not all(NUMBER.fullmatch(w) for w in words):
            raise self.fail(element, f"must be {count} finite numbers (ASCII digits, "
                            f"optional sign, point and exponent), got {text!r}")
        values = tuple(float(w) for w in words)
        if not all(math.isfinite(v) for v in values):
            raise self.fail(element, f"must be {count} finite numbers, got {text!r}")
        return values

    def origin(self, parent: ET.Element, where: str) -> tuple[tuple, tuple]:
        node = parent.find("origin")
        if node is None:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        xyz = self.numbers(node.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
        rpy = self.numbers(node.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
        return xyz, rpy


def _body(urdf: _Urdf, link: ET.Element, name: str, notices: list):
    """(mass, COM, inertia about the COM) of a link in its own frame; None if massless."""
    where = f"link {name!r}"
    inertial = link.find("inertial")
    if inertial is None:
        return None
    mass_node = inertial.find("mass")
    if mass_node is None:
        raise urdf.fail(f"{where} <inertial><mass>", "missing")
    (mass,) = urdf.numbers(mass_node.get("value"), 1, f"{where} <mass value>")
    if mass < 0.0:
        raise urdf.fail(f"{where} <mass value>", f"must be >= 0, got {mass!r}")
    node = inertial.find("inertia")
    if node is None:
        raise urdf.fail(f"{where} <inertial><inertia>", "missing")
    values = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        (values[key],) = urdf.numbers(node.get(key), 1, f"{where} <inertia {key}>")
    tensor = ((values["ixx"], values["ixy"], values["ixz"]),
              (values["ixy"], values["iyy"], values["iyz"]),
              (values["ixz"], values["iyz"], values["izz"]))
    if not is_semidefinite(tensor):
        raise urdf.fail(f"{where} <inertia>", "inertia tensor about the COM must be positive "
                        f"semi-definite (no negative principal moment), got {tensor}")
    if violates_triangle_inequality(tensor):
        notices.append(f"warning: {where} <inertia>: principal moments violate the triangle "
                       "inequality (I1 + I2 >= I3): no rigid body has this inertia")
    xyz, rpy = urdf.origin(inertial, f"{where} <inertial>")
    frame = Transform.from_xyz_rpy(xyz, rpy)
    return mass, tuple(xyz), frame.rotate_inertia(tensor)


def _name(urdf: _Urdf, node: ET.Element, tag: str) -> str:
    name = node.get("name")
    if name is None or not name.strip():
        raise urdf.fail(f"<{tag}>", f"has no name (blank or missing name attribute: {name!r})")
    if not name.isascii() or not name.isprintable():
        raise urdf.fail(f"<{tag} name>", f"must be printable ASCII, got {name!r}")
    return name


def _joint_element(urdf: _Urdf, node: ET.Element, links: dict) -> UrdfJoint:
    name = _name(urdf, node, "joint")
    where = f"joint {name!r}"
    kind = node.get("type")
    if kind not in SUPPORTED:
        raise urdf.fail(where, f"unknown or unsupported joint type {kind!r} "
                        f"(supported: {', '.join(SUPPORTED)})")
    ends = {}
    for tag in ("parent", "child"):
        element = node.find(tag)
        link = element.get("link") if element is not None else None
        if link is None:
            raise urdf.fail(f"{where} <{tag}>", "missing (needs a link attribute)")
        if link not in links:
            raise urdf.fail(f"{where} <{tag} link>", f"names no link of the file: {link!r}")
        ends[tag] = link
    mimic = None
    element = node.find("mimic")
    if element is not None and kind != "fixed":
        master = element.get("joint")
        if not master:
            raise urdf.fail(f"{where} <mimic>", "needs a joint attribute")
        (multiplier,) = urdf.numbers(element.get("multiplier"), 1,
                                     f"{where} <mimic multiplier>", (1.0,))
        (offset,) = urdf.numbers(element.get("offset"), 1, f"{where} <mimic offset>", (0.0,))
        mimic = (master, multiplier, offset)
    xyz, rpy = urdf.origin(node, where)
    return UrdfJoint(name, kind, ends["parent"], ends["child"], tuple(xyz), tuple(rpy), node,
                     mimic)


def _parse(path: Path, raw: bytes):
    urdf = _Urdf(path)
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise urdf.fail("<file>", f"is not valid XML ({exc})") from None
    if root.tag != "robot":
        raise urdf.fail("<file>", f"the root element must be <robot>, got <{root.tag}>")
    links = {}
    for node in root.findall("link"):
        name = _name(urdf, node, "link")
        if name in links:
            raise urdf.fail(f"link {name!r}", "defined twice")
        links[name] = node
    if not links:
        raise urdf.fail("<robot>", "has no <link>")
    if len(links) > MAX_LINKS:
        raise urdf.fail("<robot>", f"has {len(links)} links, more than {MAX_LINKS} (the limit "
                        "for a URDF here)")
    joints = [_joint_element(urdf, node, links) for node in root.findall("joint")]
    return urdf, root, links, joints


def _tree(urdf: _Urdf, links: dict, joints: list) -> tuple[str, dict, dict]:
    """Root link, parent joint of each link, child joints of each link (loops rejected)."""
    parent_of: dict[str, UrdfJoint] = {}
    children: dict[str, list[UrdfJoint]] = {name: [] for name in links}
    names = set()
    for joint in joints:
        if joint.name in names:
            raise urdf.fail(f"joint {joint.name!r}", "defined twice")
        names.add(joint.name)
        if joint.child in parent_of:
            raise urdf.fail(f"joint {joint.name!r}",
                            f"link {joint.child!r} already has parent joint "
                            f"{parent_of[joint.child].name!r}: a kinematic loop (URDF is a "
                            "tree)")
        parent_of[joint.child] = joint
        children[joint.parent].append(joint)
    depth: dict[str, int] = {}
    for start in links:  # depth of every link; a walk up that comes back is a loop
        path, link = [], start
        while link not in depth:
            if link in path:
                raise urdf.fail(f"joint {parent_of[link].name!r}", "closes a loop in the link "
                                "graph")
            path.append(link)
            if link not in parent_of:
                depth[link] = 0
                path.pop()
                break
            link = parent_of[link].parent
        for known in reversed(path):
            depth[known] = depth[parent_of[known].parent] + 1
            if depth[known] > MAX_DEPTH:
                raise urdf.fail(f"link {known!r}", f"is more than {MAX_DEPTH} joints from the "
                                "root (the limit for a URDF here)")
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise urdf.fail("<robot>", f"must have exactly one root link, got {sorted(roots)}")
    return roots[0], parent_of, children


def robot_name(path: Path, raw: bytes) -> str:
    """The ``<robot name>`` attribute of the URDF (empty when missing)."""
    _, root, _, _ = _parse(path, raw)
    return root.get("name") or ""


class _Import:
    """One URDF read into an arm; see the module docstring for the rules.

    The tree walks (tool choice, jaws, locks, rigid groups) read the file only through
    :meth:`body`, :meth:`mass`, :meth:`bounds` and :meth:`axis`, and name things through
    :meth:`label` and :meth:`tool_hint`: :mod:`derive.mjcf` reuses them on an MJCF body
    tree by overriding those.
    """

    #: the element a refusal names for the whole file, and what the arm's joints are
    ROOT_ELEMENT = "<robot>"
    MOVING_KINDS = "revolute, continuous or prismatic"
    #: what the tool is (a link), and the TOML key that names it
    NOUN = "link"
    TOOL_KEY = "tool_link"

    def __init__(self, path: Path, raw: bytes, reader, lock: dict, angle: float):
        self.urdf, _, self.links, joints = _parse(path, raw)
        self.by_name = {j.name: j for j in joints}
        self.root, self.parent_of, self.children = _tree(self.urdf, self.links, joints)
        self.notices: list[str] = []
        self.lock: dict[str, float] = {}  # explicit locks, SI units, within the limits
        for name, (field, value) in lock.items():
            joint = self.by_name.get(name)
            if joint is None or joint.type not in MOVING:
                moving = ", ".join(sorted(j.name for j in joints if j.type in MOVING))
                raise reader.fail(field, f"names no moving joint of {path.name}: {name!r} "
                                  f"(moving: {moving})")
            if joint.type != "prismatic":
                value *= angle
            lower, upper = self.bounds(joint)
            if not lower <= value <= upper:
                raise reader.fail(field, f"lock value {value!r} is outside the limits "
                                  f"[{lower!r}, {upper!r}] of joint {name!r}")
            self.lock[name] = value

    # -- what the tree walks read and say -------------------------------------------------

    def body(self, link: str, notices: list):
        """(mass, COM, inertia about the COM) of ``link`` in its frame; None if massless."""
        return _body(self.urdf, self.links[link], link, notices)

    def label(self, link: str) -> str:
        """``link`` as messages name it."""
        return f"link {link!r}"

    def short(self, link: str) -> str:
        """``link`` in a list of names."""
        return link

    def tool_hint(self, link: str) -> str:
        """The TOML line that makes ``link`` the tool."""
        return f"robot.tool_link = {link!r}"

    # -- paths and the tool -------------------------------------------------------------

    def path_to(self, link: str) -> list[UrdfJoint]:
        out = []
        while link in self.parent_of:
            out.append(self.parent_of[link])
            link = out[-1].parent
        return out[::-1]

    def free(self, joint: UrdfJoint, seen: tuple = ()) -> bool:
        """Moving and not locked; a mimic joint is free while the joint it follows is."""
        if joint.type not in MOVING or joint.name in self.lock:
            return False
        if joint.mimic is None:
            return True
        master = self.by_name.get(joint.mimic[0])
        return (master is not None and master.name not in seen and len(seen) <= MAX_DEPTH
                and self.free(master, seen + (joint.name,)))

    def free_below(self, link: str) -> bool:
        return any(self.free(j) or self.free_below(j.child) for j in self.children[link])

    def free_count(self, joint: UrdfJoint) -> int:
        """Free joints in ``joint`` and the subtree below it."""
        below = sum(self.free_count(j) for j in self.children[joint.child])
        return below + (self.free(joint) and joint.mimic is None)

    def fixed_links(self, link: str) -> list[str]:
        """``link`` and every link attached to it by fixed joints only."""
        out = [link]
        for joint in self.children[link]:
            if joint.type == "fixed":
                out += self.fixed_links(joint.child)
        return out

    def choose_tool(self) -> str:
        link, walked = self.root, []
        while True:
            branches = [j for j in self.children[link]
                        if self.free(j) or self.free_below(j.child)]
            if len(branches) != 1:
                break
            walked.append(branches[0])
            link = branches[0].child
        arm = [j for j in walked if self.free(j)]
        if len(branches) > 1 and any(self.free_count(j) > 1 for j in branches):
            tips = " or ".join(self.tool_hint(self.tip(j))
                               for j in sorted(branches, key=lambda j: j.name))
            raise self.urdf.fail(self.label(link), "branches into "
                                 f"{sorted(j.name for j in branches)}: not a serial chain "
                                 "(and not a gripper: a branch holds more than one joint); "
                                 f"name the tool {self.NOUN} in a TOML: {tips}")
        if not arm:
            where = self.label(link)
            if len(branches) > 1:
                raise self.urdf.fail(where, "branches into "
                                     f"{sorted(j.name for j in branches)} before any moving "
                                     f"joint: name the tool {self.NOUN} (robot."
                                     f"{self.TOOL_KEY} in a TOML)")
            raise self.urdf.fail(self.ROOT_ELEMENT, f"has no {self.MOVING_KINDS} joint")
        last = arm[-1]
        reason = self.jaw_reason(last)
        if reason:
            held = self.held(last)
            raise self.urdf.fail(f"joint {last.name!r}", f"the last joint of the chain looks "
                                 f"like a gripper jaw ({reason}), not an arm axis: in a TOML, "
                                 f"lock it (robot.lock = {{ {last.name} = {held!r} }}), or end "
                                 f"the arm before it ({self.tool_hint(last.parent)}), or "
                                 f"keep it as an arm axis ({self.tool_hint(last.child)})")
        candidates = self.fixed_links(last.child)
        leaves = [c for c in candidates if not self.children[c]]
        named = [c for suffix in TOOL_SUFFIXES for c in candidates
                 if self.short(c).lower().endswith(suffix)]
        if named:
            tool, rule = named[0], (f"the {self.NOUN} named by the rule *"
                                    + ", *".join(TOOL_SUFFIXES) + " (in that order)")
        elif len(leaves) == 1:
            tool, rule = leaves[0], f"the only leaf {self.NOUN} fixed to joint {last.name!r}"
        else:
            tool, rule = last.child, f"the {self.NOUN} of the last arm joint {last.name!r}"
        ending = (f"the chain branches at {self.label(link)} into "
                  f"{', '.join(sorted(j.name for j in branches))}" if branches
                  else "the chain ends")
        others = [c for c in candidates if c != tool]
        self.notices.append(f"tool frame: {self.label(tool)} ({rule}; {ending}; no "
                            f"{self.TOOL_KEY} given); not chosen: "
                            + (", ".join(self.short(o) for o in others) or "none"))
        return tool

    def jaw_reason(self, joint: UrdfJoint) -> str:
        """Why the chain's last free joint is a gripper jaw rather than an arm axis, or ""
        (by what it is, never by its name): a joint on the same link mimics it (a
        finger pair); it is prismatic
        with a prismatic sibling (a finger pair); or its link is a leaf, with nothing
        attached to it (no tool frame, no further link), and light (a body of under
        JAW_MASS_FRACTION of the robot's mass; a massless one is left to the H(q) check)."""
        followers = sorted(j.name for j in self.children[joint.parent]
                           if j.mimic is not None and j.mimic[0] == joint.name)
        if followers:
            return f"joint {followers[0]!r} on the same link mimics it"
        if joint.type == "prismatic" and any(
                j.type == "prismatic" and j is not joint for j in self.children[joint.parent]):
            return "one of a pair of prismatic joints on one link"
        if not self.children[joint.child]:
            mass, total = self.mass(joint.child), sum(self.mass(k) for k in self.links)
            swing = self.swing(joint)
            if 0.0 < mass < JAW_MASS_FRACTION * total and swing > JAW_SWING:
                return (f"its link {joint.child!r} is a leaf, nothing attached to it, light "
                        f"({mass:g} kg, under {JAW_MASS_FRACTION:.0%} of the robot's "
                        f"{total:g} kg), and swings: its centre of mass is {swing * 1e3:.3g} "
                        f"mm off the joint's axis, over {JAW_SWING * 1e3:g} mm")
        return ""

    def swing(self, joint: UrdfJoint) -> float:
        """How far the centre of mass of ``joint``'s link lies off the joint's axis [m]: a
        flange or wrist roll turns about its own centre (UR5, iiwa: 0, xArm7 6.8 mm), a
        jaw swings (SO-ARM100 and SO-101 30 mm, Z1 13.7 mm)."""
        body = self.body(joint.child, [])
        if body is None:
            return 0.0
        com, axis = body[1], self.axis(joint)  # both in the link's frame (the joint's)
        along = sum(c * a for c, a in zip(com, axis))
        return math.sqrt(max(sum(c * c for c in com) - along * along, 0.0))

    def held(self, joint: UrdfJoint) -> float:
        """The value a lock suggestion offers: 0, or the middle of limits without it."""
        lower, upper = self.bounds(joint)
        return 0.0 if lower <= 0.0 <= upper else 0.5 * (lower + upper)

    def tip(self, joint: UrdfJoint) -> str:
        """The first leaf link below ``joint`` (the end of its branch)."""
        link = joint.child
        while self.children[link]:
            link = self.children[link][0].child
        return link

    def mass(self, link: str) -> float:
        node = self.links[link].find("inertial/mass")
        if node is None:
            return 0.0
        (value,) = self.urdf.numbers(node.get("value"), 1, f"link {link!r} <mass value>")
        return max(value, 0.0)

    # -- locks ----------------------------------------------------------------------------

    def bounds(self, joint: UrdfJoint) -> tuple[float, float]:
        node = joint.node.find("limit")
        if joint.type == "continuous" or node is None or all_zero_limit(self.urdf, joint):
            return -math.inf, math.inf
        where = f"joint {joint.name!r} <limit"
        (lower,) = self.urdf.numbers(node.get("lower"), 1, f"{where} lower>", (0.0,))
        (upper,) = self.urdf.numbers(node.get("upper"), 1, f"{where} upper>", (0.0,))
        return lower, upper

    def lock_value(self, joint: UrdfJoint, arm: set, seen: tuple = ()) -> tuple[float, str]:
        """The value an off-arm or locked joint is held at, and why."""
        if joint.name in self.lock:
            return self.lock[joint.name], "lock"
        if joint.mimic is not None:
            master, multiplier, offset = joint.mimic
            where = f"joint {joint.name!r} <mimic joint>"
            if master not in self.by_name or self.by_name[master].type not in MOVING:
                raise self.urdf.fail(where, f"names no moving joint: {master!r}")
            if master in arm:
                raise self.urdf.fail(where, f"follows arm joint {master!r}: the body it "
                                     "moves is rigid with no arm link (a mimic joint needs "
                                     "an own coordinate); lock it (robot.lock = "
                                     f"{{ {joint.name} = {self.held(joint)!r} }}) or end the "
                                     "arm before the joint it follows (robot.tool_link = "
                                     f"{self.by_name[master].parent!r})")
            if master in seen or len(seen) > MAX_DEPTH:
                raise self.urdf.fail(where, "mimic joints follow each other in a cycle (or "
                                     f"a chain of over {MAX_DEPTH}): "
                                     f"{' -> '.join(seen + (joint.name, master))}")
            value, _ = self.lock_value(self.by_name[master], arm, seen + (joint.name,))
            return multiplier * value + offset, (f"mimics {master!r}: {multiplier:g}·q + "
                                                 f"{offset:g}")
        lower, upper = self.bounds(joint)
        if lower <= 0.0 <= upper:
            return 0.0, "off the arm path, at 0"
        return 0.5 * (lower + upper), "off the arm path, at the middle of its limits"

    def transform(self, joint: UrdfJoint, arm: set, locked: dict) -> Transform:
        """The joint's origin composed with its motion at its locked value."""
        if joint.type == "fixed":
            return joint.origin
        value, why = self.lock_value(joint, arm)
        locked[joint.name] = (value, why)
        axis = self.axis(joint)
        if joint.type == "prismatic":
            return joint.origin @ Transform(translation=tuple(value * a for a in axis))
        return joint.origin @ Transform(rotation=axis_rotation(axis, value))

    def rigid_group(self, link: str, frame: Transform, arm: set, locked: dict,
                    out: list) -> None:
        """Bodies of ``link`` and of every link held rigid to it, in the group's frame."""
        body = self.body(link, self.notices)
        if body is not None:
            mass, com, inertia = body
            out.append((mass, frame.point(com), frame.rotate_inertia(inertia)))
        for joint in self.children[link]:
            if joint.name not in arm:
                self.rigid_group(joint.child, frame @ self.transform(joint, arm, locked),
                                 arm, locked, out)

    def axis(self, joint: UrdfJoint) -> Vector3:
        where = f"joint {joint.name!r} <axis xyz>"
        node = joint.node.find("axis")
        axis = self.urdf.numbers(node.get("xyz") if node is not None else None, 3, where,
                                 (1.0, 0.0, 0.0))
        norm = math.sqrt(sum(v * v for v in axis))
        if not norm > 0.0:
            raise self.urdf.fail(where, "must not be the zero vector")
        if abs(norm - 1.0) <= 1e-12:
            return tuple(float(v) for v in axis)
        return tuple(v / norm for v in axis)


LIMIT_KEYS = ("lower", "upper", "effort", "velocity")


def all_zero_limit(urdf: _Urdf, joint: UrdfJoint) -> bool:
    """``<limit>`` with lower = upper = effort = velocity = 0 (an absent lower or upper
    counts as 0): how the SolidWorks exporter writes "not given". Read as absent."""
    node = joint.node.find("limit")
    if node is None or node.get("effort") is None or node.get("velocity") is None:
        return False
    where = f"joint {joint.name!r} <limit"
    return all(urdf.numbers(node.get(k), 1, f"{where} {k}>", (0.0,)) == (0.0,)
               for k in LIMIT_KEYS)


def urdf_chain(path: Path, tool_link: str | None, overrides: dict, reader, raw: bytes,
               lock: dict | None = None, angle: float = 1.0) -> UrdfChain:
    """The arm of the URDF ``raw`` (read from ``path``).

    ``overrides``: joint name → (index, table) of the TOML wrapper's ``[[joints]]``;
    ``lock``: joint name → (field, value) of ``robot.lock``; ``angle``: the TOML's angle
    unit in radians (for lock values and overridden limits of revolute joints).
    """
    imp = _Import(path, raw, reader, lock or {}, angle)
    if tool_link is None:
        tool_link = imp.choose_tool()
    elif tool_link not in imp.links:
        raise reader.fail("robot.tool_link", f"names no link of {path.name}: {tool_link!r}")
    path_joints = imp.path_to(tool_link)
    arm = [j for j in path_joints if imp.free(j)]
    if not arm:
        raise reader.fail("robot.tool_link", f"no moving joint between the root link "
                          f"{imp.root!r} and {tool_link!r}")
    arm_names = {j.name for j in arm}
    _check_arm(imp, arm, overrides, reader, path)

    locked: dict[str, tuple[float, str]] = {}
    offsets, offset = {}, Transform()
    for joint in path_joints:
        if joint.name in arm_names:
            offsets[joint.name] = offset
            offset = Transform()
        else:
            offset = offset @ imp.transform(joint, arm_names, locked)
    tool_frame = offset
    out = []
    for joint in arm:
        bodies: list = []
        imp.rigid_group(joint.child, Transform(), arm_names, locked, bodies)
        mass, com, inertia = combine_bodies(bodies)
        fixed = offsets[joint.name]  # the URDF's numbers as written, unless composed
        xyz, rpy = ((joint.xyz, joint.rpy) if fixed == Transform()
                    else (fixed @ joint.origin).xyz_rpy())
        out.append(Joint(name=joint.name, type=joint.type, origin_xyz=tuple(xyz),
                         origin_rpy=tuple(rpy), axis=imp.axis(joint), mass=mass, com=com,
                         inertia=inertia,
                         **_limits(imp, joint, overrides.get(joint.name), reader, angle)))
    _lock_the_rest(imp, arm_names, locked)
    _flag_placeholder_efforts(imp, arm, out, overrides)
    xyz, rpy = tool_frame.xyz_rpy()
    return UrdfChain(tuple(out), xyz, rpy, tool_link,
                     tuple((name, locked[name][0]) for name in sorted(locked)),
                     tuple(imp.notices))


#: an effort over this many times what a joint's own links could ever need is flagged.
#: Real actuators are sized for payloads: measured (effort_bound), the published UR3,
#: UR5, UR10, Panda, Kinova and SO-ARM100 efforts are up to 672x it on the last wrist
#: joint (a flange moves almost nothing) and at most 62x elsewhere; a placeholder 50000
#: on the iCub is ~28000x, 2000 on a Jaco wrist ~2000x.
PLACEHOLDER_FACTOR = 1000.0
#: the bound's angular (linear) acceleration, rad/s² (m/s²): beyond a fast arm's
FASTEST_ACCELERATION = 50.0
STANDARD_GRAVITY = 9.81


def effort_bound(joints: list[Joint], k: int) -> tuple[float, float, float]:
    """(gravity, inertia, acceleration) bounding what joint k's own links can need, for
    every configuration: the links from k on, each COM within the sum of the origin
    offsets after joint k and its own COM offset (triangle inequality), so gravity needs
    at most g Σ mᵢ rᵢ and the inertia about the axis is at most Σ (mᵢ rᵢ² + tr Iᵢ); the
    acceleration is FASTEST_ACCELERATION. Prismatic: g Σ mᵢ and
    Σ mᵢ."""
    joint = joints[k]
    gravity = inertia = reach = 0.0
    for i in range(k, len(joints)):
        link = joints[i]
        if i > k:
            reach += math.sqrt(sum(v * v for v in link.origin_xyz))
        r = reach + math.sqrt(sum(v * v for v in link.com))
        trace = sum(link.inertia[a][a] for a in range(3))
        if joint.type == "prismatic":
            gravity += STANDARD_GRAVITY * link.mass
            inertia += link.mass
        else:
            gravity += STANDARD_GRAVITY * link.mass * r
            inertia += link.mass * r * r + trace
    return gravity, inertia, FASTEST_ACCELERATION


def _flag_placeholder_efforts(imp: _Import, arm: list, joints: list, overrides: dict) -> None:
    """A notice for each default torque per volt (URDF effort / voltage limit) whose
    effort is over PLACEHOLDER_FACTOR times what the joint's own links could need
    (:func:`effort_bound`): a placeholder (Jaco 2000, iCub 50000) would become the
    plant's gain."""
    for k, (element, joint) in enumerate(zip(arm, joints)):
        table = overrides.get(joint.name, (None, {}))[1]
        if "torque_per_volt" in table:
            continue
        effort = joint.torque_per_volt * joint.voltage_limit
        gravity, inertia, accel = effort_bound(joints, k)
        need = gravity + inertia * accel
        if not effort > PLACEHOLDER_FACTOR * need:
            continue
        unit, gain = ("N", "N/V") if joint.type == "prismatic" else ("N m", "N m/V")
        imp.notices.append(
            f"joint {element.name!r}: <limit effort> {effort:g} {unit} is over "
            f"{PLACEHOLDER_FACTOR:g}x what its own links could ever need ({need:.3g} {unit}: "
            f"gravity {gravity:.3g} + inertia {inertia:.3g} at {accel:.3g}/s^2), a "
            f"placeholder? It became the plant's gain, torque_per_volt = "
            f"{joint.torque_per_volt:g} {gain}. Give the actuator's own data in the TOML: "
            f"[[joints]] name = \"{element.name}\"; torque_per_volt = (torque constant x gear "
            f"ratio x amplifier gain, {gain}); voltage_limit = (amplifier limit, V)")


def _check_arm(imp: _Import, arm: list, overrides: dict, reader, path: Path) -> None:
    """Refuse arm joints the generated code cannot name or move, and overrides of joints
    that are not in the arm."""
    arm_names = {j.name for j in arm}
    for joint in arm:
        if not JOINT_NAME.fullmatch(joint.name):
            raise imp.urdf.fail(f"joint {joint.name!r}", "an arm joint's name must be ASCII "
                                "letters, digits, '_', '-' or '.' (it names the joint in the "
                                "generated code)")
        if joint.mimic is not None:
            raise imp.urdf.fail(f"joint {joint.name!r} <mimic>", f"follows "
                                f"{joint.mimic[0]!r} inside the arm chain: a mimic joint has "
                                "no coordinate of its own; lock it (robot.lock = "
                                f"{{ {joint.name} = {imp.held(joint)!r} }}) or end the arm "
                                f"before it (robot.tool_link = {joint.parent!r})")
    for name, (index, _) in overrides.items():
        if name not in arm_names:
            raise reader.fail(f"joints[{index}].name", f"names no moving joint of the arm "
                              f"in {path.name}: {name!r} (arm: "
                              f"{', '.join(j.name for j in arm)})")


def _lock_the_rest(imp: _Import, arm_names: set, locked: dict) -> None:
    """Lock the moving joints the base carries, add the ``robot.lock`` joints below the
    tool link, and report each lock (``locked``: name → (value, why), updated)."""
    for joint in imp.by_name.values():  # moving joints the base carries
        if joint.type in MOVING and joint.name not in arm_names and joint.name not in locked:
            value, why = imp.lock_value(joint, arm_names)
            locked[joint.name] = (value, f"{why}; carried by the base, not the arm")
    for name in sorted(locked):
        value, why = locked[name]
        if why != "lock":
            imp.notices.append(f"locked joint {name!r} at {value:g} ({why})")
    for name in sorted(imp.lock):
        if name not in locked:  # a lock below the tool link: nothing of it is carried
            locked[name] = (imp.lock[name], "lock")
        imp.notices.append(f"locked joint {name!r} at {imp.lock[name]:g} (robot.lock)")


def _limits(imp: _Import, joint: UrdfJoint, override, reader, angle: float) -> dict:
    """Limits, friction and actuator data of an arm joint: TOML overrides first, then the
    URDF, each value validated once it is chosen."""
    urdf, where = imp.urdf, f"joint {joint.name!r}"
    node = joint.node.find("limit")
    index, table = override if override is not None else (None, {})
    at = f"joints[{index}]"
    scale = angle if joint.type != "prismatic" else 1.0

    zero = all_zero_limit(urdf, joint)
    if zero:
        needed = [k for k in ("limits", "velocity_limit", "torque_per_volt")
                  if k not in table and not (k == "limits" and joint.type == "continuous")]
        if needed:
            example = {"limits": "[lower, upper]", "velocity_limit": "v_max",
                       "torque_per_volt": "k (effort per volt)"}
            lines = "; ".join([f'name = "{joint.name}"'] + [f"{k} = {example[k]}"
                                                            for k in needed])
            place = (f"in its table {at}" if index is not None else
                     "in a [[joints]] table of a TOML wrapper (robot.chain = \"urdf\")")
            raise urdf.fail(f"{where} <limit>", "lower = upper = effort = velocity = 0, the "
                            "exporter's \"not given\" (SolidWorks): read as absent; the plant "
                            f"needs {', '.join(needed)}: give them {place}: [[joints]] {lines}")
        imp.notices.append(f"joint {joint.name!r} <limit>: all zero (the exporter's \"not "
                           "given\"), read as absent: the TOML's values are used")

    def urdf_value(key: str, why: str) -> float:
        if node is None:
            raise urdf.fail(f"{where} <limit>", f"missing ({why}; or give it in the TOML "
                            "[[joints]])")
        (v,) = urdf.numbers(node.get(key), 1, f"{where} <limit {key}>")
        return v

    lower, upper = _position_limits(urdf, joint, table, at, scale, reader, urdf_value)
    if "velocity_limit" in table:
        velocity = reader.number(table["velocity_limit"], f"{at}.velocity_limit",
                                 positive=True) * scale
    else:
        velocity = urdf_value("velocity", "the velocity limit is needed")
        if not velocity > 0.0:
            raise urdf.fail(f"{where} <limit velocity>", f"must be > 0, got {velocity!r} "
                            "(or give velocity_limit in the TOML [[joints]])")
    extra = _actuator(urdf, joint, table, at, reader)
    if "torque_per_volt" in table:
        torque_per_volt = reader.number(table["torque_per_volt"], f"{at}.torque_per_volt",
                                        positive=True)
    else:
        effort = urdf_value("effort", "the effort gives the default torque per volt")
        if not effort > 0.0:
            raise urdf.fail(f"{where} <limit effort>", f"must be > 0 for the default torque "
                            f"per volt (effort / voltage_limit), got {effort!r}; or give "
                            "torque_per_volt in the TOML [[joints]]")
        torque_per_volt = effort / extra["voltage_limit"]
    sources = [("rotor_inertia", "default 0 (URDF has no rotor inertia)"),
               ("torque_per_volt", "default: URDF effort over +-"
                                   f"{extra['voltage_limit']:g} V"),
               ("encoder_counts", ENCODER_ASSUMPTION)]
    if override is not None:
        given = reader.sources(table.get("sources", {}), f"{at}.sources", SOURCE_FIELDS)
        sources = [s for s in sources if s[0] not in dict(given) and s[0] not in table]
        sources += list(given)
    return dict(lower=lower, upper=upper, velocity_limit=velocity,
                torque_per_volt=torque_per_volt, **extra, sources=tuple(sorted(sources)))


def _position_limits(urdf, joint: UrdfJoint, table: dict, at: str, scale: float, reader,
                     urdf_value) -> tuple[float, float]:
    """(lower, upper): the TOML's ``limits``, ±inf for a continuous joint, else the
    URDF's ``<limit lower upper>``; lower must be below upper."""
    if "limits" in table:
        lower, upper = (v * scale for v in reader.vector(table["limits"], f"{at}.limits", 2))
        if not lower < upper:
            raise reader.fail(f"{at}.limits", f"lower limit must be below upper, got "
                              f"{table['limits']}")
    elif joint.type == "continuous":
        lower, upper = -math.inf, math.inf
    else:
        lower = urdf_value("lower", "lower and upper limits are needed")
        upper = urdf_value("upper", "lower and upper limits are needed")
        if not lower < upper:
            raise urdf.fail(f"joint {joint.name!r} <limit>", f"lower must be below upper, "
                            f"got {lower!r}, {upper!r}")
    return lower, upper


def _actuator(urdf, joint: UrdfJoint, table: dict, at: str, reader) -> dict:
    """Rotor inertia, amplifier limit, encoder and friction of an arm joint: the TOML's
    values, else the URDF's ``<dynamics damping friction>``, else the defaults."""
    friction = {"damping": 0.0, "friction": 0.0}
    dyn = joint.node.find("dynamics")
    for key in friction:
        if dyn is not None and dyn.get(key) is not None:
            element = f"joint {joint.name!r} <dynamics {key}>"
            (v,) = urdf.numbers(dyn.get(key), 1, element)
            if v < 0.0:
                raise urdf.fail(element, f"must be >= 0, got {v!r}")
            friction[key] = v
    extra = {"rotor_inertia": 0.0, "voltage_limit": DEFAULT_VOLTAGE_LIMIT,
             "encoder_counts": (DEFAULT_LINEAR_ENCODER_COUNTS if joint.type == "prismatic"
                                else DEFAULT_ENCODER_COUNTS),
             "viscous_friction": friction["damping"], "coulomb_friction": friction["friction"]}
    for key in ("rotor_inertia", "voltage_limit", "viscous_friction", "coulomb_friction"):
        if key in table:
            extra[key] = reader.number(table[key], f"{at}.{key}",
                                       positive=key == "voltage_limit",
                                       nonnegative=key != "voltage_limit")
    if "encoder_counts" in table:
        extra["encoder_counts"] = reader.counts(table["encoder_counts"], f"{at}.encoder_counts",
                                                joint.type != "prismatic")
    return extra
