"""Constants of the emitted sin+cos routine (``templates/_sincos.c.j2``), of the float
kernels' atan2 (``templates/_atan2.c.j2``) and exp (``templates/_expf.c.j2``), and of the
double firmware's atan2 and exp (``atan2_double``, ``templates/_exp.c.j2``; the comment
above ATAN_DOUBLE_COUNT), computed here.

The routine reduces x to r + y = x − k·π/2 (k the nearest integer to x·2/π, |r| ≤ π/4,
y the rounding error of r) and evaluates

    sin r ≈ r + r³·S(r²),    cos r ≈ 1 − r²/2 + r⁴·C(r²)

with first-order corrections for y, then takes ±sin/±cos by k mod 4.

Polynomials: minimax in relative error, by a Remez exchange on 400 Chebyshev points in
mpmath at 160 bits, over |r| ≤ π/4 + 2^(1−p)·B (x·2/π rounds, so k can miss by one near
a half-integer). The coefficients are rounded to the target format (p = 53 or 24 bits) one
at a time, lowest first, refitting the rest after each. The degrees are the smallest whose
error stays below 2^−(p+3), an eighth of an ulp: 6 + 6 coefficients for double, 3 + 3 for
single.

The fits are constants: ``trig_fits.json`` beside this module holds every shipped one
(coefficients and errors as hex floats, exact) with the inputs that produced it (range,
points, working and target precision), and :func:`fit_polynomial` reads it, so a derive
does no mpmath work. ``python -m cso_codegen.codegen.trig --refit`` recomputes and writes
it; ``--check`` recomputes and compares bit for bit (tests/test_trig.py runs it).

Reduction (Cody–Waite): π/2 ≈ P1 + P2 + P3, where P1 and P2 are truncated to p − K
significant bits, so k·P1 and k·P2 are exact for |k| < 2^K, and P3 is the remainder rounded
to p bits (the last product is rounded once either way; a full P3 keeps K more bits of π/2).
All three are positive, which the C relies on for sin(−0) = −0. The hard inputs are the
floating-point numbers nearest a multiple of π/2, where r cancels down to 2^−60.5 (double,
k = 29) or 2^−27.8 (single, k = 161). Over all of them with |k| < 2^K the reduction error
stays below 0.03 ulp of r for K = 18 (double) and K = 7 (single); K = 19 reaches 7 ulp,
K = 8 (single) 1.1 ulp. B is a tidy value below (2^K − 1/2)·π/2: 4e5 for double, 200 for
single; beyond it the double routine calls libm, and the single one reduces x itself
(Payne–Hanek in integer arithmetic with LARGE_BITS bits of 2/π, ``{name}_large``; no
libm, so no float build links newlib's sinf/cosf and the soft-float double helpers the
M7's pulls in): 0.72 ulp up to FLT_MAX (tests/test_trig.py).

Measured (tests/test_trig.py, ~205,000 points each): at most 0.77 ulp for double and for
single; glibc 2.36's sin and cos reach 0.56 ulp on the same points. Cost of the double
function on x86-64 (gcc 12 -O2, callgrind, 1,000 calls on [−3, 3]): 92.5 instructions per
call, against 122 for glibc's sincos (140 with the call through the PLT). The quadrant is
picked by two ifs; a switch took 93.3, selects 94.5, integer sign masks 109.

atan2 (single precision; the float kernel's atan2 of the Euler angles): t = min/max
of |x|, |y| in [0, 1] (one division), atan t = t + t·z·A(z) with z = t², A minimax in
relative error on the same kind of grid (1,000 points) with 9 coefficients: 0.044·2^−24,
below an eighth of an ulp. Then π/2 − a where |y| > |x|, π − that where x < 0, π/2 and π
each as a float plus the float nearest the rest, and the sign of y. Measured
(tests/test_atan2.py, ~600,000 pairs): at most 1.55 ulp, where |y| ≈ |x| (the error of a
and the rounding of π/2 − a add); zero, inf and NaN arguments go to libm's atan2f. On the
Cortex-M4F (-Os) about 57 instructions a call, newlib's atan2f about 110.
"""

from __future__ import annotations

import functools
import json
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import mpmath
import numpy as np

_WORK_BITS = 160
_GRID_POINTS = 400
_ATAN_GRID_POINTS = 1000  # with 400 points, or with 8 coefficients, the exchange cycles
ATAN_COUNT = 9  # coefficients of A (single): error 0.044·2^−24 on [0, 1]
ATAN2_MAX_ULP = 1.6  # measured by tests/test_atan2.py, which asserts it

# exp (single precision only: the float firmware's exp(−k T) and, through
# <robot>_float_math.h, any exp of its kernels). x = k·ln 2 + r, k the nearest integer to
# x/ln 2 (|k| ≤ 126 for |x| ≤ EXP_BOUND, so 2^k is a normal float built from its bits),
# ln 2 ≈ L1 + L2 + L3 with L1, L2 truncated to 24 − 8 bits (k·L1, k·L2 exact), r the
# rounded difference and y its error; exp(r + y) ≈ 1 + r + r²·E(r) + y·(1 + r), E minimax
# in the relative error of the result on |r| ≤ ln 2 / 2 (+ the slack of a k rounded from
# x/ln 2 computed in float). Beyond EXP_BOUND (overflow, subnormal results), inf and NaN:
# libm's expf.
EXP_BOUND = 87.0
EXP_K_BITS = 8
EXP_COUNT = 5  # coefficients of E (single): error below 2^-27 on the range
EXP_MAX_ULP = 0.9  # tests/test_expf.py asserts it; measured 0.82 (glibc's expf: 0.50)

# The double firmware's own atan2 and exp (templates/_atan2.c.j2 atan2_double,
# templates/_exp.c.j2): IEEE operations only, no libm, so the double build gives the same
# bits on every IEEE-754 machine (glibc's and newlib's atan2 and exp differ in the last
# bit). atan2: t = min/max of |x|, |y| with its division error tl (an exact product,
# Dekker's, from a Veltkamp split), t > 1/2 reduced to u = (t - 1)/(t + 1) (atan t =
# pi/4 + atan u, |u| <= 1/3, u again with its error), atan = t + (tl/(1 + z) + t*z*A(z)),
# z = t^2, A minimax on t in [0, 1/2]; the constant (0, pi/4, pi/2, 3pi/4, pi as hi + lo)
# added as a double-double, one rounding at the end. exp: x = k ln 2 + r as for the float
# one (ln 2 in three parts, L1 and L2 truncated to 53 - 11 bits), exp r = 1 + r + z/2 +
# z^2*C(z) + r*z*S(z), z = r^2, S and C minimax for sinh and cosh (a fit of E in r as
# the float one has does not converge in double: the exchange cycles), 1 + r as an exact
# sum; 2^k in two factors where it is not a normal double (overflow to inf, subnormal
# results rounded once).
ATAN_DOUBLE_COUNT = 12  # coefficients of A (double): error 2^-57.8 on [0, 1/2]
ATAN2_DOUBLE_MAX_ULP = 0.75  # tests/test_atan2_double.py asserts it; measured 0.73 (glibc: 0.52)
EXP_DOUBLE_LOW, EXP_DOUBLE_HIGH = -746.0, 710.0  # beyond: +0 and inf (as exp rounds)
EXP_DOUBLE_K_BITS = 11  # |k| <= 1077 < 2^11
EXP_DOUBLE_COUNTS = (5, 4)  # coefficients of S and C: errors 2^-61.7 and 2^-57.4
EXP_DOUBLE_MAX_ULP = 0.75  # tests/test_exp_double.py asserts it; measured 0.73 (glibc: 0.50)


@dataclass(frozen=True)
class Format:
    """One precision of the routine: its parameters and its measured accuracy."""

    bits: int  # significand bits p
    k_bits: int  # K: the fast path has |k| < 2^K
    bound: float  # B
    counts: tuple[int, int]  # coefficients of S and C
    max_ulp: float  # measured over the fast range by tests/test_trig.py, which asserts it
    suffix: str  # of the libm names: fabs, sin, cos or fabsf, sinf, cosf
    uint: str  # the unsigned integer type as wide as the format


FORMATS = {
    "double": Format(53, 18, 4e5, (6, 6), 0.77, "", "uint64_t"),
    "single": Format(24, 7, 200.0, (3, 3), 0.77, "f", "uint32_t"),
}


def _round(value: mpmath.mpf, bits: int) -> mpmath.mpf:
    with mpmath.workprec(bits):
        return +value


def _truncate(value: mpmath.mpf, bits: int) -> mpmath.mpf:
    mantissa, exponent = mpmath.frexp(value)
    return mpmath.ldexp(mpmath.floor(mpmath.ldexp(mantissa, bits)), exponent - bits)


def _literal(value: float, fmt: Format) -> str:
    """A C literal of ``value``, which must be representable in ``fmt``."""
    if fmt.bits == 24:
        assert struct.unpack("f", struct.pack("f", value))[0] == value
        return f"{value:.8e}f"
    digits = next(d for d in range(1, 18) if float(f"{value:.{d - 1}e}") == value)
    return f"{value:.{max(digits - 1, 1)}e}"


def _remez(z: list, target: list, weight: list, powers: list[int]) -> tuple[list, mpmath.mpf]:
    """Minimize max |weight·(target − Σ c_j z^j)| over the grid z; coefficients, error."""
    m, n = len(powers), len(z)
    table = [[zi**j for j in powers] for zi in z]
    ref = [round(i * (n - 1) / m) for i in range(m + 1)]
    for _ in range(50):
        a = mpmath.matrix([table[i] + [(-1) ** row / weight[i]] for row, i in enumerate(ref)])
        solution = mpmath.lu_solve(a, mpmath.matrix([target[i] for i in ref]))
        coefficients, level = [solution[i] for i in range(m)], abs(solution[m])
        error = [w * (t - mpmath.fdot(coefficients, row))
                 for w, t, row in zip(weight, target, table)]
        worst = max(abs(e) for e in error)
        extrema: list[int] = []  # the largest |error| of each run of one sign
        for i, e in enumerate(error):
            if extrema and (e > 0) == (error[extrema[-1]] > 0):
                if abs(e) > abs(error[extrema[-1]]):
                    extrema[-1] = i
            else:
                extrema.append(i)
        while len(extrema) > m + 1:
            extrema.pop(0 if abs(error[extrema[0]]) < abs(error[extrema[-1]]) else -1)
        if len(extrema) < m + 1 or worst <= level * (1 + mpmath.mpf(2) ** -10):
            return coefficients, worst
        ref = extrema
    raise RuntimeError("the Remez exchange did not converge")


def _fit_inputs(function: str, precision: str) -> dict:
    """What a fit of ``function`` in ``precision`` is made from: the variable and its
    range (``domain``, in terms of ``bound`` and ``bits``), the Chebyshev ``points`` and
    the working precision. Stored with the coefficients (``FITS_FILE``); a stored fit
    whose inputs are no longer these is not used."""
    fmt = FORMATS[precision]
    if function == "atan":
        return {"domain": "z = t^2, t in [0, 1/2]" if precision == "double"
                else "z = t^2, t in [0, 1]", "points": _ATAN_GRID_POINTS,
                "work_bits": _WORK_BITS, "bits": fmt.bits}
    if function in ("sinh", "cosh"):
        return {"domain": "z = r^2, |r| <= ln(2)/2 + 2^(1-bits)*bound",
                "bound": -EXP_DOUBLE_LOW, "points": _GRID_POINTS, "work_bits": _WORK_BITS,
                "bits": fmt.bits}
    if function == "exp":
        return {"domain": "r in [-R, R], R = ln(2)/2 + 2^(1-bits)*bound",
                "bound": EXP_BOUND, "points": _GRID_POINTS, "work_bits": _WORK_BITS,
                "bits": fmt.bits}
    return {"domain": "z = r^2, |r| <= pi/4 + 2^(1-bits)*bound", "bound": fmt.bound,
            "points": _GRID_POINTS, "work_bits": _WORK_BITS, "bits": fmt.bits}


def refit(function: str, precision: str, count: int) -> tuple[tuple[float, ...], float]:
    """The fit itself (mpmath, about a second each): ``count`` coefficients rounded to
    ``precision``, lowest degree first, and the largest weighted error on the grid.

    ``function``: "sin" (S), "cos" (C), "atan" (A), "exp" (E, exp(r) = 1 + r + r²·E(r)),
    "sinh" (sinh r = r + r·z·S(z)) or "cosh" (cosh r = 1 + z/2 + z²·C(z)); errors relative
    to sin r, cos r, atan t, exp r, sinh r, cosh r."""
    inputs = _fit_inputs(function, precision)
    bits, points = inputs["bits"], inputs["points"]
    with mpmath.workprec(inputs["work_bits"]):
        if function == "exp":
            radius = mpmath.log(2) / 2 + mpmath.mpf(2) ** (1 - bits) * inputs["bound"]
            r = [radius * mpmath.cos(mpmath.pi * (i + 0.5) / points)
                 for i in range(points)]  # an even count: r = 0 is not on the grid
            exact = [(mpmath.exp(ri) - 1 - ri) / ri**2 for ri in r]
            weight = [ri**2 / mpmath.exp(ri) for ri in r]
            return _fit_rounded(r, exact, weight, count, bits)
        if function == "atan":
            radius = mpmath.mpf(1) / (2 if precision == "double" else 1)
        elif function in ("sinh", "cosh"):
            radius = mpmath.log(2) / 2 + mpmath.mpf(2) ** (1 - bits) * inputs["bound"]
        else:
            radius = mpmath.pi / 4 + inputs["bound"] * mpmath.mpf(2) ** (1 - bits)
        z = [radius**2 * (1 - mpmath.cos(mpmath.pi * (i + 0.5) / points)) / 2
             for i in range(points)]
        r = [mpmath.sqrt(zi) for zi in z]
        if function == "sin":
            exact = [(mpmath.sin(ri) - ri) / (ri * zi) for ri, zi in zip(r, z)]
            weight = [ri * zi / mpmath.sin(ri) for ri, zi in zip(r, z)]
        elif function == "atan":
            exact = [(mpmath.atan(ri) - ri) / (ri * zi) for ri, zi in zip(r, z)]
            weight = [ri * zi / mpmath.atan(ri) for ri, zi in zip(r, z)]
        elif function == "sinh":
            exact = [(mpmath.sinh(ri) - ri) / (ri * zi) for ri, zi in zip(r, z)]
            weight = [ri * zi / mpmath.sinh(ri) for ri, zi in zip(r, z)]
        elif function == "cosh":
            exact = [(mpmath.cosh(ri) - 1 - zi / 2) / zi**2 for ri, zi in zip(r, z)]
            weight = [zi**2 / mpmath.cosh(ri) for ri, zi in zip(r, z)]
        else:
            exact = [(mpmath.cos(ri) - 1 + zi / 2) / zi**2 for ri, zi in zip(r, z)]
            weight = [zi**2 / mpmath.cos(ri) for ri, zi in zip(r, z)]
        return _fit_rounded(z, exact, weight, count, bits)


#: The fits the emitted routines use: (function, precision, coefficient count).
SHIPPED_FITS = (("sin", "double", FORMATS["double"].counts[0]),
                ("cos", "double", FORMATS["double"].counts[1]),
                ("sin", "single", FORMATS["single"].counts[0]),
                ("cos", "single", FORMATS["single"].counts[1]),
                ("atan", "single", ATAN_COUNT),
                ("exp", "single", EXP_COUNT),
                ("atan", "double", ATAN_DOUBLE_COUNT),
                ("sinh", "double", EXP_DOUBLE_COUNTS[0]),
                ("cosh", "double", EXP_DOUBLE_COUNTS[1]))
#: Their coefficients and errors with the inputs that produced them, as exact hex floats:
#: written by ``python -m cso_codegen.codegen.trig --refit``, compared bit for bit with a
#: fresh fit by ``--check`` (tests/test_trig.py runs it).
FITS_FILE = Path(__file__).resolve().parent / "trig_fits.json"


def _fit_record(function: str, precision: str, count: int,
                fit: tuple[tuple[float, ...], float]) -> dict:
    return {"function": function, "precision": precision, "count": count,
            **_fit_inputs(function, precision),
            "coefficients": [c.hex() for c in fit[0]], "error": fit[1].hex()}


@functools.cache
def _stored() -> dict[tuple[str, str, int], dict]:
    data = json.loads(FITS_FILE.read_text())
    return {(e["function"], e["precision"], e["count"]): e for e in data["fits"]}


@functools.cache
def fit_polynomial(function: str, precision: str, count: int) -> tuple[tuple[float, ...], float]:
    """S (``function`` "sin"), C ("cos"), A ("atan"), E ("exp"), S ("sinh") or C ("cosh")
    with ``count`` coefficients rounded to ``precision``, lowest degree first, and its
    maximum weighted error on the grid: the stored fit (``FITS_FILE``) when its inputs are those of
    today's :func:`_fit_inputs`, else :func:`refit`."""
    entry = _stored().get((function, precision, count))
    if entry is None or any(entry[k] != v for k, v in _fit_inputs(function, precision).items()):
        return refit(function, precision, count)
    return (tuple(float.fromhex(c) for c in entry["coefficients"]),
            float.fromhex(entry["error"]))


def fits_document() -> dict:
    """``FITS_FILE``'s content computed afresh (every fit of ``SHIPPED_FITS``)."""
    return {"about": "Minimax coefficients of cso_codegen/codegen/trig.py (lowest degree "
                     "first, hex floats: exact). Written by `python -m "
                     "cso_codegen.codegen.trig --refit`; `--check` refits and compares.",
            "mpmath": mpmath.__version__,
            "fits": [_fit_record(f, p, n, refit(f, p, n)) for f, p, n in SHIPPED_FITS]}


def _document_text(document: dict) -> str:
    return json.dumps(document, indent=1) + "\n"


def _fit_rounded(grid: list, exact: list, weight: list, count: int, bits: int
                 ) -> tuple[tuple[float, ...], float]:
    """Σ c_j t^j fitted to ``exact`` on ``grid`` in ``weight``-ed error, the coefficients
    rounded to ``bits`` one at a time, lowest first, refitting the rest after each; the
    coefficients and the largest weighted error left."""
    fixed: list[mpmath.mpf] = []
    for j in range(count):
        target = [f - mpmath.polyval(fixed[::-1], t) for f, t in zip(exact, grid)]
        coefficients, _ = _remez(grid, target, weight, list(range(j, count)))
        fixed.append(_round(coefficients[0], bits))
    error = max(abs(w * (f - mpmath.polyval(fixed[::-1], t)))
                for f, w, t in zip(exact, weight, grid))
    return tuple(float(c) for c in fixed), float(error)


def _pio2_parts(fmt: Format) -> tuple[float, float, float]:
    with mpmath.workprec(4 * fmt.bits):
        p1 = _truncate(mpmath.pi / 2, fmt.bits - fmt.k_bits)
        p2 = _truncate(mpmath.pi / 2 - p1, fmt.bits - fmt.k_bits)
        p3 = _round(mpmath.pi / 2 - p1 - p2, fmt.bits)
        return float(p1), float(p2), float(p3)


def sincos_constants(precision: str) -> dict:
    """What ``sincos`` in ``_sincos.c.j2`` needs for ``precision`` ("double" or "single"):
    C literals of that precision (``sin``, ``cos``: S and C lowest degree first; ``pio2``:
    P1, P2, P3; ``two_over_pi``, ``magic`` = 1.5·2^(p−1), ``bound`` = B, ``one``, ``half``),
    the libm ``suffix``, the ``uint`` type for the bits, ``k_bits`` = K and ``max_ulp``."""
    fmt = FORMATS[precision]
    with mpmath.workprec(_WORK_BITS):
        two_over_pi = float(_round(2 / mpmath.pi, fmt.bits))
    sin, cos = (fit_polynomial(f, precision, n)[0] for f, n in zip(("sin", "cos"), fmt.counts))
    out = {
        "sin": [_literal(v, fmt) for v in sin],
        "cos": [_literal(v, fmt) for v in cos],
        "pio2": [_literal(v, fmt) for v in _pio2_parts(fmt)],
        "two_over_pi": _literal(two_over_pi, fmt),
        "magic": _literal(1.5 * 2.0 ** (fmt.bits - 1), fmt),
        "bound": _literal(fmt.bound, fmt),
        "one": _literal(1.0, fmt),
        "half": _literal(0.5, fmt),
        "suffix": fmt.suffix,
        "uint": fmt.uint,
        "k_bits": str(fmt.k_bits),
        "max_ulp": f"{fmt.max_ulp:.2f}",
    }
    if precision == "single":
        out["large"] = large_reduction_constants()
    return out


LARGE_BITS = 224  # bits of 2/pi the single routine's large-argument reduction reads


def large_reduction_constants() -> dict:
    """What ``{name}_large`` in ``_sincos.c.j2`` needs (single precision, |x| > B):
    ``words``: floor(2/pi * 2^LARGE_BITS) as 32-bit words, lowest first, and one zero word
    above; ``pio2``: (hi, lo) floats of pi/2; ``pio2_split``: hi as its top 12 bits and the
    rest (Dekker's product); ``bits`` = LARGE_BITS."""
    fmt = FORMATS["single"]
    with mpmath.workprec(LARGE_BITS + 64):
        value = int(mpmath.floor(2 / mpmath.pi * mpmath.mpf(2) ** LARGE_BITS))
    words = [(value >> (32 * i)) & 0xFFFFFFFF for i in range(LARGE_BITS // 32)] + [0]
    pio2 = _hi_lo(mpmath.pi / 2, fmt)
    hi = float(np.float32(pio2[0][:-1]))
    top = float(_truncate(mpmath.mpf(hi), 12))
    return {"bits": LARGE_BITS, "words": [f"0x{w:08x}u" for w in words], "pio2": pio2,
            "pio2_split": [_literal(top, fmt), _literal(hi - top, fmt)]}


def atan2_constants() -> dict:
    """What ``atan2`` in ``_atan2.c.j2`` needs (single precision only): ``atan``: A lowest
    degree first; ``pio2`` and ``pi``: (hi, lo), hi the float nearest and lo the float
    nearest the rest; ``max`` = FLT_MAX; ``max_ulp`` (module doc)."""
    fmt = FORMATS["single"]
    coefficients, _ = fit_polynomial("atan", "single", ATAN_COUNT)
    parts = []
    with mpmath.workprec(_WORK_BITS):
        for value in (mpmath.pi / 2, mpmath.pi):
            hi = _round(value, fmt.bits)
            parts.append([_literal(float(hi), fmt), _literal(float(_round(value - hi, fmt.bits)),
                                                              fmt)])
    return {"atan": [_literal(v, fmt) for v in coefficients], "pio2": parts[0],
            "pi": parts[1], "max": _literal(float(np.finfo(np.float32).max), fmt),
            "max_ulp": f"{ATAN2_MAX_ULP:.1f}"}




def fit_exp(count: int = EXP_COUNT) -> tuple[tuple[float, ...], float]:
    """E of ``count`` float coefficients, lowest degree first, and its largest error in
    exp(r) = 1 + r + r²·E(r), relative, on the grid (:func:`fit_polynomial` "exp")."""
    return fit_polynomial("exp", "single", count)


def exp_constants() -> dict:
    """What ``expf`` in ``_expf.c.j2`` needs: ``E`` lowest degree first, ``ln2``: L1, L2, L3,
    ``inv_ln2``, ``magic`` = 1.5·2^23, ``bound``, ``one``, ``max_ulp`` (comment above)."""
    fmt = FORMATS["single"]
    coefficients, _ = fit_exp()
    with mpmath.workprec(4 * fmt.bits):
        ln2 = mpmath.log(2)
        l1 = _truncate(ln2, fmt.bits - EXP_K_BITS)
        l2 = _truncate(ln2 - l1, fmt.bits - EXP_K_BITS)
        l3 = _round(ln2 - l1 - l2, fmt.bits)
        inv_ln2 = _round(1 / ln2, fmt.bits)
    return {"E": [_literal(v, fmt) for v in coefficients],
            "ln2": [_literal(float(v), fmt) for v in (l1, l2, l3)],
            "inv_ln2": _literal(float(inv_ln2), fmt), "magic": _literal(1.5 * 2.0**23, fmt),
            "bound": _literal(EXP_BOUND, fmt), "one": _literal(1.0, fmt),
            "max_ulp": f"{EXP_MAX_ULP:.1f}"}


def _hi_lo(value: mpmath.mpf, fmt: Format) -> list[str]:
    """C literals of (hi, lo): hi the ``fmt`` number nearest ``value``, lo the one nearest
    the rest."""
    with mpmath.workprec(_WORK_BITS):
        hi = _round(value, fmt.bits)
        return [_literal(float(hi), fmt), _literal(float(_round(value - hi, fmt.bits)), fmt)]


def atan2_double_constants() -> dict:
    """What ``atan2_double`` in ``_atan2.c.j2`` needs: ``atan``: A lowest degree first;
    ``pieces``: (hi, lo) of 0, pi/4, pi/2, pi/4, pi, 3pi/4, pi/2, 3pi/4 (the constant the
    result adds to +-atan, by 1 (reduced) + 2 (|y| > |x|) + 4 (x < 0)); ``pi``, ``pio2``,
    ``pio4``, ``pi3o4``: the doubles nearest (the cases with zeros and infinities);
    ``max_ulp`` (the comment above ATAN_DOUBLE_COUNT)."""
    fmt = FORMATS["double"]
    coefficients, _ = fit_polynomial("atan", "double", ATAN_DOUBLE_COUNT)
    with mpmath.workprec(_WORK_BITS):
        pi = mpmath.pi
        values = {"zero": mpmath.mpf(0), "pio4": pi / 4, "pio2": pi / 2, "pi3o4": 3 * pi / 4,
                  "pi": pi}
        parts = {k: _hi_lo(v, fmt) for k, v in values.items()}
    order = ("zero", "pio4", "pio2", "pio4", "pi", "pi3o4", "pio2", "pi3o4")
    return {"atan": [_literal(v, fmt) for v in coefficients],
            "pieces": [parts[k] for k in order],
            **{k: parts[k][0] for k in ("pi", "pio2", "pio4", "pi3o4")},
            "max": _literal(float(np.finfo(np.float64).max), fmt),
            "max_ulp": f"{ATAN2_DOUBLE_MAX_ULP:.2f}"}


def exp_double_constants() -> dict:
    """What ``exp_double`` in ``_exp.c.j2`` needs: ``S`` and ``C`` lowest degree first,
    ``ln2``: L1, L2, L3, ``inv_ln2``, ``magic`` = 1.5·2^52, ``low``, ``high``,
    ``max_ulp`` (the comment above ATAN_DOUBLE_COUNT)."""
    fmt = FORMATS["double"]
    sinh = fit_polynomial("sinh", "double", EXP_DOUBLE_COUNTS[0])[0]
    cosh = fit_polynomial("cosh", "double", EXP_DOUBLE_COUNTS[1])[0]
    with mpmath.workprec(4 * fmt.bits):
        ln2 = mpmath.log(2)
        l1 = _truncate(ln2, fmt.bits - EXP_DOUBLE_K_BITS)
        l2 = _truncate(ln2 - l1, fmt.bits - EXP_DOUBLE_K_BITS)
        l3 = _round(ln2 - l1 - l2, fmt.bits)
        inv_ln2 = _round(1 / ln2, fmt.bits)
    return {"S": [_literal(v, fmt) for v in sinh], "C": [_literal(v, fmt) for v in cosh],
            "ln2": [_literal(float(v), fmt) for v in (l1, l2, l3)],
            "inv_ln2": _literal(float(inv_ln2), fmt),
            "magic": _literal(1.5 * 2.0**52, fmt), "low": _literal(EXP_DOUBLE_LOW, fmt),
            "high": _literal(EXP_DOUBLE_HIGH, fmt), "max_ulp": f"{EXP_DOUBLE_MAX_ULP:.2f}"}


def main(argv: list[str] | None = None) -> int:
    """``--refit``: recompute every shipped fit and write ``FITS_FILE``; ``--check``:
    recompute and compare bit for bit with the stored file (exit 1, naming the fits that
    differ)."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m cso_codegen.codegen.trig",
                                     description=main.__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--refit", action="store_true", help="recompute and write")
    action.add_argument("--check", action="store_true", help="recompute and compare")
    args = parser.parse_args(argv)
    fresh = fits_document()
    if args.refit:
        FITS_FILE.write_text(_document_text(fresh))
        print(f"wrote {FITS_FILE}")
        return 0
    stored = json.loads(FITS_FILE.read_text())
    differ = [f"{a['function']} {a['precision']} {a['count']}"
              for a, b in zip(fresh["fits"], stored["fits"]) if a != b]
    if len(fresh["fits"]) != len(stored["fits"]):
        differ.append("the list of fits")
    for line in differ:
        print(f"differs: {line}")
    if not differ:
        print(f"{FITS_FILE.name}: {len(stored['fits'])} fits reproduced bit for bit")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
