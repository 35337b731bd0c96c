"""Where the generated artifacts of a robot live, and their manifest.

The run side works from ``generated/<robot>/`` alone, as firmware does: this module
reads files, it never imports SymPy or the build side.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

ENV_GENERATED = "CSO_GENERATED_DIR"


class ArtifactError(RuntimeError):
    """Generated artifacts are missing or inconsistent."""


def generated_roots() -> list[Path]:
    """Search order: $CSO_GENERATED_DIR, ./generated, the source tree's, the wheel's."""
    roots = []
    if os.environ.get(ENV_GENERATED):
        roots.append(Path(os.environ[ENV_GENERATED]))
    roots.append(Path.cwd() / "generated")
    here = Path(__file__).resolve()
    roots.append(here.parents[2] / "generated")
    roots.append(here.parents[1] / "generated")
    return roots


@dataclass(frozen=True)
class Artifacts:
    """The folder of one generated robot and its parsed manifest."""

    folder: Path
    manifest: dict

    @property
    def robot(self) -> str:
        return self.manifest["robot"]

    def path(self, name: str) -> Path:
        return self.folder / name

    def function(self, name: str) -> dict:
        for entry in self.manifest["functions"]:
            if entry["name"] == name:
                return entry
        raise ArtifactError(f"{self.robot}: no generated function {name!r}")

    def c_sources(self) -> list[Path]:
        """The translation units to compile (all .c files of the folder, sorted)."""
        return sorted(self.folder.glob("*.c"))


def find_artifacts(robot: str, root: str | Path | None = None) -> Artifacts:
    """Locate ``<root>/<robot>/manifest.json`` (``root`` or the search order above)."""
    roots = [Path(root)] if root is not None else generated_roots()
    for base in roots:
        manifest = base / robot / "manifest.json"
        if manifest.is_file():
            return Artifacts(manifest.parent, json.loads(manifest.read_text()))
    searched = ", ".join(str(r) for r in roots)
    raise ArtifactError(f"no generated artifacts for robot {robot!r} (searched {searched}); "
                        f"run `python -m derive`")
