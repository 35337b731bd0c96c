"""Compile a robot's generated C into a shared library, once, cached by content.

The cache key is a hash of every C source and header of the robot folder plus the
compiler command, so an edited or regenerated source rebuilds and an unchanged one is
reused. Builds go to a temporary name and are renamed into place (safe if two
processes build at once).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from .artifacts import ArtifactError, Artifacts

ENV_CACHE = "CSO_CACHE_DIR"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared")


def compiler() -> str | None:
    """The C compiler to use: $CC, else cc/gcc/clang on PATH, else None."""
    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    return None


def cache_dir() -> Path:
    base = os.environ.get(ENV_CACHE) or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "cso_codegen")
    return Path(base)


def _key(art: Artifacts, cc: str, extra: tuple[str, ...]) -> str:
    digest = hashlib.sha256()
    digest.update(" ".join((cc,) + CFLAGS + extra).encode())
    for path in sorted(art.folder.glob("*.[ch]")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


def shared_library(art: Artifacts, extra_flags: tuple[str, ...] = ()) -> Path:
    """Path of the compiled library of ``art``, building it if the cache has none."""
    cc = compiler()
    if cc is None:
        raise ArtifactError("no C compiler found (set $CC); use backend='serialized'")
    target = cache_dir() / f"lib{art.robot}-{_key(art, cc, extra_flags)}.so"
    if target.is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    cmd = [cc, *CFLAGS, *extra_flags, "-I", str(art.folder), "-o", tmp,
           *[str(p) for p in art.c_sources()], "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        os.unlink(tmp)
        raise ArtifactError(f"compiling {art.folder} failed:\n{' '.join(cmd)}\n{result.stderr}")
    os.replace(tmp, target)
    return target


def load_library(art: Artifacts) -> ctypes.CDLL:
    return ctypes.CDLL(str(shared_library(art)))
