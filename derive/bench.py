"""Derive time per stage against the number of joints: ``python -m derive.bench``.

Not a test (no assertion on time): it prints, for serial chains with general geometry
of 2…12 joints (:func:`general_arm`: arbitrary rpy, axes and inertias, the geometry
that made the kinematics grow exponentially before they were straight-line programs),
and for the 6- and 7-axis arms of example-robot-data when that package is installed,
the wall and CPU seconds of each stage of ``python -m derive`` (load, the SymPy
derivation, the CasADi functions, the law, the emission of C and MODEL.md, the
exports), as ``derive.__main__.generate`` runs them, without writing.

    python -m derive.bench                 # 2..12 joints, the published and vendored arms
    python -m derive.bench --joints 7 12   # only these chain lengths
    python -m derive.bench --published     # only example-robot-data's arms
    python -m derive.bench --vendored      # only the 6- and 7-axis wrappers of tests/data
    python -m derive.bench --json FILE     # also write the rows as JSON
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import tempfile
import time
from pathlib import Path


def _fmt(values) -> str:
    return " ".join(f"{v:.17g}" for v in values)


def general_arm(n: int, seed: int = 2006) -> tuple[str, str]:
    """(URDF, TOML wrapper) of an n-joint revolute chain with general geometry: every
    origin rpy arbitrary, every axis an arbitrary unit vector (written as floats), every
    link a full inertia tensor; a fixed ``tool0`` link at the tip. Seeded: the same
    files every time."""
    rng = random.Random(seed + n)
    links = ['  <link name="base_link"/>']
    joints = []
    parent = "base_link"
    for i in range(1, n + 1):
        mass = rng.uniform(0.5, 3.0)
        com = [rng.uniform(-0.05, 0.05) for _ in range(3)]
        diag = [rng.uniform(0.004, 0.02) for _ in range(3)]
        off = [rng.uniform(-0.001, 0.001) for _ in range(3)]
        links.append(
            f'  <link name="link{i}">\n'
            f'    <inertial><origin xyz="{_fmt(com)}" rpy="0 0 0"/><mass value="{mass:.17g}"/>'
            f'<inertia ixx="{diag[0]:.17g}" iyy="{diag[1]:.17g}" izz="{diag[2]:.17g}" '
            f'ixy="{off[0]:.17g}" ixz="{off[1]:.17g}" iyz="{off[2]:.17g}"/></inertial>\n'
            f'  </link>')
        xyz = [rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.05, 0.2)]
        rpy = [rng.uniform(-math.pi, math.pi) for _ in range(3)]
        axis = [rng.gauss(0.0, 1.0) for _ in range(3)]
        norm = math.sqrt(sum(a * a for a in axis))
        axis = [a / norm for a in axis]
        joints.append(
            f'  <joint name="j{i}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="link{i}"/>\n'
            f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n'
            f'    <axis xyz="{_fmt(axis)}"/>\n'
            f'    <limit lower="-2.8" upper="2.8" effort="60" velocity="2"/>\n'
            f'  </joint>')
        parent = f"link{i}"
    links.append('  <link name="tool0"/>')
    joints.append(f'  <joint name="tool_joint" type="fixed">\n'
                  f'    <parent link="{parent}"/><child link="tool0"/>\n'
                  f'    <origin xyz="0.01 0.02 0.08" rpy="0.3 -0.2 0.1"/>\n'
                  f'  </joint>')
    urdf = (f'<?xml version="1.0"?>\n<!-- derive.bench.general_arm({n}, seed={seed}): '
            f'a made-up chain with general geometry -->\n<robot name="general{n}">\n'
            + "\n".join(links + joints) + "\n</robot>\n")
    task = ["px", "py", "pz", "roll", "pitch", "yaw"][:n] if n >= 3 else ["px", "py"][:n]
    task += [f"q:j{i}" for i in range(7, n + 1)]
    gravity_direction = "[0, 0, -1]" if n >= 3 else "[0, -1, 0]"
    toml = (f'[robot]\nname = "general{n}"\ntitle = "Made-up {n}-joint chain with general '
            f'geometry"\nchain = "urdf"\nurdf = "general{n}.urdf"\ntask = {task!r}\n'
            f'gravity = 9.81\ngravity_direction = {gravity_direction}\n').replace("'", '"')
    return urdf, toml


class _Stages:
    """A clock for :func:`derive.__main__.generate`: each stage's wall and CPU seconds."""

    def __init__(self):
        self.rows: list[tuple[str, float, float]] = []
        self.cpu = time.process_time()

    def say(self, text: str) -> None:
        pass

    def begin(self, name: str) -> None:
        """A stage starts (the heartbeat of `derive.__main__._Clock`; silent here)."""

    def stage(self, name: str, seconds: float) -> None:
        now = time.process_time()
        self.rows.append((name, seconds, now - self.cpu))
        self.cpu = now

    def timed(self, name: str, fn, *args):
        t0 = time.perf_counter()
        self.cpu = time.process_time()
        out = fn(*args)
        self.stage(name, time.perf_counter() - t0)
        return out


def derive_stages(spec: Path) -> list[tuple[str, float, float]]:
    """(stage, wall s, CPU s) of ``python -m derive --spec spec``, every stage of it
    (derive.__main__.generate), without writing the files."""
    from .__main__ import generate

    stages = _Stages()
    generate([spec], stages)
    return stages.rows


def published_arms() -> list[tuple[str, Path, str]]:
    """(name, URDF, TOML text) of example-robot-data's 6- and 7-axis arms, if installed."""
    try:
        import cmeel  # noqa: F401  (example-robot-data installs under cmeel.prefix)
    except ImportError:
        pass
    roots = [Path(p) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
             for p in sys.path]
    root = next((r for r in roots if r.is_dir()), None)
    if root is None:
        return []
    pose = 'task = "spatial_rpy"'
    seven = 'task = ["px", "py", "pz", "roll", "pitch", "yaw", "arm_angle"]'
    arms = [
        ("ur5", "ur_description/urdf/ur5_robot.urdf", pose, ""),
        ("ur10", "ur_description/urdf/ur10_robot.urdf", pose, ""),
        ("ur3", "ur_description/urdf/ur3_robot.urdf", pose, ""),
        ("panda", "panda_description/urdf/panda.urdf", seven, ""),
        ("kinova", "kinova_description/robots/kinova.urdf", pose, ""),
        ("xarm7", "xarm_description/urdf/xarm7.urdf", seven, ""),
        ("z1", "z1_description/urdf/z1.urdf", pose, "lock = { jointGripper = 0.0 }\n"),
        ("icub_left_arm", "icub_description/robots/icub_reduced.urdf", seven,
         'tool_link = "l_hand"\nlock = { torso_pitch = 0.0, torso_roll = 0.0, '
         'torso_yaw = 0.0 }\n'),
    ]
    out = []
    for name, rel, task, extra in arms:
        path = root / rel
        if path.is_file():
            toml = (f'[robot]\nname = "{name}"\ntitle = "{name} (example-robot-data)"\n'
                    f'chain = "urdf"\nurdf = "{path}"\n{task}\ngravity = 9.81\n'
                    f'gravity_direction = [0, 0, -1]\n{extra}')
            out.append((name, path, toml))
    return out


def vendored_arms() -> list[tuple[Path, int]]:
    """(file, joints) of the published URDF and MJCF arms vendored in tests/data, as TOML
    wrappers or as files that derive bare, whose arm has 6 or 7 joints (the source tree
    only)."""
    from .description import DescriptionError, load_description

    data = Path(__file__).resolve().parents[1] / "tests" / "data"
    out = []
    files = [*data.glob("urdf/*.toml"), *data.glob("mjcf/*.toml"), *data.glob("urdf/*.urdf"),
             *data.glob("mjcf/*.xml")]  # wrappers, and files that derive bare
    for spec in sorted(files):
        try:
            dof = load_description(spec).dof
        except DescriptionError:
            continue
        if dof in (6, 7):
            out.append((spec, dof))
    return out


def _report(name: str, dof: int | str, rows, table: list | None = None) -> None:
    if table is not None:
        table.append({"robot": name, "joints": dof,
                      "stages": [{"stage": r[0], "wall_s": r[1], "cpu_s": r[2]} for r in rows],
                      "wall_s": sum(r[1] for r in rows), "cpu_s": sum(r[2] for r in rows)})
    wall, cpu = sum(r[1] for r in rows), sum(r[2] for r in rows)
    kin = next((r for r in rows if r[0].startswith("kinematics")), ("", 0.0, 0.0))
    print(f"{name:<24s} {dof!s:>3s} {wall:8.2f} {cpu:8.2f} {kin[1]:8.2f} {kin[2]:8.2f}   "
          + ", ".join(f"{r[0].split(':')[0]} {r[1]:.2f}" for r in rows if r[1] >= 0.05),
          flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derive.bench", description=__doc__
                                     .split("\n\n")[0])
    parser.add_argument("--joints", type=int, nargs="*", default=None,
                        help="chain lengths of the general arms (default 2..12)")
    parser.add_argument("--published", action="store_true",
                        help="only example-robot-data's arms")
    parser.add_argument("--vendored", action="store_true",
                        help="only the 6- and 7-axis arms vendored in tests/data")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the rows here")
    args = parser.parse_args(argv)
    everything = args.joints is None and not (args.published or args.vendored)
    rows: list = []
    print(f"{'robot':<24s} {'n':>3s} {'wall s':>8s} {'cpu s':>8s} {'kin wall':>8s} "
          f"{'kin cpu':>8s}   stages >= 0.05 s (wall)")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if everything or args.joints is not None:
            for n in args.joints if args.joints else range(2, 13):
                urdf, toml = general_arm(n)
                (folder / f"general{n}.urdf").write_text(urdf)
                spec = folder / f"general{n}.toml"
                spec.write_text(toml)
                _report(f"general{n}", n, derive_stages(spec), rows)
        if everything or args.published:
            for name, _, toml in published_arms():
                spec = folder / f"{name}.toml"
                spec.write_text(toml)
                from .description import DescriptionError, load_description
                try:
                    dof = load_description(spec).dof
                    _report(name, dof, derive_stages(spec), rows)
                except DescriptionError as exc:
                    print(f"{name:<24s}   -  refused: {exc}", flush=True)
        if everything or args.vendored:
            for spec, dof in vendored_arms():
                _report(f"{spec.parent.name}/{spec.stem}", dof, derive_stages(spec), rows)
    if args.json:
        import json
        import os

        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"load_average": os.getloadavg()[0], "rows": rows},
                                        indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
