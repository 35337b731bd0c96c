"""Export a validated description as URDF (with a TOML wrapper) and as MJCF (MuJoCo).

Both are rendered from jinja2 templates (``templates/robot.urdf.j2``,
``robot_urdf.toml.j2``, ``robot.mjcf.xml.j2``) and returned as text: `python -m derive`
puts them into ``generated/<robot>/`` (the runtime's MuJoCo plant and animation read
them there), ``python -m derive.export`` (`main`, the only writer here) wherever asked.

What maps onto what (SI units, radians; joint frame i = body i, as in the description):

===================  ====================================  =================================
description          URDF                                  MJCF
===================  ====================================  =================================
origin xyz, rpy      ``<origin xyz rpy>``                  body ``pos``, ``euler`` (XYZ)
axis, type           ``<axis>``, revolute/continuous/      ``<joint type="hinge|slide"
                     prismatic                             axis>``
mass, com, inertia   ``<inertial>`` (about the COM)        ``<inertial pos mass
                                                           fullinertia>``
lower, upper         ``<limit lower upper>``               ``range`` (limited)
velocity_limit       ``<limit velocity>``                  (not in MJCF)
viscous_friction     ``<dynamics damping>``                ``damping``
coulomb_friction     ``<dynamics friction>``               ``frictionloss``
rotor_inertia        wrapper ``rotor_inertia``             ``armature``
torque_per_volt      wrapper; ``effort`` = tpv · V         ``<motor gear>``
voltage_limit        wrapper ``voltage_limit``             ``ctrlrange`` = ±V
encoder_counts       wrapper ``encoder_counts``            (not in MJCF)
tool frame           fixed joint to link ``tool0``         ``<site name="tool">``
gravity              wrapper ``gravity[_direction]``       ``<option gravity>``
===================  ====================================  =================================

URDF has no rotor inertia, amplifier or encoder, nor gravity and task: the TOML wrapper
(``chain = "urdf"``) carries them, so that loading the wrapper gives the description
back (tested: URDF → description → URDF → description is identical).

**Planar chains** give only I_zz of each link. A body with I_xx = I_yy = 0 < I_zz is not
a rigid body (principal moments must satisfy A + B ≥ C); MuJoCo's compiler and the URDF
reader's positive-definiteness check refuse it. The export completes it as a lamina in
the plane of motion, I_xx = I_yy = I_zz / 2 (perpendicular-axis theorem). All joint axes
of a planar chain are parallel to z, so ω ∥ z and the dynamics see I_zz only: H, C, g
are unchanged (tested against the generated functions).

**MuJoCo settings** (documented defaults of the MJCF, the plant's choice):
``implicitfast`` at ``MJCF_TIMESTEP`` = 0.1 ms (ten steps per 1 ms sample of the
zero-order hold), and stiff friction loss, ``solreffriction`` = (2·timestep, 1) — the
stiffest time constant MuJoCo accepts — with ``solimpfriction`` near 1. MuJoCo's
Coulomb friction is a soft constraint: with its default impedance a stuck joint creeps
(measured: cso_codegen/runtime/loop/mujoco_plant.py).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import re
import sys
from pathlib import Path

from .description import DescriptionError, Joint, RobotDescription

FORMATS = ("urdf", "mjcf")
MJCF_TIMESTEP = 1e-4  # s: ten MuJoCo steps per 1 ms sample
SOLREF_FRICTION = (2 * MJCF_TIMESTEP, 1.0)  # time constant, damping ratio
SOLIMP_FRICTION = (0.9999, 0.9999, 0.001, 0.5, 2.0)  # d0, d_width, width, midpoint, power
BASE_LINK = "base_link"
TOOL_LINK = "tool0"
TOOL_SITE = "tool"


def templates_dir() -> Path:
    """`templates/` of the source tree, or its copy inside an installed wheel
    (``cso_codegen/templates``, located without importing `cso_codegen`)."""
    source = Path(__file__).resolve().parents[1] / "templates"
    if source.is_dir():
        return source
    import importlib.util

    spec = importlib.util.find_spec("cso_codegen")  # top level: finds, does not import
    for location in (spec.submodule_search_locations or []) if spec else []:
        if (Path(location) / "templates").is_dir():
            return Path(location) / "templates"
    raise FileNotFoundError("the export templates (templates/robot.*.j2) are not installed")


def number(value: float) -> str:
    """The shortest text that reads back as the same double (no negative zero)."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot export a non-finite number {value!r}")
    return repr(value + 0.0) if value != 0.0 else "0.0"


def numbers(values) -> str:
    return " ".join(number(v) for v in values)


@functools.lru_cache(maxsize=1)
def _environment():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())),
        undefined=jinja2.StrictUndefined, keep_trailing_newline=True, trim_blocks=True,
        lstrip_blocks=True, autoescape=False)
    env.filters["num"] = number
    env.filters["nums"] = numbers
    env.filters["toml"] = lambda text: json.dumps(str(text), ensure_ascii=False)
    env.filters["xml"] = _xml_attribute
    env.filters["xml_comment"] = xml_comment
    return env


def _xml_attribute(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def xml_comment(text: str) -> str:
    """``text`` for the inside of an XML comment, which may not hold ``--`` nor end in
    ``-``: every ``-`` followed by another gets a space after it (``a--b`` → ``a- -b``),
    and a trailing ``-`` too. The title itself stays whole in the TOML wrapper."""
    text = re.sub(r"-(?=-)", "- ", _xml_attribute(text))
    return text + " " if text.endswith("-") else text


def body_inertia(desc: RobotDescription, joint: Joint) -> tuple[float, ...]:
    """(ixx, iyy, izz, ixy, ixz, iyz) about the COM; a planar link as a lamina (above)."""
    (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = joint.inertia
    if desc.chain == "planar":
        ixx = iyy = izz / 2.0
    return ixx, iyy, izz, ixy, ixz, iyz


def _unique(wanted: str, taken: set[str]) -> str:
    """``wanted``, or ``wanted_2``, ``wanted_3`` … the first name not in ``taken``."""
    name, k = wanted, 1
    while name in taken:
        k += 1
        name = f"{wanted}_{k}"
    taken.add(name)
    return name


def link_names(desc: RobotDescription) -> dict:
    """Names of the exported links and the tool's fixed joint: ``<joint>_link`` per
    joint, ``base_link``, ``tool0`` and ``tool0_mount``, each with a suffix where a
    joint's name would make two of them equal (a joint named ``base``, ``tool0_mount``)."""
    links: set[str] = set()
    bodies = [_unique(f"{joint.name}_link", links) for joint in desc.joints]
    base, tool = _unique(BASE_LINK, links), _unique(TOOL_LINK, links)
    mount = _unique(f"{TOOL_LINK}_mount", {joint.name for joint in desc.joints})
    return {"base": base, "tool": tool, "mount": mount, "bodies": bodies}


def _segments(desc: RobotDescription) -> list[tuple[float, float, float]]:
    """Per body, the next joint's origin (or the tool's) in its frame: the drawn link."""
    ends = [j.origin_xyz for j in desc.joints[1:]] + [desc.tool_xyz]
    return [tuple(float(v) for v in e) for e in ends]


def _context(desc: RobotDescription) -> dict:
    names = link_names(desc)
    reach = sum(math.sqrt(sum(v * v for v in j.origin_xyz)) for j in desc.joints)
    reach += math.sqrt(sum(v * v for v in desc.tool_xyz))
    joints = []
    for joint, end, link in zip(desc.joints, _segments(desc), names["bodies"]):
        joints.append({
            "j": joint, "link": link,
            "inertia": body_inertia(desc, joint),
            "limited": math.isfinite(joint.lower) and math.isfinite(joint.upper),
            "urdf_type": joint.type,
            "mjcf_type": "slide" if joint.type == "prismatic" else "hinge",
            "effort": joint.torque_per_volt * joint.voltage_limit,
            "segment": end, "segment_length": math.sqrt(sum(v * v for v in end)),
        })
    return {
        "desc": desc, "joints": joints, "base_link": names["base"],
        "tool_link": names["tool"], "tool_mount": names["mount"],
        "tool_site": TOOL_SITE, "task_toml": _task_toml(desc.task),
        "gravity": tuple(desc.gravity * d for d in desc.gravity_direction),
        "timestep": MJCF_TIMESTEP, "solref": SOLREF_FRICTION, "solimp": SOLIMP_FRICTION,
        "radius": max(0.005, 0.03 * reach),
    }


def _task_toml(task: str) -> str:
    """The task as TOML: a kind's name, or the list of coordinate names (derive.task)."""
    from .task import TASK_KINDS

    if task in TASK_KINDS:
        return json.dumps(task)
    return "[" + ", ".join(json.dumps(name) for name in task.split(",")) + "]"


def urdf_text(desc: RobotDescription) -> str:
    """The chain as URDF: links ``<joint>_link``, root ``base_link``, tool link ``tool0``."""
    return _environment().get_template("robot.urdf.j2").render(**_context(desc))


def urdf_wrapper_text(desc: RobotDescription, urdf_name: str) -> str:
    """The TOML description (``chain = "urdf"``) around the exported URDF ``urdf_name``."""
    return _environment().get_template("robot_urdf.toml.j2").render(
        urdf_name=urdf_name, **_context(desc))


def mjcf_text(desc: RobotDescription) -> str:
    """The chain as MJCF: bodies, joints, actuators, the tool site, the friction defaults."""
    return _environment().get_template("robot.mjcf.xml.j2").render(**_context(desc))


def export_names(robot: str) -> dict[str, str]:
    """File names of the exports of ``robot``, by what they hold."""
    return {"urdf": f"{robot}.urdf", "urdf_wrapper": f"{robot}_urdf.toml",
            "mjcf": f"{robot}.mjcf.xml"}


def export_files(desc: RobotDescription, formats=FORMATS) -> dict[str, bytes]:
    """The export files of ``desc`` (name → bytes) for ``formats``; nothing is written."""
    names = export_names(desc.name)
    files = {}
    if "urdf" in formats:
        files[names["urdf"]] = urdf_text(desc).encode()
        files[names["urdf_wrapper"]] = urdf_wrapper_text(desc, names["urdf"]).encode()
    if "mjcf" in formats:
        files[names["mjcf"]] = mjcf_text(desc).encode()
    return files


def _parser() -> argparse.ArgumentParser:
    from .description import shipped_descriptions

    parser = argparse.ArgumentParser(
        prog="python -m derive.export",
        description="Write a validated robot description as URDF (+ a TOML wrapper with "
                    "what URDF cannot say) and/or as MJCF for MuJoCo. `python -m derive` "
                    "writes both into generated/<robot>/ as well.")
    parser.add_argument("format", nargs="?", choices=FORMATS + ("all",), default="all",
                        help="urdf, mjcf or all (default)")
    parser.add_argument("--robot", action="append", default=[], metavar="NAME",
                        help=f"a shipped robot ({', '.join(shipped_descriptions())}); "
                             "repeatable")
    parser.add_argument("--spec", action="append", default=[], type=Path, metavar="FILE",
                        help="a description file (TOML, URDF or MJCF); repeatable")
    parser.add_argument("--out", type=Path, default=Path("out/export"), metavar="DIR",
                        help="output folder (default: ./out/export)")
    parser.add_argument("--force", action="store_true",
                        help="replace files in --out of the same names that this tool did "
                             "not write")
    return parser


SIGNATURE = b"Exported by `python -m derive.export`"


def written_by_export(path: Path) -> bool:
    """True if ``path`` is a regular file whose first lines carry the signature every
    export carries (so a later export of the robot may replace it)."""
    try:
        if path.is_symlink() or not path.is_file():
            return False
        with open(path, "rb") as handle:
            return SIGNATURE in handle.read(1024)
    except OSError:
        return False


def foreign_outputs(out: Path, names) -> list[str]:
    """The names of ``names`` in ``out`` that this tool did not write."""
    return [n for n in sorted(names)
            if ((out / n).exists() or (out / n).is_symlink()) and not written_by_export(out / n)]


def _write_whole(path: Path, data: bytes) -> None:
    """``data`` to ``path`` through a temporary file beside it, fsynced and renamed."""
    part = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        with open(part, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(part, path)
    finally:
        part.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    from .description import load_description, shipped_descriptions

    parser = _parser()
    args = parser.parse_args(argv)
    shipped = shipped_descriptions()
    paths = []
    for name in args.robot:
        if name not in shipped:
            parser.exit(2, f"error: --robot: unknown robot {name!r} "
                           f"(shipped: {', '.join(shipped)})\n")
        paths.append(shipped[name])
    paths += args.spec
    if not paths:
        parser.exit(2, "error: name a robot (--robot NAME) or a description (--spec FILE)\n")
    formats = FORMATS if args.format == "all" else (args.format,)
    try:
        outputs = {}
        for path in paths:
            outputs.update(export_files(load_description(path), formats))
    except DescriptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.out.exists() and not args.out.is_dir():
        print(f"error: --out {args.out}: is a file, not a folder", file=sys.stderr)
        return 2
    foreign = [] if args.force else foreign_outputs(args.out, outputs)
    if foreign:  # before anything is written
        print(f"error: --out {args.out}: holds {', '.join(foreign)}, which derive.export did "
              f"not write; choose another --out, or --force to replace", file=sys.stderr)
        return 2
    try:
        args.out.mkdir(parents=True, exist_ok=True)
        for name, data in sorted(outputs.items()):
            _write_whole(args.out / name, data)  # each file whole or not at all
            print(f"wrote {args.out / name}")
    except OSError as exc:
        print(f"error: --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
