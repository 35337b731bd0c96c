"""The generated C: strict C99 under gcc and clang, and equal to the CasADi functions."""

from __future__ import annotations

import ctypes
import shutil

import numpy as np
import pytest
from conftest import random_configurations
from toolchain import needs_compiler

from cso_codegen.runtime.load.artifacts import find_artifacts
from cso_codegen.runtime.load.compiled import shared_library
from cso_codegen.runtime.load.loader import CompiledFunction, _Ports

STRICT = ("-Wall", "-Wextra", "-Wpedantic", "-Werror")
COMPILERS = [c for c in ("gcc", "clang")]


def _inputs(entry, rng, dof):
    args = []
    for port in entry["inputs"]:
        rows, cols = port["shape"]
        if port["name"] == "q":
            args.append(random_configurations(rng, 1, dof)[0])
        elif port["name"] == "gains":
            args.append(rng.uniform(0.05, 30.0, rows))
        elif port["name"] in ("observer_start",):
            args.append(np.array([float(rng.integers(0, 2))]))
        elif port["name"] in ("T", "t"):
            args.append(np.array([rng.uniform(1e-4, 2.0)]))
        else:
            args.append(rng.normal(size=(rows, cols)).squeeze(axis=-1) if cols == 1
                        else rng.normal(size=(rows, cols)))
    return args


@pytest.mark.parametrize("cc", COMPILERS)
@pytest.mark.parametrize("robot_name", ["a465_planar", "two_link_planar"])
def test_generated_c_is_strict_c99_and_matches_casadi(cc, robot_name, casadi_functions,
                                                      descriptions, monkeypatch, rng):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (.ci/run installs it with apt-get)")
    monkeypatch.setenv("CC", cc)
    art = find_artifacts(robot_name)
    lib = ctypes.CDLL(str(shared_library(art, STRICT)))
    dof = descriptions[robot_name].dof
    fns = casadi_functions[robot_name]
    assert {e["name"] for e in art.manifest["functions"]} == set(fns)
    for entry in art.manifest["functions"]:
        compiled = CompiledFunction(lib, _Ports(entry))
        reference = fns[entry["name"]]
        for _ in range(20):
            args = _inputs(entry, rng, dof)
            got = compiled(*args)
            got = got if isinstance(got, tuple) else (got,)
            want = [np.array(r) for r in reference.call(args)]
            assert len(got) == len(want)
            for g, w in zip(got, want):
                np.testing.assert_allclose(g.reshape(w.shape), w, rtol=1e-12, atol=1e-12,
                                           err_msg=f"{robot_name}.{entry['name']} ({cc})")


@needs_compiler
def test_exported_symbols_carry_the_robot_prefix():
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not installed")
    import subprocess

    art = find_artifacts("a465_planar")
    out = subprocess.run([nm, "-D", "--defined-only", str(shared_library(art))],
                         capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if " T " in line]
    assert symbols, "no exported functions found"
    strays = [s for s in symbols if not s.startswith("a465_planar_") and not s.startswith("_")]
    assert strays == []


def _raw_call(lib, symbol: str, fn, args, null_in=(), null_out=()):
    """Call CasADi's evaluation entry ``symbol`` of ``lib`` directly; (status, outputs),
    the outputs pre-filled with a sentinel so that what was not written shows."""
    n_in, n_out = fn.n_in(), fn.n_out()
    dbl_p = ctypes.POINTER(ctypes.c_double)
    keep = [np.ascontiguousarray(a, dtype=float).ravel(order="F") for a in args]
    outs = [np.full(fn.nnz_out(i), 7.5) for i in range(n_out)]
    sz_arg, sz_res, sz_iw, sz_w = fn.sz_arg(), fn.sz_res(), fn.sz_iw(), fn.sz_w()
    arg = (dbl_p * max(sz_arg, n_in))()
    res = (dbl_p * max(sz_res, n_out))()
    for i in range(n_in):
        arg[i] = None if i in null_in else keep[i].ctypes.data_as(dbl_p)
    for i in range(n_out):
        res[i] = None if i in null_out else outs[i].ctypes.data_as(dbl_p)
    iw = (ctypes.c_longlong * max(sz_iw, 1))()
    w = (ctypes.c_double * max(sz_w, 1))()
    status = getattr(lib, symbol)(arg, res, iw, w, 0)
    return status, outs


@needs_compiler
def test_hoisted_null_tests_keep_casadis_results_and_conventions(tmp_path, rng):
    """The model unit's hoisted NULL tests (casadi_c.hoist_null_tests) against CasADi's
    own print of the same functions, both compiled: the same bits for valid pointers, a
    NULL input reads as zeros, a NULL output is left alone, in every function of the a465
    (SX functions, MX wrappers and the two-output ``singularity``)."""
    import subprocess

    import casadi as ca

    from cso_codegen.codegen.casadi_c import casadi_sources
    from cso_codegen.runtime.load.compiled import compiler

    art = find_artifacts("a465")
    fns = {f.name(): f for f in ca.FileDeserializer(str(art.folder / "functions.casadi")).unpack()}
    model = {e["symbol"]: fns[e["symbol"]] for e in art.manifest["functions"]
             if e["unit"] == "a465_model"}
    plain = casadi_sources("plain_model", model)["plain_model.c"]
    hoisted = (art.folder / "a465_model.c").read_bytes()
    assert b"]? arg[" not in hoisted and b"]? arg[" in plain
    libs = []
    for name, text in (("plain", plain), ("hoisted", hoisted)):
        (tmp_path / f"{name}.c").write_bytes(text)
        subprocess.run([compiler(), "-std=c99", "-O1", "-fPIC", "-shared", *STRICT,
                        "-o", str(tmp_path / f"{name}.so"), str(tmp_path / f"{name}.c"), "-lm"],
                       check=True)
        libs.append(ctypes.CDLL(str(tmp_path / f"{name}.so")))
    for symbol, fn in model.items():
        for lib in libs:
            getattr(lib, symbol).restype = ctypes.c_int
        for _trial in range(4):
            args = [rng.normal(size=fn.size_in(i)) for i in range(fn.n_in())]
            cases = [((), ())] + [((i,), ()) for i in range(fn.n_in())] + [((), (0,))]
            for null_in, null_out in cases:
                (s1, o1), (s2, o2) = (_raw_call(lib, symbol, fn, args, null_in, null_out)
                                      for lib in libs)
                assert s1 == s2 == 0, symbol
                for a, b in zip(o1, o2):
                    np.testing.assert_array_equal(a, b, err_msg=f"{symbol} {null_in} {null_out}")
            # and CasADi's own meaning of a NULL input: zeros
            zeroed = [np.zeros_like(a) if i == 0 else a for i, a in enumerate(args)]
            _, o_null = _raw_call(libs[1], symbol, fn, args, null_in=(0,))
            want = [np.array(r).ravel(order="F") for r in fn.call(zeroed)]
            for a, b in zip(o_null, want):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=symbol)
            _, o_skip = _raw_call(libs[1], symbol, fn, args, null_out=(0,))
            assert np.all(o_skip[0] == 7.5), f"{symbol}: a NULL output was written"


def _system_include_dirs(cc: str) -> list[str]:
    """The folders ``cc`` searches for ``#include <…>``, from its own -v report."""
    import subprocess

    out = subprocess.run([cc, "-xc", "-E", "-v", "-"], input="", capture_output=True,
                         text=True).stderr
    lines = out.split("#include <...> search starts here:")[1].split("End of search list.")[0]
    return [line.strip() for line in lines.splitlines() if line.strip()]


@pytest.mark.parametrize("cc", ["gcc", "clang", "arm-none-eabi-gcc",
                                "riscv64-unknown-elf-gcc"])
def test_no_system_header_name_ends_in_a_generated_suffix(cc):
    """Every generated header is <robot><suffix>.h: with no system header named
    *<suffix>.h, no robot name can shadow one (a robot "features" once took glibc's
    <features.h>)."""
    import os

    from cso_codegen.codegen.emit import HEADER_SUFFIXES

    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed (.ci/run installs it with apt-get)")
    clashes = []
    for folder in _system_include_dirs(cc):
        for root, _, names in os.walk(folder):
            clashes += [os.path.join(root, n) for n in names
                        if n.endswith(".h") and n[:-2].endswith(HEADER_SUFFIXES)]
    assert not clashes, clashes


def test_every_generated_header_carries_a_suffix():
    from cso_codegen.codegen.emit import HEADER_SUFFIXES

    for folder in sorted(p for p in (find_artifacts("a465").folder.parent).iterdir()
                         if (p / "manifest.json").is_file()):
        robot = folder.name
        for header in folder.rglob("*.h"):
            if header.parent != folder:  # demo/, target/: the example programs' own
                continue
            stem = header.name[:-2]
            assert stem.startswith(robot) and stem[len(robot):] in HEADER_SUFFIXES, header


@needs_compiler
@pytest.mark.parametrize("name", ["features", "math", "stdio"])
def test_a_robot_named_like_a_system_header_compiles(name, tmp_path, descriptions):
    """A robot called features, math or stdio derives and its C builds and loads."""
    import subprocess
    import sys

    import derive

    spec = derive.shipped_descriptions()["two_link_planar"].read_text()
    assert 'name = "two_link_planar"' in spec
    (tmp_path / f"{name}.toml").write_text(spec.replace('name = "two_link_planar"',
                                                        f'name = "{name}"'))
    subprocess.run([sys.executable, "-m", "derive", "--quiet", "--spec",
                    str(tmp_path / f"{name}.toml"), "--out", str(tmp_path / "gen")],
                   check=True, capture_output=True)
    from cso_codegen.runtime.load.loader import load_robot

    robot = load_robot(name, backend="compiled", root=tmp_path / "gen")
    assert robot.fk(np.zeros(2)).shape == (2,)
