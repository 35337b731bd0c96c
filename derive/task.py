"""Task coordinates x = f(q), chosen by name: any size 1…6, and augmented tasks.

The paper's scheme needs a square analytical Jacobian (J⁻¹ in eqs. (4), (18)), so a
robot with n joints needs n task coordinates. ``[robot] task`` in a description is
either one of the named kinds below or a list of coordinate names:

- position of the tool point in the base frame: ``px``, ``py``, ``pz`` [m];
- orientation, one representation per task (derive.orientation): roll-pitch-yaw
  ``roll``, ``pitch``, ``yaw``, or ZYZ Euler angles ``zyz_phi``, ``zyz_theta``,
  ``zyz_psi``, or ``phi``, the rotation about the base z axis of a planar arm (joints
  revolute about base z, φ = Σ ±qᵢ + φ₀) [rad]. Any subset: a 5-DOF arm can track
  ``["px", "py", "pz", "roll", "pitch"]``;
- joint coordinates ``q:<joint name>`` [rad, or m for a prismatic joint]: the augmented
  task (extended Jacobian) of a redundant arm, x = [pose; q_k], whose Jacobian rows are
  the unit rows e_kᵀ. J stays n×n and the paper's J⁻¹ holds; where the pose part loses
  rank on the remaining joints the augmented J is singular, and the conditioning and the
  pre-flight see it as any other kinematic singularity.

Orientation angles from atan2 wrap at ±π (``wraps``); ``phi`` and joint coordinates do
not. The canonical text of a task (the description's ``task`` field, the manifest's) is
the kind's name, or the coordinate names joined by commas. This module is the one table
of names, units and wrapping; the manifest carries it to the runtime
(``task_coordinates``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

POSITION = ("px", "py", "pz")
#: representation → its angle names, in the order of derive.orientation's φ
ANGLES = {"rpy": ("roll", "pitch", "yaw"), "zyz": ("zyz_phi", "zyz_theta", "zyz_psi"),
          "planar": ("phi",)}
WRAPPING = frozenset({"roll", "yaw", "zyz_phi", "zyz_psi"})
JOINT_PREFIX = "q:"
TASK_KINDS = {
    "planar": ("px", "py", "phi"),
    "planar_position": ("px", "py"),
    "spatial_position": POSITION,
    "spatial_zyz": POSITION + ANGLES["zyz"],
    "spatial_rpy": POSITION + ANGLES["rpy"],
}
TASK_DOF = {kind: len(names) for kind, names in TASK_KINDS.items()}
_NAMES = POSITION + tuple(a for names in ANGLES.values() for a in names)


@dataclass(frozen=True)
class Task:
    """The task coordinates of one robot, in order."""

    name: str  # canonical text: a kind of TASK_KINDS, or the names joined by ","
    coordinates: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.coordinates)

    @property
    def representation(self) -> str | None:
        """'planar', 'zyz', 'rpy', or None (no orientation coordinate)."""
        for rep, names in ANGLES.items():
            if any(c in names for c in self.coordinates):
                return rep
        return None

    @property
    def joints(self) -> tuple[str, ...]:
        """Names of the joints whose coordinates augment the task, in task order."""
        return tuple(c[len(JOINT_PREFIX):] for c in self.coordinates
                     if c.startswith(JOINT_PREFIX))

    def units(self, joints: Sequence = ()) -> tuple[str, ...]:
        """'m' or 'rad' per coordinate (``joints``: the chain, for prismatic joints' m)."""
        prismatic = {j.name for j in joints if not j.revolute}
        out = []
        for c in self.coordinates:
            joint = c[len(JOINT_PREFIX):] if c.startswith(JOINT_PREFIX) else None
            out.append("m" if c in POSITION or joint in prismatic else "rad")
        return tuple(out)

    @property
    def wrapping(self) -> tuple[int, ...]:
        """Indices of the coordinates that jump by 2π at ±π (atan2 angles)."""
        return tuple(i for i, c in enumerate(self.coordinates) if c in WRAPPING)

    def describe(self, joints: Sequence = ()) -> list[dict]:
        """The manifest's ``task_coordinates``: name, unit and wrapping per coordinate."""
        return [{"name": c, "unit": u, "wraps": c in WRAPPING}
                for c, u in zip(self.coordinates, self.units(joints))]


def task_of(text: str) -> Task:
    """The Task of a canonical task text (validated on load: see :func:`parse_task`)."""
    names = TASK_KINDS.get(text)
    return Task(text, names if names is not None else tuple(text.split(",")))


def _coordinates(value, fail: Callable) -> tuple[str, ...]:
    if isinstance(value, str):
        if value not in TASK_KINDS:
            raise fail("robot.task", f"must be one of {', '.join(TASK_KINDS)} or a list of "
                       f"coordinate names; got {value!r}")
        return TASK_KINDS[value]
    if not isinstance(value, list) or not value:
        raise fail("robot.task", "must be a task kind or a non-empty list of coordinate "
                   f"names ({', '.join(_NAMES)}, {JOINT_PREFIX}<joint name>)")
    for i, name in enumerate(value):
        ok = isinstance(name, str) and (name in _NAMES or name.startswith(JOINT_PREFIX))
        if not ok:
            raise fail(f"robot.task[{i}]", f"unknown task coordinate {name!r} (known: "
                       f"{', '.join(_NAMES)}, {JOINT_PREFIX}<joint name>)")
        if name in value[:i]:
            raise fail(f"robot.task[{i}]", f"duplicate task coordinate {name!r}")
    return tuple(value)


def _check_planar(task: Task, joints: Sequence, chain: str, fail: Callable) -> None:
    """A planar chain, phi and the planar kinds: px, py, phi and joint coordinates only;
    phi and the planar kinds on a general chain need revolute joints about base z."""
    from .transforms import Transform, apply

    planar_task = task.name in ("planar", "planar_position") or "phi" in task.coordinates
    if not (planar_task or chain == "planar"):
        return
    for c in task.coordinates:
        if c not in ("px", "py", "phi") and not c.startswith(JOINT_PREFIX):
            raise fail("robot.task", "a planar arm moves in the base x-y plane: its task "
                       f"coordinates are px, py, phi and joint coordinates, got {c!r}")
    if chain == "planar":
        return
    frame = Transform()
    for i, joint in enumerate(joints):
        frame = frame @ joint.origin
        axis = tuple(round(v, 12) for v in apply(frame.rotation, joint.axis))
        if not joint.revolute or axis not in ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0)):
            raise fail(f"joints[{i}]", f"task {task.name!r} needs revolute joints about "
                       "the base z axis (a planar arm in the x-y plane)")


def parse_task(value, joints: Sequence, chain: str, fail: Callable) -> str:
    """Validate ``[robot] task`` against the chain; return its canonical text.

    ``fail(field, rule)`` builds the error to raise (DescriptionError of the file).
    """
    names = _coordinates(value, fail)
    text = value if isinstance(value, str) else ",".join(names)
    task = Task(text, names)
    reps = [rep for rep, angles in ANGLES.items() if any(c in angles for c in names)]
    if len(reps) > 1:
        raise fail("robot.task", f"one orientation representation per task, got "
                   f"{' and '.join(reps)} angles")
    joint_names = [j.name for j in joints]
    for name in task.joints:
        if name not in joint_names:
            raise fail("robot.task", f"{JOINT_PREFIX}{name}: no joint named {name!r} "
                       f"(joints: {', '.join(joint_names)})")
    if len(joints) != task.size:
        raise fail("joints", f"task {text!r} has {task.size} coordinates: the square "
                   f"analytical Jacobian needs {task.size} joints, got {len(joints)} "
                   f"(choose {len(joints)} coordinates by name, or augment the task with "
                   f"joint coordinates {JOINT_PREFIX}<joint name>)")
    _check_planar(task, joints, chain, fail)
    return text
