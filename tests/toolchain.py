"""What the machine running the tests has: a C compiler or not.

Without one (no $CC, no cc/gcc/clang on PATH: `cso_codegen.runtime.load.compiled.compiler`),
the maths, controller, plant and experiment tests run on the serialized backend
(`BACKEND`), and the tests that build C are skipped with `NO_COMPILER` as the reason.
"""

from __future__ import annotations

import pytest

from cso_codegen.runtime.load.compiled import compiler

HAS_COMPILER = compiler() is not None
BACKEND = "compiled" if HAS_COMPILER else "serialized"
NO_COMPILER = "" if HAS_COMPILER else (
    "no C compiler ($CC unset or missing, no cc/gcc/clang on PATH)")
needs_compiler = pytest.mark.compiler
