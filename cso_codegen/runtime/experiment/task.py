"""The task coordinates of a generated robot, as its manifest states them.

``task_coordinates`` in ``manifest.json`` (written from derive.task, the one table of
task names, units and wrapping) says per coordinate its name, its unit ('m' or 'rad')
and whether it wraps at ±π (an atan2 angle). Every run-side use (error bands, degree
conversion, the inverse kinematics of the pre-flight, its branch-cut check) reads it
here.
"""

from __future__ import annotations

import numpy as np

from ..load.artifacts import ArtifactError


def task_coordinates(manifest: dict) -> list[dict]:
    """``[{"name", "unit", "wraps"}, …]``, one per task coordinate."""
    entries = manifest.get("task_coordinates")
    if not isinstance(entries, list) or len(entries) != int(manifest.get("dof", -1)):
        raise ArtifactError(f"{manifest.get('robot')}: the manifest has no task_coordinates "
                            "for its degrees of freedom (regenerate with python -m derive)")
    return entries


def task_angle_mask(manifest: dict) -> np.ndarray:
    """Which task coordinates are angles (unit rad)."""
    return np.array([c["unit"] == "rad" for c in task_coordinates(manifest)])


def wrapping_angles(manifest: dict) -> list[int]:
    """Indices of the task coordinates that jump by 2π at ±π."""
    return [i for i, c in enumerate(task_coordinates(manifest)) if c["wraps"]]


def task_names(manifest: dict) -> list[str]:
    """The task coordinates' names, in the order of x = f(q) (``px``, ``roll``, ``q:elbow``, …)."""
    return [c["name"] for c in task_coordinates(manifest)]


def position_count(manifest: dict) -> int:
    """How many leading task coordinates are positions (unit m) in x = f(q)."""
    for entry in manifest["functions"]:
        if entry["name"] == "fk":
            units = [u.strip() for u in entry["outputs"][0]["unit"].strip("[]").split(",")]
            count = 0
            while count < len(units) and units[count] == "m":
                count += 1
            return count
    raise ArtifactError(f"{manifest.get('robot')}: the manifest has no fk function")
