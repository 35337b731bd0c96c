"""Compile a robot's generated C into a shared library, once, cached by content.

The cache key is a hash of every C source and header of the robot plus the compiler
command and flags, so an edited or regenerated source rebuilds and an unchanged one is
reused (also across test sessions: the key holds everything the build depends on).

A cache entry ``lib<robot>-<key>.so`` is trusted only with its record
``lib<robot>-<key>.json`` (size and sha256 written at build time): a truncated or
altered library is rebuilt, never mapped. Builds run under a lock file per entry, so a
second process waiting for the same entry waits and does not compile again; the units
are compiled in parallel, in a private ``.build-<key>-<pid>`` folder that the next build
removes if its process died. Anything that makes compiling impossible (no compiler, a
compiler that fails, a cache folder that cannot be written, a library that cannot be
loaded) raises `CompilerUnavailable`, so that ``backend="auto"`` can fall back to the
serialized functions and say why.

The cache is pruned: after each build, the entries of that library name beyond the
CACHE_KEEP most recently used are removed (a load of an entry marks it used), so
regenerating a robot many times does not fill the disk. A process that already mapped
a removed library keeps its mapping.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import hashlib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from .artifacts import ArtifactError, Artifacts

ENV_CACHE = "CSO_CACHE_DIR"
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared")
PROGRESS_AFTER_S = 1.0  # a build or a wait longer than this prints a progress line
_STALE_LEGACY_S = 600.0  # tmp*.so of older versions: removed once this old
CACHE_KEEP = 16  # entries kept per library name (most recently used), see the module doc
_KEY_HEX = 20  # hex digits of the cache key in an entry's name


class CompilerUnavailable(ArtifactError):
    """No compiled library can be had here; the serialized backend still works."""


_SAID: set[str] = set()
_FAILED: dict[Path, CompilerUnavailable] = {}  # builds that failed in this process


def notice(text: str) -> None:
    """Print ``text`` to stderr once per process."""
    if text not in _SAID:
        _SAID.add(text)
        print(f"cso_codegen: {text}", file=sys.stderr, flush=True)


def compiler_command() -> list[str] | None:
    """The C compiler as a command: $CC split into words ("gcc -m32" keeps -m32), else
    cc/gcc/clang on PATH; None when there is none. A $CC that names no program is
    honoured as "no compiler", not replaced by another one."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        try:
            words = shlex.split(cc)
        except ValueError:
            return None
        return words if words and shutil.which(words[0]) else None
    for candidate in ("cc", "gcc", "clang"):
        if shutil.which(candidate):
            return [candidate]
    return None


def compiler() -> str | None:
    """The compiler program (first word of `compiler_command`), or None."""
    cmd = compiler_command()
    return cmd[0] if cmd else None


def _no_compiler_reason() -> str:
    cc = os.environ.get("CC", "").strip()
    if cc:
        return f"$CC={cc!r} names no program on PATH"
    return "no C compiler found (cc, gcc, clang; or set $CC)"


def cache_dir() -> Path:
    """The compiled-library cache: ``$CSO_CACHE_DIR``, else ``$XDG_CACHE_HOME/cso_codegen``
    (default ``~/.cache/cso_codegen``)."""
    base = os.environ.get(ENV_CACHE) or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "cso_codegen")
    return Path(base)


def _usable_cache() -> Path:
    folder = cache_dir()
    if folder.exists() and not folder.is_dir():
        raise CompilerUnavailable(f"compile cache {folder} is not a folder (set ${ENV_CACHE})")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompilerUnavailable(f"compile cache {folder} cannot be created "
                                  f"({exc.strerror}; set ${ENV_CACHE})") from None
    if not folder.is_dir():
        raise CompilerUnavailable(f"compile cache {folder} is not a folder (set ${ENV_CACHE})")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CompilerUnavailable(f"compile cache {folder} is not writable (set ${ENV_CACHE})")
    return folder


def _key(art: Artifacts, cmd: list[str], extra: tuple[str, ...]) -> str:
    digest = hashlib.sha256()
    digest.update(" ".join(cmd + list(CFLAGS) + list(extra)).encode())
    for path in art.build_files():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:_KEY_HEX]


def _record(target: Path) -> Path:
    return target.with_suffix(".json")


def _sha256(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def verified(target: Path) -> bool:
    """True if the cache entry is there with the size and sha256 recorded at build time."""
    try:
        record = json.loads(_record(target).read_text())
        return (target.stat().st_size == record["size"] and record["size"] > 0
                and _sha256(target) == record["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _mark_used(target: Path) -> None:
    """Set the entry's modification time to now: the pruning keeps the latest used."""
    with contextlib.suppress(OSError):
        os.utime(target)


def prune(folder: Path, name: str, keep: int | None = None) -> list[Path]:
    """Remove the entries ``lib<name>-<key>.so`` (with their record and lock file) beyond
    the ``keep`` (default CACHE_KEEP) most recently used; returns the libraries removed."""
    keep = CACHE_KEEP if keep is None else keep
    pattern = re.compile(rf"lib{re.escape(name)}-[0-9a-f]{{{_KEY_HEX}}}\.so")
    entries = []
    for path in folder.glob(f"lib{name}-*.so"):
        if pattern.fullmatch(path.name):
            with contextlib.suppress(OSError):
                entries.append((path.stat().st_mtime, path))
    entries.sort(reverse=True)
    removed = []
    for _, path in entries[keep:]:
        for part in (path, _record(path), path.with_suffix(".lock")):
            with contextlib.suppress(OSError):
                part.unlink()
        removed.append(path)
    return removed


def _sweep(folder: Path) -> None:
    """Remove what killed builds left: private build folders of dead processes, and the
    ``tmp*.so`` files of older versions of this module."""
    now = time.time()
    for path in folder.glob(".build-*"):
        try:
            pid = int(path.name.rsplit("-", 1)[1])
        except (IndexError, ValueError):
            continue
        if pid != os.getpid() and not _pid_alive(pid):
            shutil.rmtree(path, ignore_errors=True)
    for path in folder.glob("tmp*.so"):
        with contextlib.suppress(OSError):
            if path.stat().st_size == 0 or now - path.stat().st_mtime > _STALE_LEGACY_S:
                path.unlink()


class _Progress:
    """Prints ``text`` once the work has taken longer than PROGRESS_AFTER_S, and the
    elapsed time at the end if it did."""

    def __init__(self, text: str):
        self.text, self.shown = text, False
        self.start = time.perf_counter()
        self.timer = threading.Timer(PROGRESS_AFTER_S, self._show)
        self.timer.daemon = True

    def _show(self) -> None:
        self.shown = True
        print(f"cso_codegen: {self.text} ...", file=sys.stderr, flush=True)

    def __enter__(self):
        self.timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self.timer.cancel()
        if self.shown and exc[0] is None:
            print(f"cso_codegen: {self.text}: done in {time.perf_counter() - self.start:.1f} s",
                  file=sys.stderr, flush=True)


@contextlib.contextmanager
def _locked(lock_path: Path, robot: str):
    """An exclusive lock on the cache entry (blocks while another process builds it)."""
    try:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise CompilerUnavailable(f"cannot lock {lock_path} ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            with _Progress(f"waiting for another process compiling {robot} ({lock_path.name})"):
                fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _fsync_write(path: Path, data: bytes) -> None:
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _compile(art: Artifacts, cmd: list[str], extra: tuple[str, ...],
             work: Path) -> tuple[Path, dict[str, float]]:
    """Every unit to an object file in parallel (largest first), then one link; returns
    the library and the compiler's CPU seconds per unit and for the link."""
    compile_flags = [f for f in CFLAGS if f != "-shared"]
    sources = sorted(art.c_sources(), key=lambda p: -p.stat().st_size)
    jobs = max(1, min(len(sources), os.cpu_count() or 1))
    objects, running, failures, cpu = [], [], [], {}

    def start(name: str, command: list[str]) -> bool:
        log = tempfile.TemporaryFile(dir=work)
        try:
            proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        except OSError as exc:
            log.close()
            failures.append((command, None, exc.strerror or str(exc)))
            return False
        running.append((name, proc, command, log))
        return True

    def reap() -> None:
        name, proc, command, log = running.pop(0)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        cpu[name] = usage.ru_utime + usage.ru_stime
        if proc.returncode != 0:
            log.seek(0)
            failures.append((command, proc.returncode, log.read().decode(errors="replace")))
        log.close()

    for i, source in enumerate(sources):
        obj = work / f"{i:02d}-{source.stem}.o"
        objects.append(obj)
        if len(running) >= jobs:
            reap()
        if not start(source.name, [*cmd, *compile_flags, *extra, "-I", str(art.folder), "-c",
                                   str(source), "-o", str(obj)]):
            break
    while running:
        reap()
    library = work / "lib.so"
    if not failures and start("link", [*cmd, *CFLAGS, *extra, "-o", str(library),
                                       *map(str, objects), "-lm"]):
        reap()
    if failures:
        command, status, output = failures[0]
        tail = "\n".join(output.strip().splitlines()[-12:])
        raise CompilerUnavailable(f"compiling {art.folder} with {shlex.join(cmd)} failed "
                                  f"(exit {status}):\n{shlex.join(command)}\n{tail}")
    return library, cpu


def _build(art: Artifacts, cmd: list[str], extra: tuple[str, ...], target: Path) -> None:
    work = target.parent / f".build-{target.stem}-{os.getpid()}"
    shutil.rmtree(work, ignore_errors=True)
    try:
        work.mkdir()
        units = art.c_sources()
        size_kb = sum(p.stat().st_size for p in units) / 1e3
        with _Progress(f"compiling {art.robot} ({len(units)} C units, {size_kb:.0f} kB) "
                       f"once into {target.parent}"):
            library, cpu = _compile(art, cmd, extra, work)
        data = library.read_bytes()
        record = {"size": len(data), "sha256": hashlib.sha256(data).hexdigest(),
                  "command": cmd + list(CFLAGS) + list(extra), "compiler_cpu_s": cpu}
        _fsync_write(work / "record.json", (json.dumps(record) + "\n").encode())
        with open(library, "rb") as f:
            os.fsync(f.fileno())
        os.replace(library, target)
        os.replace(work / "record.json", _record(target))
        with contextlib.suppress(OSError):
            dir_fd = os.open(target.parent, os.O_RDONLY)
            try:
                os.fsync(dir_fd)
            finally:
                os.close(dir_fd)
    except OSError as exc:
        raise CompilerUnavailable(f"cannot write the compile cache {target.parent} "
                                  f"({exc.strerror})") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)


def shared_library(art: Artifacts, extra_flags: tuple[str, ...] = ()) -> Path:
    """Path of the compiled library of ``art``, building it if the cache has no sound one.

    The robot's sources are first checked against the sha256 its manifest records."""
    art.check_files(".c", ".h")
    cmd = compiler_command()
    if cmd is None:
        raise CompilerUnavailable(_no_compiler_reason())
    folder = _usable_cache()
    target = folder / f"lib{art.robot}-{_key(art, cmd, extra_flags)}.so"
    if verified(target):
        _mark_used(target)
        return target
    if target in _FAILED:  # do not run a failing compiler again for every load
        raise _FAILED[target]
    with _locked(target.with_suffix(".lock"), art.robot):
        if verified(target):  # built by the process we waited for
            return target
        if target.exists():
            notice(f"cache entry {target} failed its size/sha256 check; rebuilding it")
        _sweep(folder)
        try:
            _build(art, cmd, extra_flags, target)
        except CompilerUnavailable as exc:
            _FAILED[target] = exc
            raise
    prune(folder, art.robot)
    return target


def open_library(path: Path) -> ctypes.CDLL:
    """``ctypes.CDLL`` of ``path``; a library that does not load raises `CompilerUnavailable`
    naming the compiler that built it."""
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        cc = shlex.join(compiler_command() or [])
        raise CompilerUnavailable(f"cannot load {path} built with {cc} ({exc})") from None


def load_library(art: Artifacts) -> ctypes.CDLL:
    """The robot's shared library, compiled into the cache first if needed."""
    return open_library(shared_library(art))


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
        self.library = open_library(path)
        sizes = [ctypes.c_longlong() for _ in range(4)]
        getattr(self.library, f"{name}_work")(*(ctypes.byref(v) for v in sizes))
        self.n_arg, self.n_res, self.n_iw, self.n_w = (max(int(v.value), 1) for v in sizes)
        self.sizes_in = [fn.numel_in(i) for i in range(fn.n_in())]
        self.sizes_out = [fn.numel_out(i) for i in range(fn.n_out())]
        self.entry = getattr(self.library, name)
        self.entry.argtypes = None  # called with prepared ctypes objects only
        self.entry.restype = ctypes.c_int

    def bind(self) -> BoundCall:
        """A call with its argument and output arrays allocated once, for repeated calls."""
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
        """Evaluate into the bound output arrays; `ArtifactError` on a non-zero status."""
        status = self._entry(*self._args)
        if status != 0:
            raise ArtifactError(f"{self.compiled.name} returned {status}")
