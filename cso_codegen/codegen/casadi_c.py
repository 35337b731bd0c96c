"""CasADi's own C for a set of functions, as one translation unit, warning-clean.

Shared by the double-precision model/controller units (emit.py) and the single-precision
controller kernel (firmware.py).
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi as ca

# CasADi prints these signatures; under -Wextra some of their parameters are unused.
_SIGNATURES = (
    re.compile(r"^(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
               r"casadi_int\* iw, casadi_real\* w, int mem\) \{)$", re.M),
    re.compile(r"^(CASADI_SYMBOL_EXPORT void \w+_release\(int mem\) \{)$", re.M),
)
_CASTS = ("  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", "  (void)mem;")


def mark_unused_parameters(c_source: str) -> str:
    """Add ``(void)p;`` to the bodies of CasADi's fixed-signature functions.

    CasADi gives every evaluation function the same five-argument signature whether it
    uses the workspaces or not, so ``-Wextra`` reports unused parameters (casadi#1875).
    Marking them used is the C idiom that keeps the warning on for everything else.
    """
    for pattern, casts in zip(_SIGNATURES, _CASTS):
        c_source = pattern.sub(lambda m, c=casts: m.group(1) + "\n" + c, c_source)
    return c_source


def casadi_sources(unit: str, functions: Mapping[str, ca.Function], real: str = "double",
                   include_math: bool = True, includes: tuple[str, ...] = ()) -> dict:
    """``{<unit>.c, <unit>.h}`` of CasADi's CodeGenerator for ``functions`` (in order).

    ``includes`` are extra local headers the unit includes (e.g. a float math map when
    ``include_math`` is off).
    """
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{unit}.c", {"with_header": True, "casadi_real": real,
                                             "include_math": include_math})
        for header in includes:
            gen.add_include(header, True)
        for fn in functions.values():
            gen.add(fn)
        gen.generate(tmp + os.sep)
        c_text = (Path(tmp) / f"{unit}.c").read_text()
        h_text = (Path(tmp) / f"{unit}.h").read_text()
    return {f"{unit}.c": mark_unused_parameters(c_text).encode(), f"{unit}.h": h_text.encode()}
