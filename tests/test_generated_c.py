"""The generated C: strict C99 under gcc and clang, and equal to the CasADi functions."""

from __future__ import annotations

import ctypes
import shutil

import numpy as np
import pytest
from conftest import random_configurations
from toolchain import needs_compiler

from cso_codegen.runtime.artifacts import find_artifacts
from cso_codegen.runtime.compiled import shared_library
from cso_codegen.runtime.loader import CompiledFunction, _Ports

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
