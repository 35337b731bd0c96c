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


# The body of one of CasADi's evaluation functions (up to its closing brace in column 0).
_BODY = re.compile(r"^static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)^\}$", re.M | re.S)
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_WRITE = re.compile(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=")
ZERO_INPUT = "cso_zero_input"


class CasadiPrintError(Exception):
    """CasADi's C is not in the form the rewrite below was written for."""


def _hoisted(body: str) -> tuple[str, int]:
    """One function body with its NULL tests hoisted (:func:`hoist_null_tests`), and the
    length of the zero input it needs (0: none)."""
    reads = [(int(i), int(k)) for i, k in _READ.findall(body)]
    outputs = set(re.findall(r"res\[(\d+)\]", body))
    if not reads and not _WRITE.search(body):
        return body, 0                       # an MX wrapper: calls and casadi_copy only
    if re.search(r"\b[xr]\d+\b", body):
        raise CasadiPrintError("a variable named like the hoisted pointers (x<i>, r0)")
    text = _READ.sub(r"x\1[\2]", body)
    head = "".join(f"  const casadi_real* x{i} = arg[{i}] ? arg[{i}] : {ZERO_INPUT};\n"
                   for i in sorted({i for i, _ in reads}))
    if outputs == {"0"}:  # one output: a NULL res[0] asks for nothing, so nothing is done
        text = _WRITE.sub(r"r0[\1]=", text)
        head += "  casadi_real* r0 = res[0];\n  if (r0 == 0) return 0;\n"
    if re.search(r"arg\[\d+\]\s*(?:\?|!=)" + (r"|res\[" if outputs == {"0"} else ""),
                 text.split("\n", 1)[1]):
        raise CasadiPrintError("a NULL test of another form is left")
    first, rest = text.split("\n", 1)        # the (void) line stays first
    return f"{first}\n{head}{rest}", 1 + max((k for _, k in reads), default=-1)


def hoist_null_tests(c_source: str) -> str:
    """``c_source`` with CasADi's per-element NULL tests hoisted to one test per pointer.

    CasADi prints every read of an input as ``arg[i]? arg[i][k] : 0`` and, in functions
    of one output, every write as ``if (res[0]!=0) res[0][k]=…``: a branch per element
    (441 writes and 119 reads in the Kinova's model C). Here each input becomes one
    pointer, ``arg[i]`` or a static array of zeros, and a function of one output returns
    at once when ``res[0]`` is NULL. The conventions are CasADi's (a NULL input reads as
    zeros, a NULL output is not wanted) and, for valid pointers, the loads, stores and
    arithmetic are the same, in the same order. Functions of several outputs keep their
    write tests. Refuses a source where a test of another form is left.
    """
    zeros = 0

    def one(match: re.Match) -> str:
        nonlocal zeros
        body, needed = _hoisted(match.group(1))
        zeros = max(zeros, needed)
        return match.group(0)[:match.start(1) - match.start(0)] + body + "}"

    text = _BODY.sub(one, c_source)
    if not zeros:
        return text
    first = text.index("static int casadi_f")
    return (text[:first] + f"static const casadi_real {ZERO_INPUT}[{zeros}] = {{0}};\n\n"
            + text[first:])


def casadi_sources(unit: str, functions: Mapping[str, ca.Function], real: str = "double",
                   include_math: bool = True, includes: tuple[str, ...] = (),
                   hoist: bool = False) -> dict:
    """``{<unit>.c, <unit>.h}`` of CasADi's CodeGenerator for ``functions`` (in order).

    ``includes`` are extra local headers the unit includes (e.g. a float math map when
    ``include_math`` is off); ``hoist``: :func:`hoist_null_tests`.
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
    c_text = mark_unused_parameters(c_text)
    if hoist:
        c_text = hoist_null_tests(c_text)
    return {f"{unit}.c": c_text.encode(), f"{unit}.h": h_text.encode()}
