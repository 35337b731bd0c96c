"""Generated artifacts of the shipped robots for the tests, up to date whatever generated/ holds.

``generated/<robot>/`` is used when its manifest records the current description's
hash; otherwise (a robot added or changed since the tree was last regenerated) the robot
is generated once per test session into a temporary folder, exactly as
`python -m derive` would write it.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import derive
from derive import RobotDescription

ROOT = Path(__file__).resolve().parents[1]
_SESSION: dict[str, Path] = {}


def artifacts_root(desc: RobotDescription) -> Path:
    """A folder holding ``<desc.name>/`` generated from ``desc`` (see above)."""
    manifest = ROOT / "generated" / desc.name / "manifest.json"
    if manifest.is_file():
        recorded = json.loads(manifest.read_text())["description"]["sha256"]
        if recorded == desc.sha256:
            return ROOT / "generated"
    if desc.name not in _SESSION:
        from cso_codegen.codegen.emit import write_tree
        from derive.__main__ import _Clock, generate

        out = Path(tempfile.mkdtemp(prefix=f"cso-{desc.name}-"))
        write_tree(out, generate([Path(desc.path)], _Clock(quiet=True)))
        _SESSION[desc.name] = out
    return _SESSION[desc.name]


def load_shipped(name: str, backend: str | None = None):
    """The shipped robot ``name``: (description, loaded generated functions); by default
    on the compiled backend when a compiler is there, else the serialized one."""
    from toolchain import BACKEND

    from cso_codegen import load_robot

    desc = derive.load_description(derive.shipped_descriptions()[name])
    return desc, load_robot(name, backend=backend or BACKEND, root=artifacts_root(desc))
