"""MJCF import: the arm of a MuJoCo model file (``xml.etree``, standard library only).

The body tree under ``<worldbody>`` is read into the same arm the URDF reader
(:mod:`derive.urdf`) builds, and the same tree walks decide it: each body is a link, its
``hinge`` or ``slide`` joint the joint from its parent (a body without a joint is fixed to
its parent), each ``<site>`` a link fixed to its body. So the rules are the URDF reader's:

- the arm is the path of joints from the world (the base frame, MuJoCo's world body) to
  the tool; bodies without joints, joints off that path (fingers) and the joints of the
  TOML's ``lock = {joint = value}`` are folded in, their masses lumped into the arm link
  that carries them; each lock is reported in ``notices``;
- the tool is ``tool_site`` or ``tool_body`` when given. Otherwise the chain is followed
  from the world as in the URDF reader (a gripper's fingers end it; any other branch is
  refused) and the tool is, among the bodies fixed to the last arm joint's body and their
  sites: the first whose name ends in ``tool0``, ``_tcp`` or ``flange`` (in that order),
  else the only leaf (a site, or a body with neither child bodies nor sites), else that
  joint's body. The choice, the rule and the candidates not chosen are reported. A last
  joint that is a gripper jaw by what it is (as in the URDF reader; an ``<equality><joint>``
  coupling counts as a mimic) is refused, naming the three ways on.

Read: ``<compiler angle eulerseq autolimits inertiafromgeom inertiagrouprange>`` (MuJoCo's
defaults: degrees, ``xyz``, true, auto); frames from ``pos`` and one of ``quat``,
``axisangle``, ``euler``, ``xyaxes``, ``zaxis``; ``<default>`` classes (nested,
``childclass``, ``class``) for ``joint``, ``geom``, ``site`` and the actuators; per joint
``type`` (``hinge``, ``slide``), ``pos``, ``axis``, ``range``, ``limited``, ``ref``
(folded into the frame: q is MuJoCo's qpos), ``armature`` (rotor inertia), ``damping``
(viscous friction), ``frictionloss`` (Coulomb friction), each actuator's ``armature`` and
``damping`` added through its gear (gear² times them, as MuJoCo compiles them); per body
``<inertial pos (orientation) mass diaginertia|fullinertia>``; ``<option gravity>``;
``<actuator><motor>`` (and a ``<general>`` that is one: no dynamics, fixed gain, no bias):
torque = gear·gain·ctrl, so torque per volt = gear·gain and the voltage limit is the
``ctrlrange`` bound (symmetric). A hinge without limits is ``continuous``.

Not in MJCF, from the TOML wrapper's ``[[joints]]`` or the defaults: encoder counts (2^18
per revolution, 100,000 per metre, as for URDF), velocity limits (:data:`DEFAULT_VELOCITY`,
stated as assumed). A joint without a torque actuator (none, or a ``<position>``/
``<velocity>`` servo, reported and ignored: a servo is not a torque source) takes its torque
per volt from the TOML, else from the servo's ``forcerange`` or the joint's
``actuatorfrcrange`` over the default 10 V (as a URDF effort), else it is refused.

Refused, with a :class:`~derive.description_types.DescriptionError` naming the element and
the rule: an attribute outside MuJoCo's schema for the element
(:mod:`derive.mjcf_schema`), ``<include>`` (and ``<frame>``, ``<replicate>``,
``<attach>``, ``<composite>``, ``<flexcomp>`` in the body tree), compiler settings that
change masses or frames (``coordinate``, ``boundmass``, ``boundinertia``,
``settotalmass``, ``balanceinertia``, an unknown one), ``ball`` joints and ``free`` joints
(except a free body at the top of the tree, a separate object, which is skipped with a
notice), two joints on one body, an unknown joint type, an arm joint with ``stiffness``,
``springdamper`` or ``actuatorgravcomp``, ``gravcomp`` on a body the arm carries, equality
constraints and tendons that touch arm joints (or weld bodies the arm carries to others),
actuators on arm joints through tendons or sites or with an input ``delay``, a body the
arm carries without ``<inertial>`` whose geoms would give it mass (MuJoCo's
``inertiafromgeom``: not computed here), a negative mass, an inertia with a negative
eigenvalue, ``fullinertia`` with an orientation, malformed numbers
(:data:`derive.urdf.NUMBER`), a zero quaternion or axis, a slide joint without limits that
the TOML does not give, a ``range`` without ``limited="true"`` under
``autolimits="false"``."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from .description_types import DescriptionError, Joint, Vector3
from .mjcf_schema import ACTUATOR_TAGS, SCHEMA
from .rigid_bodies import is_semidefinite, violates_triangle_inequality
from .transforms import (
    Matrix3,
    Transform,
    axis_rotation,
    combine_bodies,
    matmul,
    rot_x,
    rot_y,
    rot_z,
    transpose,
)
from .urdf import (
    DEFAULT_ENCODER_COUNTS,
    DEFAULT_LINEAR_ENCODER_COUNTS,
    DEFAULT_VOLTAGE_LIMIT,
    MAX_DEPTH,
    MAX_LINKS,
    SOURCE_FIELDS,
    UrdfChain,
    UrdfJoint,
    _check_arm,
    _Import,
    _lock_the_rest,
    _Urdf,
)

#: velocity limits MJCF does not have (rad/s for a hinge, m/s for a slide): assumed
DEFAULT_VELOCITY = {"revolute": math.pi, "prismatic": 1.0}
ENCODER_ASSUMPTION = ("assumed (MJCF has no encoder data): set encoder_counts in the TOML "
                      "wrapper's [[joints]]")
VELOCITY_ASSUMPTION = ("assumed (MJCF has no velocity limit): set velocity_limit in the TOML "
                       "wrapper's [[joints]]")
ORIENTATIONS = ("quat", "axisangle", "euler", "xyaxes", "zaxis")
#: compiler settings that do not change the arm's kinematics or dynamics as read here
#: (mesh and texture handling, threading, visual geoms, static-body fusion)
HARMLESS_COMPILER = ("meshdir", "texturedir", "assetdir", "strippath", "discardvisual",
                     "convexhull", "usethread", "fusestatic", "saveinertial", "alignfree",
                     "fitaabb", "exactmeshinertia", "inertiagrouprange", "angle",
                     "eulerseq", "inertiafromgeom", "autolimits")
REFUSED_IN_TREE = ("frame", "replicate", "attach", "composite", "flexcomp", "include")
WORLD = "world"
SITE = "site:"


@dataclass
class MjcfJoint:
    """A hinge or slide joint as read (frames resolved, angles in radians)."""

    name: str
    kind: str  # hinge, slide
    body: str
    node: ET.Element
    attrs: dict
    axis: Vector3
    lower: float
    upper: float
    limited: bool


@dataclass(frozen=True)
class MjcfChain(UrdfChain):
    """The arm read from an MJCF, and its ``<option gravity>`` (m/s², base frame)."""

    gravity: Vector3 = (0.0, 0.0, -9.81)


@dataclass
class _Actuator:
    name: str
    tag: str
    attrs: dict
    torque_per_volt: float | None = None  # a torque source: gear x gain
    gear: float = 1.0
    armature: float = 0.0  # MuJoCo adds gear² x these to the joint's
    damping: float = 0.0
    delay: float = 0.0
    ctrlrange: tuple | None = None
    forcerange: tuple | None = None
    why: str = ""  # a servo or other: what it is


class _Mjcf(_Urdf):
    """Element lookups that fail with a DescriptionError naming the element."""

    def known(self, node: ET.Element, key: str, where: str) -> None:
        """Refuse an attribute MuJoCo does not accept on the element (mjcf_schema)."""
        unknown = sorted(set(node.attrib) - SCHEMA[key])
        if unknown:
            raise self.fail(f"{where} {unknown[0]}", f"is no attribute of <{node.tag}> "
                            "(MuJoCo's schema): refused rather than read past")

    def floats(self, text: str | None, element: str, most: int, default: tuple) -> tuple:
        """1 to ``most`` numbers (MuJoCo's vector attributes may be given short)."""
        if text is None:
            return default
        words = [w for w in text.split() if w]
        if not 1 <= len(words) <= most:
            raise self.fail(element, f"must be 1 to {most} numbers, got {text!r}")
        return self.numbers(text, len(words), element)

    def flag(self, text: str | None, element: str, default: str,
             options=("true", "false")) -> str:
        if text is None:
            return default
        if text not in options:
            raise self.fail(element, f"must be one of {', '.join(options)}, got {text!r}")
        return text


def _inverse(t: Transform) -> Transform:
    rt = transpose(t.rotation)
    return Transform(rt, tuple(-v for v in Transform(rt).point(t.translation)))


def _normalized(mj: _Mjcf, v: tuple, element: str) -> tuple:
    norm = math.sqrt(sum(x * x for x in v))
    if not norm > 0.0:
        raise mj.fail(element, f"must not be the zero vector, got {v}")
    return tuple(x / norm for x in v) if abs(norm - 1.0) > 1e-12 else tuple(v)


def _quat_matrix(q: tuple) -> Matrix3:
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class _Model:
    """The parsed file: compiler settings, default classes, the body tree, actuators."""

    def __init__(self, path: Path, raw: bytes):
        self.mj = mj = _Mjcf(path)
        self.notices: list[str] = []
        try:
            root = ET.fromstring(raw)
        except ET.ParseError as exc:
            raise mj.fail("<file>", f"is not valid XML ({exc})") from None
        if root.tag != "mujoco":
            raise mj.fail("<file>", f"the root element must be <mujoco>, got <{root.tag}>")
        self.root = root
        for node, allowed in ((root, {"model"}), *((n, {"class"}) for n in root.iter("default")),
                              *((n, set()) for n in root.iter("worldbody"))):
            unknown = sorted(set(node.attrib) - allowed)
            if unknown:
                raise mj.fail(f"<{node.tag} {unknown[0]}>", f"is no attribute of <{node.tag}> "
                              "(MuJoCo's schema): refused rather than read past")
        for node in root.iter("include"):
            raise mj.fail(f"<include file={node.get('file')!r}>", "is not supported: give "
                          "one self-contained MJCF file (MuJoCo's compiled model can be "
                          "saved as one with mujoco.mj_saveLastXML)")
        self._compiler(root)
        self._gravity(root)
        self.classes: dict[str, dict[str, dict]] = {}
        for node in root.findall("default"):
            self._defaults(node, {}, top=True)
        if "main" not in self.classes:
            self.classes["main"] = {}
        self.bodies: dict[str, ET.Element] = {}  # key -> element
        self.body_class: dict[str, str] = {}
        self.parent: dict[str, str] = {}
        self.frames: dict[str, Transform] = {}  # body frame in the parent body frame
        self.exact: dict[str, tuple | None] = {}  # (xyz, rpy) as written, when they are
        self.joint_of: dict[str, MjcfJoint | None] = {}
        self.sites: dict[str, tuple[str, Transform, tuple | None]] = {}  # key -> (body, ...)
        self.site_names: set[str] = set()
        self.order: list[str] = []
        self.joints: dict[str, MjcfJoint] = {}
        world = root.find("worldbody")
        if world is None:
            raise mj.fail("<mujoco>", "has no <worldbody>")
        self.bodies[WORLD] = world
        self.body_class[WORLD] = "main"
        self.joint_of[WORLD] = None
        self._children(world, WORLD, "main", 0)
        self.actuators = self._actuators(root)

    # -- compiler, option, defaults ---------------------------------------------------

    def _compiler(self, root):
        mj, settings = self.mj, {}
        for node in root.findall("compiler"):
            settings.update(node.attrib)
        for key, value in settings.items():
            where = f"<compiler {key}>"
            if key == "coordinate":
                raise mj.fail(where, "is not supported (removed from MuJoCo; frames are "
                              "local)")
            if key in ("boundmass", "boundinertia"):
                (v,) = mj.numbers(value, 1, where)
                if v != 0.0:
                    raise mj.fail(where, f"changes the file's masses/inertias (MuJoCo raises "
                                  f"them to {v!r}): cannot be honoured; remove it")
            elif key == "settotalmass":
                (v,) = mj.numbers(value, 1, where)
                if v > 0.0:
                    raise mj.fail(where, "rescales the file's masses: cannot be honoured; "
                                  "remove it")
            elif key == "balanceinertia":
                if mj.flag(value, where, "false") == "true":
                    raise mj.fail(where, "changes the file's inertias: cannot be "
                                  "honoured; remove it")
            elif key not in HARMLESS_COMPILER:
                raise mj.fail(where, "is an unknown compiler setting here: refused rather "
                              "than guessed")
        unit = mj.flag(settings.get("angle"), "<compiler angle>", "degree",
                       ("degree", "radian"))
        self.angle = math.pi / 180.0 if unit == "degree" else 1.0
        self.angle_unit = unit
        seq = settings.get("eulerseq", "xyz")
        if len(seq) != 3 or not set(seq) <= set("xyzXYZ"):
            raise mj.fail("<compiler eulerseq>", f"must be three of x y z X Y Z, got {seq!r}")
        self.eulerseq = seq
        self.inertiafromgeom = mj.flag(settings.get("inertiafromgeom"),
                                       "<compiler inertiafromgeom>", "auto",
                                       ("true", "false", "auto"))
        self.autolimits = mj.flag(settings.get("autolimits"), "<compiler autolimits>",
                                  "true") == "true"
        group = mj.numbers(settings.get("inertiagrouprange"), 2,
                           "<compiler inertiagrouprange>", (0.0, 5.0))
        self.inertia_groups = group

    def _gravity(self, root):
        gravity = (0.0, 0.0, -9.81)
        for node in root.findall("option"):
            gravity = self.mj.numbers(node.get("gravity"), 3, "<option gravity>", gravity)
            flag = node.find("flag")
            if flag is not None and flag.get("gravity") == "disable":
                gravity = (0.0, 0.0, 0.0)
        self.gravity = tuple(gravity)

    def _defaults(self, node, inherited: dict, top: bool = False):
        name = node.get("class", "main" if top else None)
        if name is None:
            raise self.mj.fail("<default>", "a nested <default> needs a class attribute")
        if name in self.classes:
            raise self.mj.fail(f"<default class={name!r}>", "defined twice")
        own = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in node:
            if f"default/{child.tag}" in SCHEMA:
                self.mj.known(child, f"default/{child.tag}",
                              f"<default class={name!r}><{child.tag}>")
            if child.tag in ("joint", "geom", "site"):
                own[child.tag] = {**own.get(child.tag, {}), **child.attrib}
            elif child.tag in ACTUATOR_TAGS:
                own["actuator"] = {**own.get("actuator", {}), **child.attrib,
                                   "(tag)": child.tag}
        self.classes[name] = own
        for child in node.findall("default"):
            self._defaults(child, own)

    def attrs(self, node: ET.Element, tag: str, inherited_class: str) -> dict:
        """The element's attributes over its class's defaults."""
        name = node.get("class", inherited_class)
        if name not in self.classes:
            raise self.mj.fail(f"<{node.tag} class={name!r}>", "names no <default> class")
        return {**self.classes[name].get(tag, {}), **node.attrib}

    # -- frames -----------------------------------------------------------------------

    def frame(self, attrs: dict, where: str) -> tuple[Transform, tuple | None]:
        """(the frame of pos + orientation, (xyz, rpy) exactly as written or None)."""
        mj = self.mj
        pos = mj.numbers(attrs.get("pos"), 3, f"{where} pos", (0.0, 0.0, 0.0))
        given = [k for k in ORIENTATIONS if k in attrs]
        if len(given) > 1:
            raise mj.fail(where, f"gives its orientation twice ({', '.join(given)}): one of "
                          f"{', '.join(ORIENTATIONS)}")
        rpy = None
        if not given:
            rot, rpy = Transform().rotation, (0.0, 0.0, 0.0)
        elif given[0] == "quat":
            q = mj.numbers(attrs["quat"], 4, f"{where} quat")
            rot = _quat_matrix(_normalized(mj, q, f"{where} quat"))
        elif given[0] == "axisangle":
            v = mj.numbers(attrs["axisangle"], 4, f"{where} axisangle")
            axis = _normalized(mj, v[:3], f"{where} axisangle (axis)")
            rot = axis_rotation(axis, v[3] * self.angle)
        elif given[0] == "euler":
            angles = [a * self.angle for a in mj.numbers(attrs["euler"], 3, f"{where} euler")]
            rot = Transform().rotation
            for letter, a in zip(self.eulerseq, angles):
                r = {"x": rot_x, "y": rot_y, "z": rot_z}[letter.lower()](a)
                rot = matmul(rot, r) if letter.islower() else matmul(r, rot)
            if self.eulerseq == "XYZ":
                rpy = tuple(angles)
        elif given[0] == "xyaxes":
            v = mj.numbers(attrs["xyaxes"], 6, f"{where} xyaxes")
            x = _normalized(mj, v[:3], f"{where} xyaxes (x)")
            dot = sum(a * b for a, b in zip(x, v[3:]))
            y = _normalized(mj, tuple(b - dot * a for a, b in zip(x, v[3:])),
                            f"{where} xyaxes (y, orthogonal to x)")
            z = _cross(x, y)
            rot = tuple(tuple(col[r] for col in (x, y, z)) for r in range(3))
        else:
            z = _normalized(mj, mj.numbers(attrs["zaxis"], 3, f"{where} zaxis"),
                            f"{where} zaxis")
            axis = _cross((0.0, 0.0, 1.0), z)
            s = math.sqrt(sum(a * a for a in axis))
            if s < 1e-14:
                rot = Transform().rotation if z[2] > 0 else rot_x(math.pi)
            else:
                rot = axis_rotation(tuple(a / s for a in axis), math.atan2(s, z[2]))
        t = Transform(rot, tuple(float(v) for v in pos))
        return t, ((tuple(pos), rpy) if rpy is not None else None)

    # -- the body tree ----------------------------------------------------------------

    def _children(self, node: ET.Element, parent: str, cls: str, depth: int):
        if depth > MAX_DEPTH:
            raise self.mj.fail(f"body {parent!r}", f"is nested more than {MAX_DEPTH} deep")
        for child in node:
            if child.tag in REFUSED_IN_TREE:
                raise self.mj.fail(f"<{child.tag}> in {self.label(parent)}", "is not "
                                   "supported: write the bodies out (MuJoCo's compiled model "
                                   "can be saved as one file with mujoco.mj_saveLastXML)")
            if child.tag == "site":
                self._site(child, parent, cls)
            elif child.tag == "geom" and parent == WORLD:
                self.mj.known(child, "geom", f"{self.label(parent)} <geom>")
            elif child.tag == "body":
                self._body(child, parent, cls, depth)

    def label(self, key: str) -> str:
        if key.startswith(SITE):
            return f"site {key[len(SITE):]!r}"
        return "the world body" if key == WORLD else f"body {key!r}"

    def _name(self, node, tag: str, taken, fallback: str) -> str:
        name = node.get("name")
        if name is None:
            return fallback
        if not name.strip() or not name.isascii() or not name.isprintable():
            raise self.mj.fail(f"<{tag} name={name!r}>", "must be printable ASCII, not blank")
        if name in taken:
            raise self.mj.fail(f"{tag} {name!r}", "defined twice")
        return name

    def _site(self, node, body: str, cls: str):
        n = len(self.sites)
        name = self._name(node, "site", self.site_names, f"#{n}")
        self.site_names.add(name)
        self.mj.known(node, "site", f"site {name!r}")
        attrs = self.attrs(node, "site", cls)
        frame, exact = self.frame(attrs, f"site {name!r}")
        key = SITE + name
        self.sites[key] = (body, frame, exact)
        self.order.append(key)

    def _body(self, node, parent: str, cls: str, depth: int):
        name = self._name(node, "body", self.bodies, f"#{len(self.bodies)}")
        if name == WORLD:
            raise self.mj.fail("body 'world'", "the name is MuJoCo's world body's")
        if len(self.bodies) >= MAX_LINKS:
            raise self.mj.fail("<worldbody>", f"has more than {MAX_LINKS} bodies (the limit "
                               "for an MJCF here)")
        own_cls = node.get("childclass", cls)
        if own_cls not in self.classes:
            raise self.mj.fail(f"body {name!r} childclass", f"names no <default> class: "
                               f"{own_cls!r}")
        where = f"body {name!r}"
        self.mj.known(node, "body", where)
        for child in node:
            if child.tag in ("inertial", "geom", "joint", "freejoint"):
                label = child.get("name")
                self.mj.known(child, child.tag, f"{where} <{child.tag}"
                              + (f" name={label!r}>" if label else ">"))
        joints = [c for c in node if c.tag in ("joint", "freejoint")]
        kinds = []
        for j in joints:
            kind = "free" if j.tag == "freejoint" else self.attrs(j, "joint", own_cls).get(
                "type", "hinge")
            kinds.append(kind)
        if "free" in kinds and parent == WORLD and len(joints) == 1:
            self.notices.append(f"skipped {where}: a free body at the top of the tree (a "
                                "separate object, not part of the arm)")
            return
        for j, kind in zip(joints, kinds):
            jname = j.get("name") or f"of {where}"
            if kind in ("free", "ball"):
                raise self.mj.fail(f"joint {jname!r} type={kind!r}", f"in {where}: a {kind} "
                                   "joint has no single coordinate: the arm's joints are "
                                   "hinge and slide (a free body is read only at the top of "
                                   "the tree, where it is skipped)")
            if kind not in ("hinge", "slide"):
                raise self.mj.fail(f"joint {jname!r} type={kind!r}", "unknown joint type "
                                   "(supported: hinge, slide)")
        if len(joints) > 1:
            names = ", ".join(repr(j.get("name")) for j in joints)
            raise self.mj.fail(where, f"has {len(joints)} joints ({names}): one joint per "
                               "body is supported; put each joint on a body of its own")
        self.bodies[name] = node
        self.body_class[name] = own_cls
        self.parent[name] = parent
        self.order.append(name)
        self.frames[name], self.exact[name] = self.frame(node.attrib, where)
        self.joint_of[name] = (self._joint(joints[0], name, own_cls, kinds[0]) if joints
                               else None)
        self._children(node, name, own_cls, depth + 1)

    def _joint(self, node, body: str, cls: str, kind: str) -> MjcfJoint:
        mj = self.mj
        name = self._name(node, "joint", self.joints, f"#{len(self.joints)}")
        attrs = self.attrs(node, "joint", cls)
        where = f"joint {name!r}"
        axis = _normalized(mj, mj.numbers(attrs.get("axis"), 3, f"{where} axis",
                                          (0.0, 0.0, 1.0)), f"{where} axis")
        scale = self.angle if kind == "hinge" else 1.0
        limited = mj.flag(attrs.get("limited"), f"{where} limited", "auto",
                          ("true", "false", "auto"))
        has_range = "range" in attrs
        if limited == "auto":
            if not self.autolimits and has_range:
                raise mj.fail(f"{where} range", 'is given without limited="true" under '
                              '<compiler autolimits="false"> (MuJoCo refuses it)')
            limited = "true" if has_range and self.autolimits else "false"
        lower = upper = math.nan
        if limited == "true":
            if not has_range:
                raise mj.fail(f"{where} range", 'missing (limited="true" needs a range)')
            lower, upper = (v * scale for v in mj.numbers(attrs["range"], 2, f"{where} range"))
            if not lower < upper:
                raise mj.fail(f"{where} range", f"lower must be below upper, got "
                              f"{attrs['range']!r}")
        for key in ("armature", "damping", "frictionloss", "stiffness"):
            (v,) = mj.numbers(attrs.get(key), 1, f"{where} {key}", (0.0,))
            if v < 0.0:
                raise mj.fail(f"{where} {key}", f"must be >= 0, got {v!r}")
        joint = MjcfJoint(name, kind, body, node, attrs, axis, lower, upper,
                          limited == "true")
        self.joints[name] = joint
        return joint

    def link_frame(self, body: str) -> Transform:
        """The joint frame of ``body`` in its body frame, at the joint's ``pos``
        (identity without a joint): what the body holds is given in it."""
        joint = self.joint_of.get(body)
        if joint is None:
            return Transform()
        pos = self.mj.numbers(joint.attrs.get("pos"), 3, f"joint {joint.name!r} pos",
                              (0.0, 0.0, 0.0))
        return Transform(translation=tuple(float(v) for v in pos))

    def ref_motion(self, body: str) -> Transform:
        """The joint's motion by −``ref``: MuJoCo's body frame is as written at qpos =
        ref, so the joint's origin is turned back by it (and q is MuJoCo's qpos)."""
        joint = self.joint_of.get(body)
        if joint is None:
            return Transform()
        (ref,) = self.mj.numbers(joint.attrs.get("ref"), 1, f"joint {joint.name!r} ref",
                                 (0.0,))
        if ref == 0.0:
            return Transform()
        if joint.kind == "hinge":
            return Transform(rotation=axis_rotation(joint.axis, -ref * self.angle))
        return Transform(translation=tuple(-ref * a for a in joint.axis))

    # -- actuators --------------------------------------------------------------------

    def _actuators(self, root) -> dict[str, list[_Actuator]]:
        mj, out = self.mj, {}
        self.other_actuators: list[tuple[str, str, str]] = []  # (name, tag, target)
        for section in root.findall("actuator"):
            for k, node in enumerate(section):
                if node.tag not in ACTUATOR_TAGS:
                    continue
                name = node.get("name") or f"#{k}"
                where = f"<{node.tag} name={name!r}>"
                mj.known(node, node.tag, where)
                attrs = self.attrs(node, "actuator", "main")
                target = attrs.get("joint") or attrs.get("jointinparent")
                if target is None:
                    kind = next((t for t in ("tendon", "site", "body") if t in attrs), "?")
                    self.other_actuators.append((name, node.tag, f"{kind} "
                                                 f"{attrs.get(kind)!r}"))
                    continue
                if target not in self.joints:
                    raise mj.fail(f"{where} joint", f"names no hinge or slide joint of the "
                                  f"body tree: {target!r}")
                out.setdefault(target, []).append(self._actuator(node.tag, name, attrs,
                                                                 where))
        return out

    def _actuator(self, tag: str, name: str, attrs: dict, where: str) -> _Actuator:
        mj = self.mj
        act = _Actuator(name, tag, attrs)
        gear = mj.floats(attrs.get("gear"), f"{where} gear", 6, (1.0,))
        act.gear = gear[0]
        for key in ("armature", "damping", "delay"):
            (value,) = mj.numbers(attrs.get(key), 1, f"{where} {key}", (0.0,))
            if value < 0.0:
                raise mj.fail(f"{where} {key}", f"must be >= 0, got {value!r}")
            setattr(act, key, value)
        for key in ("ctrl", "force"):
            limited = mj.flag(attrs.get(f"{key}limited"), f"{where} {key}limited", "auto",
                              ("true", "false", "auto"))
            has = f"{key}range" in attrs
            if limited == "auto":
                limited = "true" if has and self.autolimits else "false"
            if limited == "true":
                bounds = mj.numbers(attrs.get(f"{key}range"), 2, f"{where} {key}range")
                setattr(act, f"{key}range", bounds)
        default_tag = attrs.get("(tag)", "general")
        if tag == "motor":
            gain = 1.0
        elif tag == "general" and default_tag in ("general", "motor"):
            dyn = attrs.get("dyntype", "none")
            gaintype = attrs.get("gaintype", "fixed")
            bias = attrs.get("biastype", "none")
            biasprm = mj.floats(attrs.get("biasprm"), f"{where} biasprm", 10, (0.0,))
            if dyn != "none" or gaintype != "fixed" or (bias != "none" and any(biasprm)):
                act.why = (f"a <general> with dyntype {dyn!r}, gaintype {gaintype!r}, "
                           f"biastype {bias!r} (a servo or filtered actuator, not a torque "
                           "source)")
                return act
            gain = mj.floats(attrs.get("gainprm"), f"{where} gainprm", 10, (1.0,))[0]
        else:
            kind = tag if tag != "general" else default_tag
            act.why = f"a <{kind}> actuator (a servo, not a torque source)"
            return act
        act.torque_per_volt = gear[0] * gain
        return act


class _MjcfImport(_Import):
    """The URDF reader's tree walks on an MJCF body tree (module docstring)."""

    ROOT_ELEMENT = "<worldbody>"
    MOVING_KINDS = "hinge or slide"
    NOUN = "body or site"
    TOOL_KEY = "tool_site or tool_body"

    def __init__(self, path: Path, raw: bytes, reader, lock: dict, angle: float):
        self.model = model = _Model(path, raw)
        self.urdf = model.mj
        self.links = {WORLD: model.bodies[WORLD]}
        joints = []
        for key in model.order:
            if key.startswith(SITE):
                body, frame, exact = model.sites[key]
                self.links[key] = None
                origin = _inverse(model.link_frame(body)) @ frame
                xyz, rpy = (exact if exact is not None and model.link_frame(body) == Transform()
                            else origin.xyz_rpy())
                joints.append(UrdfJoint(f"<{key}>", "fixed", body, key, tuple(xyz),
                                        tuple(rpy), None, None))
                continue
            self.links[key] = model.bodies[key]
            parent, joint = model.parent[key], model.joint_of[key]
            inner = model.link_frame(key) @ model.ref_motion(key)
            outer = _inverse(model.link_frame(parent))
            exact = model.exact[key]
            if (exact is not None and inner == Transform() and outer == Transform()):
                xyz, rpy = exact
            else:
                xyz, rpy = (outer @ model.frames[key] @ inner).xyz_rpy()
            if joint is None:
                kind, name, node = "fixed", f"<body {key}>", model.bodies[key]
            else:
                kind = ("prismatic" if joint.kind == "slide" else
                        "revolute" if joint.limited else "continuous")
                name, node = joint.name, joint.node
            joints.append(UrdfJoint(name, kind, parent, key, tuple(xyz), tuple(rpy), node,
                                    None))
        self.equalities = self._equalities(model)
        joints = [self._with_mimic(j) for j in joints]
        self.by_name = {j.name: j for j in joints}
        self.root = WORLD
        self.parent_of = {j.child: j for j in joints}
        self.children = {key: [] for key in self.links}
        for j in joints:
            self.children[j.parent].append(j)
        self.notices = list(model.notices)
        self.lock = {}
        self._read_locks(path, reader, lock, angle)

    def _read_locks(self, path, reader, lock, angle):
        from .urdf import MOVING

        for name, (where, value) in lock.items():
            joint = self.by_name.get(name)
            if joint is None or joint.type not in MOVING:
                moving = ", ".join(sorted(self.model.joints))
                raise reader.fail(where, f"names no hinge or slide joint of {path.name}: "
                                  f"{name!r} (joints: {moving})")
            if joint.type != "prismatic":
                value *= angle
            lower, upper = self.bounds(joint)
            if not lower <= value <= upper:
                raise reader.fail(where, f"lock value {value!r} is outside the limits "
                                  f"[{lower!r}, {upper!r}] of joint {name!r}")
            self.lock[name] = value

    def _equalities(self, model: _Model) -> list:
        """(element, kind, attrs) of each active equality; joint couplings become mimics."""
        mj, out = model.mj, []
        self.mimic: dict[str, tuple[str, float, float]] = {}
        for section in model.root.findall("equality"):
            for node in section:
                where = f"<equality><{node.tag}" + (f" name={node.get('name')!r}>"
                                                    if node.get("name") else ">")
                if f"equality/{node.tag}" in SCHEMA:
                    mj.known(node, f"equality/{node.tag}", where)
                if mj.flag(node.get("active"), f"{where} active", "true") == "false":
                    continue
                out.append((where, node.tag, node.attrib))
                if node.tag != "joint":
                    continue
                j1, j2 = node.get("joint1"), node.get("joint2")
                if j1 is None:
                    raise mj.fail(where, "needs a joint1 attribute")
                for j in (j1, j2):
                    if j is not None and j not in model.joints:
                        raise mj.fail(where, f"names no hinge or slide joint: {j!r}")
                if j2 is None:
                    continue
                default = (0.0, 1.0, 0.0, 0.0, 0.0)  # MuJoCo keeps the default's tail
                c = mj.floats(node.get("polycoef"), f"{where} polycoef", 5, default)
                c = c + default[len(c):]
                if any(c[2:5]):
                    raise mj.fail(f"{where} polycoef", "a nonlinear coupling is not "
                                  "supported (only q1 = c0 + c1 q2)")
                refs = []
                for j in (j1, j2):
                    (ref,) = mj.numbers(model.joints[j].attrs.get("ref"), 1,
                                        f"joint {j!r} ref", (0.0,))
                    refs.append(ref * (model.angle if model.joints[j].kind == "hinge"
                                       else 1.0))
                self.mimic[j1] = (j2, c[1], refs[0] + c[0] - c[1] * refs[1])
        return out

    def _with_mimic(self, joint: UrdfJoint) -> UrdfJoint:
        if joint.name not in self.mimic:
            return joint
        return UrdfJoint(joint.name, joint.type, joint.parent, joint.child, joint.xyz,
                         joint.rpy, joint.node, self.mimic[joint.name])

    # -- what the tree walks read -----------------------------------------------------

    def label(self, link: str) -> str:
        return self.model.label(link)

    def short(self, link: str) -> str:
        return link[len(SITE):] if link.startswith(SITE) else link

    def tool_hint(self, link: str) -> str:
        if link.startswith(SITE):
            return f"robot.tool_site = {link[len(SITE):]!r}"
        return f"robot.tool_body = {link!r}"

    def axis(self, joint: UrdfJoint) -> Vector3:
        info = self.model.joints.get(joint.name)
        return info.axis if info is not None else (1.0, 0.0, 0.0)

    def bounds(self, joint: UrdfJoint) -> tuple[float, float]:
        info = self.model.joints.get(joint.name)
        if info is None or not info.limited:
            return -math.inf, math.inf
        return info.lower, info.upper

    def mass(self, link: str) -> float:
        node = self.links.get(link)
        inertial = node.find("inertial") if node is not None and link != WORLD else None
        if inertial is None:
            return 0.0
        (value,) = self.urdf.numbers(inertial.get("mass"), 1,
                                     f"{self.label(link)} <inertial mass>", (0.0,))
        return max(value, 0.0)

    def body(self, link: str, notices: list):
        if link == WORLD or link.startswith(SITE):
            return None
        model, mj = self.model, self.urdf
        node, where = self.links[link], self.label(link)
        inertial = node.find("inertial")
        massive = self._massive_geoms(link)
        if model.inertiafromgeom == "true" and massive:
            raise mj.fail(f"{where} <geom>", 'with <compiler inertiafromgeom="true"> MuJoCo '
                          "computes the body's inertia from its geoms, which is not done "
                          'here: give <inertial> and set inertiafromgeom="false"')
        if inertial is None or model.inertiafromgeom == "true":
            if massive and model.inertiafromgeom == "auto":
                raise mj.fail(f"{where} <inertial>", "missing, and its geoms "
                              f"({', '.join(massive)}) would give it mass (MuJoCo's "
                              "inertiafromgeom): not computed here; give the body an "
                              '<inertial>, or mass="0" on its geoms')
            return None
        return self._inertial(link, inertial, notices)

    def _massive_geoms(self, link: str) -> list[str]:
        model, mj, out = self.model, self.urdf, []
        cls = model.body_class[link]
        for k, geom in enumerate(self.links[link].findall("geom")):
            attrs = model.attrs(geom, "geom", cls)
            label = repr(geom.get("name") or f"#{k}")
            (group,) = mj.numbers(attrs.get("group"), 1, f"geom {label} group", (0.0,))
            low, high = model.inertia_groups
            if not low <= group <= high:
                continue
            if "mass" in attrs:
                (m,) = mj.numbers(attrs["mass"], 1, f"geom {label} mass")
                if m != 0.0:
                    out.append(label)
                continue
            (density,) = mj.numbers(attrs.get("density"), 1, f"geom {label} density",
                                    (1000.0,))
            if density != 0.0:
                out.append(label)
        return out

    def _inertial(self, link: str, node: ET.Element, notices: list):
        model, mj = self.model, self.urdf
        where = f"{self.label(link)} <inertial"
        (mass,) = mj.numbers(node.get("mass"), 1, f"{where} mass>")
        if mass < 0.0:
            raise mj.fail(f"{where} mass>", f"must be >= 0, got {mass!r}")
        if "fullinertia" in node.attrib:
            if "diaginertia" in node.attrib or any(k in node.attrib for k in ORIENTATIONS):
                raise mj.fail(f"{where} fullinertia>", "with diaginertia or an orientation: "
                              "give one of fullinertia, or diaginertia with its frame")
            ixx, iyy, izz, ixy, ixz, iyz = mj.numbers(node.get("fullinertia"), 6,
                                                      f"{where} fullinertia>")
            tensor = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        else:
            d = mj.numbers(node.get("diaginertia"), 3, f"{where} diaginertia>")
            tensor = ((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2]))
        if not is_semidefinite(tensor):
            raise mj.fail(f"{where}>", "inertia about the COM must be positive "
                          f"semi-definite (no negative principal moment), got {tensor}")
        if violates_triangle_inequality(tensor):
            notices.append(f"warning: {where}>: principal moments violate the triangle "
                           "inequality (I1 + I2 >= I3): no rigid body has this inertia")
        frame, _ = model.frame(node.attrib, where + ">")
        frame = _inverse(model.link_frame(link)) @ frame
        return mass, frame.translation, frame.rotate_inertia(tensor)

    # -- the constraints the arm must be free of --------------------------------------

    def carried_by(self, link: str, arm: set) -> str | None:
        """The arm joint nearest above ``link`` (None: the base holds it)."""
        while link in self.parent_of:
            joint = self.parent_of[link]
            if joint.name in arm:
                return joint.name
            link = joint.parent
        return None

    def check_constraints(self, arm: set) -> None:
        model, mj = self.model, self.urdf
        for name in sorted(arm):
            joint = model.joints[name]
            where = f"joint {name!r}"
            (stiffness,) = mj.numbers(joint.attrs.get("stiffness"), 1, f"{where} stiffness",
                                      (0.0,))
            if stiffness != 0.0:
                raise mj.fail(f"{where} stiffness", f"is {stiffness!r}: a joint spring is not "
                              "in the model (1) of the scheme; remove it or lock the joint")
            damper = mj.floats(joint.attrs.get("springdamper"), f"{where} springdamper", 2,
                               (0.0, 0.0))
            if any(damper):
                raise mj.fail(f"{where} springdamper", "a joint spring is not in the model "
                              "(1) of the scheme")
            if joint.attrs.get("actuatorgravcomp") == "true":
                raise mj.fail(f"{where} actuatorgravcomp", "MuJoCo's gravity compensation "
                              "through the actuator changes the plant: not supported")
            acts = model.actuators.get(name, [])
            for act in acts:
                if act.delay > 0.0:
                    raise mj.fail(f"<{act.tag} name={act.name!r}> delay", "an input delay is "
                                  "not in the plant: remove it")
            if len(acts) > 1:
                raise mj.fail(f"{where}", f"is driven by {len(acts)} actuators "
                              f"({', '.join(a.name for a in acts)}): one per arm joint")
        for key, node in self.links.items():
            if key == WORLD or node is None or self.carried_by(key, arm) is None:
                continue
            (g,) = mj.numbers(node.get("gravcomp"), 1, f"{self.label(key)} gravcomp", (0.0,))
            if g != 0.0:
                raise mj.fail(f"{self.label(key)} gravcomp", "MuJoCo's gravity compensation "
                              "changes the plant: not supported on a body the arm carries")
        for where, kind, attrs in self.equalities:
            if kind == "joint":
                touched = [j for j in (attrs.get("joint1"), attrs.get("joint2")) if j in arm]
                if touched:
                    raise mj.fail(where, f"couples arm joint {touched[0]!r}: an equality "
                                  "constraint takes away its coordinate; lock it "
                                  "(robot.lock) or end the arm before it")
                if attrs.get("joint2") is None:
                    self.notices.append(f"ignored {where}: it holds off-arm joint "
                                        f"{attrs.get('joint1')!r}, which is locked anyway")
            elif kind in ("weld", "connect"):
                ends = [attrs.get(k) for k in ("body1", "body2", "site1", "site2")
                        if attrs.get(k)]
                keys = [e if e in self.links else SITE + e for e in ends]
                groups = {self.carried_by(k, arm) for k in keys if k in self.links}
                if len(ends) < 2:
                    groups.add(None)
                if any(g is not None for g in groups) and len(groups) > 1:
                    raise mj.fail(where, f"ties {', '.join(ends)} across the arm's links (a "
                                  "closed chain): not supported")
                if any(g is not None for g in groups):
                    self.notices.append(f"ignored {where}: both ends are rigid with one arm "
                                        "link")
            elif kind == "tendon":
                for key in ("tendon1", "tendon2"):
                    if attrs.get(key) and self._tendon_joints(attrs[key]) & arm:
                        raise mj.fail(where, f"couples arm joints through tendon "
                                      f"{attrs[key]!r}: not supported")
            else:
                raise mj.fail(where, "is an equality constraint not supported here")
        for section in model.root.findall("tendon"):
            for node in section:
                name = node.get("name") or "(unnamed)"
                touched = self._joints_of(node) & arm
                sites = {SITE + s.get("site", "") for s in node.findall("site")}
                carried = [s for s in sites if s in self.links
                           and self.carried_by(s, arm) is not None]
                if touched or carried:
                    raise mj.fail(f"<tendon><{node.tag} name={name!r}>", "runs over the arm "
                                  "(its joints or bodies): a tendon is not in the model (1) "
                                  "of the scheme")
        for name, tag, target in model.other_actuators:
            kind, _, value = target.partition(" ")
            value = value.strip("'")
            if kind == "tendon" and self._tendon_joints(value) & arm:
                raise mj.fail(f"<{tag} name={name!r}>", f"drives arm joints through {target}: "
                              "an arm joint's actuator must act on the joint")
            if kind in ("site", "body"):
                key = SITE + value if kind == "site" else value
                if key in self.links and self.carried_by(key, arm) is not None:
                    raise mj.fail(f"<{tag} name={name!r}>", f"acts through {target}, which "
                                  "the arm carries: an arm joint's actuator must act on the "
                                  "joint")
            self.notices.append(f"ignored actuator {name!r} (<{tag}> on {target}, off the "
                                "arm)")
        for joint, acts in sorted(model.actuators.items()):
            if joint not in arm:
                for act in acts:
                    self.notices.append(f"ignored actuator {act.name!r} (<{act.tag}> on "
                                        f"joint {joint!r}, off the arm, which is locked)")

    def _joints_of(self, tendon: ET.Element) -> set:
        return {j.get("joint") for j in tendon.findall("joint")}

    def _tendon_joints(self, name: str) -> set:
        for section in self.model.root.findall("tendon"):
            for node in section:
                if node.get("name") == name:
                    return self._joints_of(node)
        raise self.urdf.fail(f"tendon {name!r}", "names no tendon of the file")


def robot_name(path: Path, raw: bytes) -> str:
    """The ``<mujoco model>`` attribute (empty when missing)."""
    mj = _Mjcf(path)
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise mj.fail("<file>", f"is not valid XML ({exc})") from None
    return root.get("model") or ""


def mjcf_chain(path: Path, tool: tuple[str, str] | None, overrides: dict, reader,
               raw: bytes, lock: dict | None = None, angle: float = 1.0) -> MjcfChain:
    """The arm of the MJCF ``raw`` (read from ``path``).

    ``tool``: (field, key) of ``robot.tool_site`` (key ``site:<name>``) or
    ``robot.tool_body``; ``overrides``, ``lock``, ``angle``: as for
    :func:`derive.urdf.urdf_chain`.
    """
    imp = _MjcfImport(path, raw, reader, lock or {}, angle)
    if tool is None:
        tool_key = imp.choose_tool()
    else:
        where, tool_key = tool
        if tool_key not in imp.links or tool_key == WORLD:
            kind = "site" if tool_key.startswith(SITE) else "body"
            raise reader.fail(where, f"names no {kind} of {path.name}: "
                              f"{imp.short(tool_key)!r}")
    path_joints = imp.path_to(tool_key)
    arm = [j for j in path_joints if imp.free(j)]
    if not arm:
        raise reader.fail(tool[0] if tool else "robot", f"no hinge or slide joint between "
                          f"the world and {imp.label(tool_key)}")
    arm_names = {j.name for j in arm}
    for joint in arm:
        if joint.name.startswith("#"):
            raise imp.urdf.fail(f"<joint> of {imp.label(joint.child)}", "an arm joint needs "
                                "a name (it names the joint in the generated code)")
    imp.check_constraints(arm_names)
    _check_arm(imp, arm, overrides, reader, path)

    locked: dict[str, tuple[float, str]] = {}
    offsets, offset = {}, Transform()
    for joint in path_joints:
        if joint.name in arm_names:
            offsets[joint.name] = offset
            offset = Transform()
        else:
            offset = offset @ imp.transform(joint, arm_names, locked)
    out = []
    for joint in arm:
        bodies: list = []
        imp.rigid_group(joint.child, Transform(), arm_names, locked, bodies)
        # one body is kept as written (combining divides m c by m: crumbs)
        mass, com, inertia = bodies[0] if len(bodies) == 1 else combine_bodies(bodies)
        fixed = offsets[joint.name]
        xyz, rpy = ((joint.xyz, joint.rpy) if fixed == Transform()
                    else (fixed @ joint.origin).xyz_rpy())
        out.append(Joint(name=joint.name, type=joint.type, origin_xyz=tuple(xyz),
                         origin_rpy=tuple(rpy), axis=imp.axis(joint), mass=mass, com=com,
                         inertia=inertia,
                         **_limits(imp, joint, overrides.get(joint.name), reader, angle)))
    _lock_the_rest(imp, arm_names, locked)
    xyz, rpy = offset.xyz_rpy()
    return MjcfChain(tuple(out), xyz, rpy, tool_key,
                     tuple((name, locked[name][0]) for name in sorted(locked)),
                     tuple(imp.notices), imp.model.gravity)


@dataclass
class _JointSite:
    """Where a joint's numbers come from: its MJCF element, its TOML table (if any) and
    how a message points at them."""

    imp: _MjcfImport
    joint: UrdfJoint
    info: MjcfJoint
    table: dict
    at: str        # "joints[i]": the TOML table's name in messages
    where: str     # "joint 'name'": the MJCF element's
    example: str   # where a user would give a missing number
    reader: object


def _limits(imp: _MjcfImport, joint: UrdfJoint, override, reader, angle: float) -> dict:
    """Limits, friction and actuator data of an arm joint: the TOML's values first, then
    the MJCF's, then the defaults (each default named in the joint's sources)."""
    index, table = override if override is not None else (None, {})
    site = _JointSite(imp, joint, imp.model.joints[joint.name], table, f"joints[{index}]",
                      f"joint {joint.name!r}",
                      f"[[joints]] name = \"{joint.name}\"" if index is None
                      else f"its table joints[{index}]", reader)
    prismatic = joint.type == "prismatic"
    sources: list = []
    lower, upper, velocity = _range_and_speed(site, 1.0 if prismatic else angle, sources)
    acts = imp.model.actuators.get(joint.name, [])
    act = acts[0] if acts else None
    values = _passive(site, act)
    if "encoder_counts" in table:
        counts = reader.counts(table["encoder_counts"], f"{site.at}.encoder_counts",
                               not prismatic)
    else:
        counts = DEFAULT_LINEAR_ENCODER_COUNTS if prismatic else DEFAULT_ENCODER_COUNTS
        sources.append(("encoder_counts", ENCODER_ASSUMPTION))
    torque_per_volt, voltage = _actuation(site, act, sources)
    if override is not None:
        given = reader.sources(table.get("sources", {}), f"{site.at}.sources", SOURCE_FIELDS)
        sources = [s for s in sources if s[0] not in dict(given) and s[0] not in table]
        sources += list(given)
    return dict(lower=lower, upper=upper, velocity_limit=velocity,
                torque_per_volt=torque_per_volt, voltage_limit=voltage,
                encoder_counts=counts, sources=tuple(sorted(sources)), **values)


def _range_and_speed(site: _JointSite, scale: float, sources: list
                     ) -> tuple[float, float, float]:
    """(lower, upper, velocity limit): the TOML's, else the MJCF's range (a hinge
    without one is unlimited, a slide needs one), else the stated default speed."""
    table, reader, at, info = site.table, site.reader, site.at, site.info
    prismatic = site.joint.type == "prismatic"
    if "limits" in table:
        lower, upper = (v * scale for v in reader.vector(table["limits"], f"{at}.limits", 2))
        if not lower < upper:
            raise reader.fail(f"{at}.limits", f"lower limit must be below upper, got "
                              f"{table['limits']}")
    elif info.limited:
        lower, upper = info.lower, info.upper
    elif prismatic:
        raise site.imp.urdf.fail(f"{site.where} range", "missing: a slide joint needs limits "
                                 "(give range and limited=\"true\", or limits = [lower, "
                                 f"upper] in {site.example} of a TOML wrapper)")
    else:
        lower, upper = -math.inf, math.inf
    if "velocity_limit" in table:
        velocity = reader.number(table["velocity_limit"], f"{at}.velocity_limit",
                                 positive=True) * scale
    else:
        velocity = DEFAULT_VELOCITY["prismatic" if prismatic else "revolute"]
        sources.append(("velocity_limit", VELOCITY_ASSUMPTION))
    return lower, upper, velocity


def _passive(site: _JointSite, act: _Actuator | None) -> dict:
    """Rotor inertia, viscous and Coulomb friction: the TOML's, else the joint's
    armature, damping and frictionloss, plus an actuator's own armature and damping
    through its gear (gear² × each, as MuJoCo adds them)."""
    values = {}
    for key, attr in (("rotor_inertia", "armature"), ("viscous_friction", "damping"),
                      ("coulomb_friction", "frictionloss")):
        if key in site.table:
            values[key] = site.reader.number(site.table[key], f"{site.at}.{key}",
                                             nonnegative=True)
        else:
            (values[key],) = site.imp.urdf.numbers(site.info.attrs.get(attr), 1,
                                                   f"{site.where} {attr}", (0.0,))
            if act is not None and attr != "frictionloss" and getattr(act, attr):
                values[key] += act.gear ** 2 * getattr(act, attr)
    return values


def _actuation(site: _JointSite, act: _Actuator | None, sources: list
               ) -> tuple[float, float]:
    """(torque per volt, voltage limit): the TOML's, else a torque actuator's gear × gain
    and symmetric ctrlrange, else an effort bound over the default amplifier limit."""
    mj, table, reader, at, example = site.imp.urdf, site.table, site.reader, site.at, \
        site.example
    torque_source = act is not None and act.torque_per_volt is not None
    if act is not None and not torque_source:
        site.imp.notices.append(f"actuator {act.name!r} on joint {site.joint.name!r}: "
                                f"ignored, {act.why}; the plant's input is a torque")
    voltage = None
    if "voltage_limit" in table:
        voltage = reader.number(table["voltage_limit"], f"{at}.voltage_limit", positive=True)
    elif torque_source and act.ctrlrange is not None:
        low, high = act.ctrlrange
        if not (high > 0.0 and low == -high):
            raise mj.fail(f"<{act.tag} name={act.name!r}> ctrlrange", f"must be symmetric "
                          f"about 0 (the amplifier's +-u_max), got {low!r} {high!r}; or give "
                          f"voltage_limit in {example}")
        voltage = high
    if "torque_per_volt" in table:
        torque_per_volt = reader.number(table["torque_per_volt"], f"{at}.torque_per_volt",
                                        positive=True)
    elif torque_source:
        torque_per_volt = act.torque_per_volt
        if not torque_per_volt > 0.0:
            raise mj.fail(f"<{act.tag} name={act.name!r}> gear", f"gear x gain must be > 0 "
                          f"(the torque per volt), got {torque_per_volt!r}")
        if voltage is None:
            effort = _effort(mj, act, site.info)
            if effort is None:
                raise mj.fail(f"<{act.tag} name={act.name!r}>", "has no ctrlrange (nor "
                              "forcerange): the amplifier's limit is needed; give "
                              f"ctrlrange, or voltage_limit in {example}")
            voltage = effort / torque_per_volt
    else:
        effort = _effort(mj, act, site.info)
        if effort is None:
            what = (f"its actuator {act.name!r} is {act.why}" if act is not None else
                    "no actuator drives it")
            raise mj.fail(site.where, f"{what}, and neither a forcerange nor "
                          "actuatorfrcrange gives its effort: give torque_per_volt (and "
                          f"voltage_limit) in {example}, or drive it with a <motor>")
        if voltage is None:
            voltage = DEFAULT_VOLTAGE_LIMIT
        torque_per_volt = effort / voltage
        sources.append(("torque_per_volt", f"default: the MJCF's effort {effort:g} over "
                                           f"+-{voltage:g} V"))
    if "voltage_limit" not in table and not (torque_source and act.ctrlrange is not None):
        sources.append(("voltage_limit", "default (MJCF has no amplifier limit here)"))
    if torque_source and act.forcerange is not None and "torque_per_volt" not in table:
        bound = min(abs(v) for v in act.forcerange)
        if bound < torque_per_volt * voltage * (1 - 1e-12):
            site.imp.notices.append(f"actuator {act.name!r}: forcerange clamps its torque at "
                                    f"{bound:g}, below gear x ctrl "
                                    f"{torque_per_volt * voltage:g}: the plant does not clamp")
    return torque_per_volt, voltage


def _effort(mj: _Mjcf, act: _Actuator | None, info: MjcfJoint) -> float | None:
    """The effort bound the file gives: the actuator's forcerange, else the joint's
    actuatorfrcrange (the smaller side); None without either."""
    if act is not None and act.forcerange is not None:
        return min(abs(v) for v in act.forcerange) or None
    text = info.attrs.get("actuatorfrcrange")
    limited = info.attrs.get("actuatorfrclimited", "auto")
    if text is None or limited == "false":
        return None
    bounds = mj.numbers(text, 2, f"joint {info.name!r} actuatorfrcrange")
    return min(abs(v) for v in bounds) or None


__all__ = ["DEFAULT_VELOCITY", "DescriptionError", "MjcfChain", "mjcf_chain", "robot_name"]
