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


class CompiledCasadi:
    """A ``casadi.Function`` as CasADi-generated C, compiled once (cached by content as
    above) and called through ctypes with CasADi's calling convention. ``extra_sources``
    (file name → C text) are compiled into the same library (e.g. a loop calling it).

    The library is shared; every `bind()` owns its buffers, so several users of one
    function (two plants, two closed loops) never see each other's numbers.
    """

    def __init__(self, fn, library: str, extra_sources: dict[str, str] | None = None):
        import casadi as ca

        name = fn.name()
        with tempfile.TemporaryDirectory() as folder:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(fn)
            generator.generate(folder + "/")
            for file_name, text in (extra_sources or {}).items():
                (Path(folder) / file_name).write_text(text)
            path = shared_library(Artifacts(Path(folder), {"robot": library}))
        self.name = name
        self.library = ctypes.CDLL(str(path))
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(self.library, f"{name}_work")(*(ctypes.byref(v) for v in sizes))
        self.n_arg, self.n_res, self.n_iw, self.n_w = (max(int(v.value), 1) for v in sizes)
        self.sizes_in = [fn.numel_in(i) for i in range(fn.n_in())]
        self.sizes_out = [fn.numel_out(i) for i in range(fn.n_out())]
        self.entry = getattr(self.library, name)
        self.entry.argtypes = None  # called with prepared ctypes objects only
        self.entry.restype = ctypes.c_int

    def bind(self) -> BoundCall:
        return BoundCall(self)


class BoundCall:
    """Buffers for one user of a `CompiledCasadi`: ``inputs`` (one array per input) and
    ``outputs`` (views into the one flat ``output`` array); `call()` evaluates."""

    def __init__(self, compiled: CompiledCasadi):
        import numpy as np

        self.compiled = compiled
        self.inputs = [np.zeros(k) for k in compiled.sizes_in]
        offsets = np.concatenate(([0], np.cumsum(compiled.sizes_out))).astype(int)
        self.output = np.zeros(int(offsets[-1]))
        self.outputs = [self.output[lo:hi] for lo, hi in zip(offsets[:-1], offsets[1:])]
        self._iw = np.zeros(compiled.n_iw, dtype=np.int64)
        self._w = np.zeros(compiled.n_w)
        arg = (ctypes.c_void_p * compiled.n_arg)(*(a.ctypes.data for a in self.inputs))
        res = (ctypes.c_void_p * compiled.n_res)(*(a.ctypes.data for a in self.outputs))
        # The pointers as ctypes objects, made once: a call converts nothing.
        self._args = (arg, res, ctypes.c_void_p(self._iw.ctypes.data),
                      ctypes.c_void_p(self._w.ctypes.data), ctypes.c_int(0))
        self._entry = compiled.entry

    def call(self) -> None:
        status = self._entry(*self._args)
        if status != 0:
            raise ArtifactError(f"{self.compiled.name} returned {status}")
