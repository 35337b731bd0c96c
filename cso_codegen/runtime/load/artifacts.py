"""Where the generated artifacts of a robot live, and their manifest.

The run side works from ``generated/<robot>/`` alone, as firmware does: this module
reads files, it never imports SymPy or the build side. A robot name is a plain
identifier, never a path; the files the runtime uses are checked against the sha256
that ``manifest.json`` records for them, so a hand-edited source is refused, not used.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

ENV_GENERATED = "CSO_GENERATED_DIR"
ROBOT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
MAX_MANIFEST_BYTES = 16 << 20


class ArtifactError(RuntimeError):
    """Generated artifacts are missing or inconsistent."""


def check_robot_name(robot) -> str:
    """``robot`` if it is an identifier (letters, digits, '_'); never a path."""
    if not isinstance(robot, str) or not ROBOT_NAME.fullmatch(robot):
        raise ArtifactError(f"robot name {robot!r}: must be an identifier (letters, digits, "
                            f"'_'), not a path; point --generated/{ENV_GENERATED} at the "
                            f"folder that holds it instead")
    return robot


def generated_roots() -> list[Path]:
    """Search order: $CSO_GENERATED_DIR, ./generated, the source tree's, the wheel's."""
    roots = []
    if os.environ.get(ENV_GENERATED):
        roots.append(Path(os.environ[ENV_GENERATED]))
    roots.append(Path.cwd() / "generated")
    package = Path(__file__).resolve().parents[2]  # cso_codegen/runtime/load/artifacts.py
    roots.append(package.parent / "generated")  # the source tree's
    roots.append(package / "generated")  # the wheel's (package-dir cso_codegen.generated)
    return roots


@dataclass(frozen=True)
class Artifacts:
    """The folder of one generated robot and its parsed manifest.

    ``content`` is the sha256 of the manifest's bytes: the manifest records the sha256
    of every file, so it names the artifacts' content (a key for in-process caches).
    """

    folder: Path
    manifest: dict
    content: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not self.content:
            text = json.dumps(self.manifest, sort_keys=True, default=str)
            object.__setattr__(self, "content", hashlib.sha256(text.encode()).hexdigest())

    @property
    def robot(self) -> str:
        return self.manifest["robot"]

    def path(self, name: str) -> Path:
        """The path of file ``name`` in the robot's folder."""
        return self.folder / name

    def function(self, name: str) -> dict:
        """The manifest's entry of generated function ``name`` (ports, units), or
        `ArtifactError`."""
        for entry in self.manifest["functions"]:
            if entry["name"] == name:
                return entry
        raise ArtifactError(f"{self.robot}: no generated function {name!r}")

    def _listed(self, suffix: str) -> list[Path]:
        files = self.manifest.get("files")
        if files is None:  # a folder of generated C without a manifest (CompiledCasadi)
            return sorted(self.folder.glob(f"*{suffix}"))
        return [self.folder / rel for rel in sorted(files)
                if rel.endswith(suffix) and "/" not in rel]

    def c_sources(self) -> list[Path]:
        """The translation units to compile: the top-level .c files the manifest lists."""
        return self._listed(".c")

    def build_files(self) -> list[Path]:
        """Every file a build reads: the sources and the headers."""
        return sorted(self._listed(".c") + self._listed(".h"))

    def check_files(self, *suffixes: str) -> None:
        """Refuse the robot if a listed file with one of ``suffixes`` is missing or its
        sha256 is not the one manifest.json records."""
        files = self.manifest.get("files")
        if files is None:
            return
        if not isinstance(files, dict):
            raise ArtifactError(f"{self.folder / 'manifest.json'}: files: must be a table")
        for rel, want in sorted(files.items()):
            if not rel.endswith(suffixes) or "/" in rel:
                continue
            path = self.folder / rel
            try:
                with open(path, "rb") as f:
                    got = hashlib.file_digest(f, "sha256").hexdigest()
            except OSError as exc:
                raise ArtifactError(f"{path}: cannot read it ({exc.strerror}); regenerate "
                                    f"with `python -m derive`") from None
            if got != want:
                raise ArtifactError(f"{path}: its sha256 is not the one manifest.json "
                                    f"records (edited by hand?); refusing to use it: "
                                    f"regenerate with `python -m derive`, or restore it")


def read_artifacts(folder: Path) -> Artifacts:
    """The artifacts of one robot folder; ArtifactError if its manifest is unreadable."""
    manifest = folder / "manifest.json"
    try:
        if manifest.stat().st_size > MAX_MANIFEST_BYTES:
            raise ArtifactError(f"{manifest}: larger than {MAX_MANIFEST_BYTES >> 20} MiB")
        raw = manifest.read_bytes()
        data = json.loads(raw)
    except OSError as exc:
        raise ArtifactError(f"{manifest}: cannot read it ({exc.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ArtifactError(f"{manifest}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("robot"), str):
        raise ArtifactError(f"{manifest}: robot: missing (not a manifest of this toolkit)")
    return Artifacts(folder, data, hashlib.sha256(raw).hexdigest())


def find_artifacts(robot: str, root: str | Path | None = None) -> Artifacts:
    """Locate ``<root>/<robot>/manifest.json`` (``root`` or the search order above)."""
    check_robot_name(robot)
    roots = [Path(root)] if root is not None else generated_roots()
    for base in roots:
        manifest = base / robot / "manifest.json"
        if manifest.is_file():
            art = read_artifacts(manifest.parent)
            if art.robot != robot:
                raise ArtifactError(f"{manifest}: robot: is {art.robot!r}, but the folder "
                                    f"is {robot!r}")
            return art
    searched = ", ".join(str(r) for r in roots)
    raise ArtifactError(f"no generated artifacts for robot {robot!r} (searched {searched}); "
                        f"run `python -m derive`, or give the folder derive --out wrote "
                        f"with --generated DIR (or ${ENV_GENERATED})")


GENERATED_HELP = (f"folder of generated robots, searched first (default: ${ENV_GENERATED}, "
                  "then ./generated and the package's own)")


def add_generated_option(parser) -> None:
    """``--generated DIR`` on a command's argparse parser: the one search path of every
    command (`use_generated` applies it)."""
    parser.add_argument("--generated", metavar="DIR", type=Path, default=None,
                        help=GENERATED_HELP)


def use_generated(folder: Path | None) -> None:
    """Search ``folder`` first for every robot this process (and the workers it starts)
    loads: it becomes ``$CSO_GENERATED_DIR``. A folder that is not a directory is an
    `ArtifactError` naming the option."""
    if folder is None:
        return
    if not Path(folder).is_dir():
        raise ArtifactError(f"--generated {folder}: not a folder")
    os.environ[ENV_GENERATED] = str(Path(folder).resolve())
