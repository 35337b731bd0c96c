"""The compiled backend's cache and loader (issue "Trust" 5, 6, 7, 12; "Compact" 11.5;
"Tests" 16.16, 17): a bad cache entry is rebuilt, never mapped; a killed build leaves
nothing; a hand-edited source or a manifest that disagrees with the C is refused; no
compiler or no cache falls back to the serialized backend, saying so once; a second
process waits for the first one's build; in-process caches follow the artifacts' content.

These tests use caches of their own (they break entries on purpose) and the smallest
robot, two_link_planar.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cso_codegen import load_robot
from cso_codegen.runtime.load import compiled
from cso_codegen.runtime.load.artifacts import ArtifactError, find_artifacts

ROOT = Path(__file__).resolve().parents[1]
ROBOT = "two_link_planar"
HAS_CC = compiled.compiler() is not None
needs_cc = pytest.mark.skipif(not HAS_CC, reason="no C compiler")


def run_load(cache: Path, *, env=None, backend="compiled", timeout=300, **popen):
    code = (f"from cso_codegen import load_robot\n"
            f"r = load_robot({ROBOT!r}, backend={backend!r})\n"
            f"print(r.backend, r.fk([0.1, 0.2]).tolist())\n")
    full = dict(os.environ, CSO_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT), **(env or {}))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=full, timeout=timeout, **popen)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A cache holding a sound entry of two_link_planar (copied by the tests below)."""
    if not HAS_CC:
        pytest.skip("no C compiler")
    cache = tmp_path_factory.mktemp("cache")
    result = run_load(cache)
    assert result.returncode == 0, result.stderr
    return cache


def copy_cache(built: Path, tmp_path: Path) -> tuple[Path, Path]:
    cache = tmp_path / "cache"
    shutil.copytree(built, cache)
    (entry,) = cache.glob(f"lib{ROBOT}-*.so")
    return cache, entry


CACHE_CORPUS = ROOT / "tests" / "corpus" / "cache"


def damage_cases():
    for i, case in enumerate(tomllib.loads((CACHE_CORPUS / "cases.toml").read_text())["case"]):
        yield pytest.param(case, id=f"{i}-{case.get('library') or case.get('record')}")


@needs_cc
@pytest.mark.parametrize("case", list(damage_cases()))
def test_a_damaged_entry_is_rebuilt_not_mapped(built, tmp_path, case):
    """tests/corpus/cache: a truncated library killed Python with SIGBUS on every later
    load; none of these entries may be mapped."""
    cache, entry = copy_cache(built, tmp_path)
    data = entry.read_bytes()
    record = entry.with_suffix(".json")
    if "library" in case:
        entry.write_bytes(data[:len(data) // 2] if case["library"] == "half"
                          else (CACHE_CORPUS / case["library"]).read_bytes())
    elif case["record"] == "missing":
        record.unlink(missing_ok=True)
    else:
        record.write_bytes((CACHE_CORPUS / case["record"]).read_bytes())
    result = run_load(cache)
    assert result.returncode == 0, (result.returncode, result.stderr)
    assert case["message"] in result.stderr
    assert compiled.verified(entry)


@needs_cc
def test_a_killed_build_leaves_nothing_behind(tmp_path):
    """A killed compile left a zero-byte tmp*.so in the cache, for ever."""
    cache = tmp_path / "cache"
    started = tmp_path / "started"
    wrapper = tmp_path / "slowcc"
    wrapper.write_text(f"#!/bin/sh\ntouch {started}\nsleep 60\nexec gcc \"$@\"\n")
    wrapper.chmod(0o755)
    code = f"from cso_codegen import load_robot\nload_robot({ROBOT!r}, backend='compiled')\n"
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ, CSO_CACHE_DIR=str(cache), CC=str(wrapper),
                                     PYTHONPATH=str(ROOT)))
    try:
        deadline = time.monotonic() + 120
        while not started.exists():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert list(cache.iterdir())  # the killed build left something
    result = run_load(cache)
    assert result.returncode == 0, result.stderr
    left = sorted(p.name for p in cache.iterdir())
    assert not [n for n in left if n.startswith(("tmp", ".build-"))], left
    assert all(compiled.verified(p) for p in cache.glob("*.so"))


def _wait_for(condition, what: str, procs, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        assert all(p.poll() is None for p in procs), f"a process ended before {what}"
        time.sleep(0.05)


@needs_cc
def test_a_second_process_waits_for_the_first_ones_build(tmp_path):
    """Two processes on one cold entry: one compile (one link), the other waits. The
    first one's link is held until the second one says it is waiting."""
    cache, log, release = tmp_path / "cache", tmp_path / "links.log", tmp_path / "release"
    wrapper = tmp_path / "cc"
    wrapper.write_text("#!/bin/sh\ncase \" $* \" in *\" -shared \"*) "
                       f"echo \"$*\" >> {log}; while [ ! -e {release} ]; do sleep 0.05; "
                       "done;; esac\nexec gcc \"$@\"\n")
    wrapper.chmod(0o755)
    env = dict(os.environ, CSO_CACHE_DIR=str(cache), CC=str(wrapper), PYTHONPATH=str(ROOT))
    code = (f"from cso_codegen import load_robot\n"
            f"print(load_robot({ROBOT!r}, backend='compiled').fk([0.1, 0.2]).tolist())\n")
    errs = [tmp_path / f"err{i}" for i in range(2)]
    procs = []
    try:
        for i, err in enumerate(errs):
            with open(err, "w") as f:
                procs.append(subprocess.Popen([sys.executable, "-c", code], env=env,
                                              text=True, stdout=subprocess.PIPE, stderr=f))
            if i == 0:
                _wait_for(log.exists, "the first link", procs)
        _wait_for(lambda: "waiting for another process" in errs[1].read_text(),
                  "the second process to wait", procs)
        release.touch()
        outs = [p.communicate(timeout=300)[0] for p in procs]
    finally:
        release.touch()
        for p in procs:
            p.kill() if p.poll() is None else None
    assert [p.returncode for p in procs] == [0, 0], [e.read_text() for e in errs]
    assert outs[0] == outs[1]
    links = [line for line in log.read_text().splitlines() if f".build-lib{ROBOT}-" in line]
    assert len(links) == 1, log.read_text()
    assert f"compiling {ROBOT} (" in errs[0].read_text()  # the progress line after 1 s
    assert f"waiting for another process compiling {ROBOT}" in errs[1].read_text()


def copy_robot(tmp_path: Path) -> Path:
    root = tmp_path / "generated"
    shutil.copytree(find_artifacts(ROBOT).folder, root / ROBOT)
    return root


@pytest.mark.parametrize("backend", ["compiled", "serialized", "auto"])
def test_a_hand_edited_file_is_refused(tmp_path, backend):
    """An edited .c was compiled and used silently (the serialized backend still gave
    the old numbers)."""
    if backend != "serialized" and not HAS_CC:
        pytest.skip("no C compiler")
    root = copy_robot(tmp_path)
    edited = root / ROBOT / (f"{ROBOT}_model.c" if backend != "serialized"
                             else "functions.casadi")
    with open(edited, "ab") as f:
        f.write(b"\n/* tuned by hand */\n" if edited.suffix == ".c" else b"\0")
    with pytest.raises(ArtifactError, match=f"{edited.name}: its sha256 is not the one "
                                            f"manifest.json records"):
        load_robot(ROBOT, backend=backend, root=root)


@pytest.mark.parametrize("backend", ["compiled", "serialized"])
@pytest.mark.parametrize("port, shape", [("outputs", [1, 1]), ("inputs", [1, 1]),
                                         ("outputs", [2, 5])])
def test_a_manifest_that_disagrees_with_the_c_is_refused(tmp_path, backend, port, shape):
    """A smaller output shape in manifest.json made the C write past the buffer."""
    if backend == "compiled" and not HAS_CC:
        pytest.skip("no C compiler")
    root = copy_robot(tmp_path)
    path = root / ROBOT / "manifest.json"
    manifest = json.loads(path.read_text())
    fk = next(e for e in manifest["functions"] if e["name"] == "fk")
    fk[port][0]["shape"] = shape
    path.write_text(json.dumps(manifest))
    with pytest.raises(ArtifactError, match=r"function fk: .*(shape|disagree)"):
        load_robot(ROBOT, backend=backend, root=root)


@pytest.fixture
def fresh_notices(monkeypatch):
    monkeypatch.setattr(compiled, "_SAID", set(), raising=False)


def _load_twice(capsys):
    first = load_robot(ROBOT)
    said = capsys.readouterr().err
    second = load_robot(ROBOT)
    return first, second, said, capsys.readouterr().err


@pytest.mark.parametrize("case", ["cache_is_a_file", "cache_not_creatable", "cc_false",
                                  "cc_missing", "no_compiler", "cc_with_flags"])
def test_no_compiled_backend_falls_back_to_serialized_and_says_so_once(
        tmp_path, monkeypatch, capsys, fresh_notices, case):
    if case.startswith("cache") and not HAS_CC:
        pytest.skip("no C compiler: the cache is never reached")
    cache = tmp_path / "cache"
    if case == "cache_is_a_file":
        cache.write_text("not a folder")
    elif case == "cache_not_creatable":
        cache = Path("/sys/cso-codegen-cache") if os.geteuid() == 0 else tmp_path / "ro/c"
        if os.geteuid() != 0:
            cache.parent.mkdir()
            cache.parent.chmod(0o555)
    monkeypatch.setenv("CSO_CACHE_DIR", str(cache))
    expected = {"cache_is_a_file": "is not a folder", "cache_not_creatable": "cannot be created",
                "cc_false": "failed (exit 1)", "cc_missing": "names no program",
                "no_compiler": "no C compiler found", "cc_with_flags": "gcc -m32"}[case]
    if case == "cc_false":
        monkeypatch.setenv("CC", "false")
    elif case == "cc_missing":
        monkeypatch.setenv("CC", "/nonexistent/cc")
    elif case == "no_compiler":
        monkeypatch.delenv("CC", raising=False)
        monkeypatch.setenv("PATH", str(tmp_path))
    elif case == "cc_with_flags":
        if not HAS_CC or shutil.which("gcc") is None:
            pytest.skip("no gcc")
        probe = tmp_path / "m32.c"
        probe.write_text("int f(void) { return 1; }\n")
        if subprocess.run(["gcc", "-m32", "-shared", "-fPIC", "-o", str(tmp_path / "m.so"),
                           str(probe)], capture_output=True).returncode == 0:
            pytest.skip("this gcc builds 32-bit libraries: -m32 would load... nowhere")
        monkeypatch.setenv("CC", "gcc -m32")
    first, second, said, said_again = _load_twice(capsys)
    assert first.backend == second.backend == "serialized"
    assert expected in said and "using the serialized backend" in said, said
    assert said_again == ""
    np.testing.assert_allclose(first.fk([0.1, 0.2]), second.fk([0.1, 0.2]))
    with pytest.raises(compiled.CompilerUnavailable, match=re.escape(expected)):
        load_robot(ROBOT, backend="compiled")


@pytest.mark.parametrize("name", ["../generated/a465_planar", "/etc", "a465_planar/..",
                                  "", "a b"])
def test_robot_names_are_not_paths(name):
    with pytest.raises(ArtifactError, match="must be an identifier"):
        load_robot(name)


def _doubled_dynamics(folder: Path) -> None:
    """Regenerate in place with forward_dynamics doubled, the description unchanged."""
    import casadi as ca

    path = folder / "functions.casadi"
    functions = ca.FileDeserializer(str(path)).unpack()
    out = []
    for fn in functions:
        if fn.name().endswith("_forward_dynamics"):
            args = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
            fn = ca.Function(fn.name(), args, [2 * fn(*args)],
                             fn.name_in(), fn.name_out())
        out.append(fn)
    writer = ca.FileSerializer(str(path))
    writer.pack(out)
    del writer
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"]["functions.casadi"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (folder / "manifest.json").write_text(json.dumps(manifest))


def test_in_process_graphs_follow_the_artifacts_content(tmp_path):
    """plant._GRAPHS was keyed by the description hash: a regeneration in one process
    served the old plant."""
    from cso_codegen.runtime.loop.plant import Plant

    root = copy_robot(tmp_path)

    def one_sample():
        robot = load_robot(ROBOT, backend="serialized", root=root)
        plant = Plant(robot, coulomb=False, dt=1e-3, quantize=False, backend="vm")
        plant.reset(np.array([0.3, -0.5]))
        plant.step(np.array([1.0, -2.0]))
        return plant.qd.copy()

    before = one_sample()
    _doubled_dynamics(root / ROBOT)
    after = one_sample()
    # q̈ doubled: one RK4 sample of q̇ nearly doubles (exactly only if q̈ were constant)
    np.testing.assert_allclose(after, 2 * before, rtol=1e-2)


def test_tests_never_use_the_users_cache(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "CSO_CACHE_DIR"}
    env.update(HOME=str(tmp_path), XDG_CACHE_HOME=str(tmp_path / ".cache"),
               PYTHONPATH=str(ROOT))
    code = ("import sys; sys.path.insert(0, 'tests'); import conftest\n"
            "from cso_codegen.runtime.load.compiled import cache_dir; print(cache_dir())")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, text=True,
                         capture_output=True, check=True).stdout.strip()
    assert not Path(out).is_relative_to(tmp_path), out


def test_tests_share_one_compile_cache():
    """A fresh cache per test recompiled the six-axis model again and again; the key
    holds the sources, the compiler and the flags, so one cache serves every test."""
    own = {"conftest.py", Path(__file__).name}
    setters = [p.name for p in sorted((ROOT / "tests").glob("*.py"))
               if p.name not in own and "CSO_CACHE_DIR" in p.read_text()]
    assert setters == []


def test_simulate_without_a_working_compiler(tmp_path, monkeypatch, capsys, fresh_notices):
    """CC=false: the robot falls back to serialized, the Python loop runs; the compiled
    loop cannot be built and says so (exit 2), without a traceback."""
    from cso_codegen.runtime.loop import closed_loop, plant
    from cso_codegen.runtime.show.simulate import main

    # A loop another test compiled earlier in this process would be reused (the memo is
    # per process and structure, not per $CC): start from none.
    monkeypatch.setattr(closed_loop, "_LOOPS", {})
    monkeypatch.setattr(plant, "_COMPILED", {})
    monkeypatch.setenv("CC", "false")
    monkeypatch.setenv("CSO_CACHE_DIR", str(tmp_path / "cache"))
    status = main(["--engine", "compiled", "--skip-preflight", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert "using the serialized backend" in err
    assert "error: observer: compiling" in err and "(--engine python needs no compiler)" in err
    assert not (tmp_path / "o").exists()


def _fake_entry(cache: Path, name: str, key: str, age_s: float) -> Path:
    lib = cache / f"lib{name}-{key}.so"
    for part in (lib, lib.with_suffix(".json"), lib.with_suffix(".lock")):
        part.write_bytes(b"x")
    stamp = time.time() - age_s
    os.utime(lib, (stamp, stamp))
    return lib


def test_the_cache_keeps_the_most_recently_used_entries_per_name(tmp_path):
    """prune(): beyond `keep` entries of one name the least recently used go, with their
    record and lock; other names, and files that are not entries, are left alone."""
    keys = [f"{i:020x}" for i in range(6)]
    libs = [_fake_entry(tmp_path, ROBOT, key, age_s=100.0 * i) for i, key in enumerate(keys)]
    other = _fake_entry(tmp_path, ROBOT + "_batch", keys[0], age_s=1e6)
    stray = tmp_path / f"lib{ROBOT}-notakey.so"
    stray.write_bytes(b"x")
    removed = compiled.prune(tmp_path, ROBOT, keep=4)
    assert sorted(removed) == sorted(libs[4:])  # the two oldest
    for lib in libs[4:]:
        assert not lib.exists() and not lib.with_suffix(".json").exists()
        assert not lib.with_suffix(".lock").exists()
    assert all(lib.exists() and lib.with_suffix(".json").exists() for lib in libs[:4])
    assert other.exists() and stray.exists()
    assert compiled.prune(tmp_path, ROBOT, keep=4) == []


@needs_cc
def test_a_load_marks_its_entry_used_and_a_build_prunes(built, tmp_path, monkeypatch):
    """A cache hit refreshes the entry's time, so a build that prunes keeps it; the
    build prunes the oldest entries of its own name."""
    cache, entry = copy_cache(built, tmp_path)
    old = time.time() - 1e5
    os.utime(entry, (old, old))
    stale = [_fake_entry(cache, ROBOT, f"{i:020x}", age_s=1e4 + i) for i in range(3)]
    assert run_load(cache).returncode == 0  # a hit
    assert entry.stat().st_mtime > old + 1e4
    monkeypatch.setattr(compiled, "CACHE_KEEP", 2)
    monkeypatch.setenv("CSO_CACHE_DIR", str(cache))
    art = find_artifacts(ROBOT)
    target = compiled.shared_library(art, ("-DCSO_TEST_PRUNE",))  # a new entry: a build
    assert target.exists() and entry.exists()  # the two most recently used
    assert not any(lib.exists() for lib in stale)
