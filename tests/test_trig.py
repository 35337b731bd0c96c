"""The emitted sin+cos (templates/_sincos.c.j2, constants from cso_codegen/codegen/trig.py).

Compiled with the host C compiler: the fast path against a wider reference (x86-64 long
double for double, float64 for single) on ~200,000 points; beyond the bound libm's own
results for double, and for single the routine's own reduction (Payne-Hanek in integer
arithmetic) held to the same bound up to FLT_MAX (measured 0.72 ulp on ~30,000 points,
the floats nearest multiples of pi/2 among them; glibc's sinf/cosf 0.56); no double
arithmetic and no libm call in the single rendering (x86-64 and Cortex-M4 objects).
Then the constants themselves: polynomial error, Cody–Waite parts, the worst-case reduction.

Error in ulp: |computed − reference| / ulp(RN(reference)), ulp(y) = np.spacing(|y|) in the
target format (2^(e−p+1) for |y| in [2^e, 2^(e+1)), the subnormal spacing below). Results
near zero (cos near π/2, sin near π) are held to the same relative rule: the reduction
keeps r relatively accurate down to the worst cancellation (test_reduction_worst_case).
Measured with the seeded points below: double sin 0.758, cos 0.765 ulp; single sin 0.740,
cos 0.757 ulp (other seeds, and FP contraction with -mfma -ffp-contract=fast, up to 0.767).
The limit asserted is FORMATS[...].max_ulp = 0.77, which the comment above the C states.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import jinja2
import mpmath
import numpy as np
import pytest

from cso_codegen.codegen.trig import FORMATS, fit_polynomial, sincos_constants

TEMPLATES = Path(__file__).resolve().parents[1] / "templates"
CC = shutil.which("cc") or shutil.which("gcc")
WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
SINGLE_WARNINGS = ["-Wdouble-promotion", "-Wfloat-conversion"]
DTYPES = {"double": np.float64, "single": np.float32}
CTYPES = {"double": "double", "single": "float"}

HARNESS = """\
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
{% from "_sincos.c.j2" import sincos %}

typedef {{ ctype }} test_real;

{{ sincos("fast_sincos", "test_real", c) }}

/* argv[1]: x values; argv[2]: per x, fast sin, fast cos, libm sin, libm cos. */
int main(int argc, char **argv)
{
    FILE *in, *out;
    test_real x, v[4];
    if (argc != 3 || (in = fopen(argv[1], "rb")) == NULL || (out = fopen(argv[2], "wb")) == NULL) {
        return 2;
    }
    while (fread(&x, sizeof x, 1, in) == 1) {
        fast_sincos(x, &v[0], &v[1]);
        v[2] = sin{{ c.suffix }}(x);
        v[3] = cos{{ c.suffix }}(x);
        if (fwrite(v, sizeof v[0], 4, out) != 4) {
            return 3;
        }
    }
    return fclose(in) == 0 && fclose(out) == 0 ? 0 : 4;
}
"""

PROBE = """\
#include <math.h>
#include <stdint.h>
#include <string.h>
{% from "_sincos.c.j2" import sincos %}

{{ sincos("fast_sincos", "float", c) }}

void probe(float x, float *s, float *c);
void probe(float x, float *s, float *c) { fast_sincos(x, s, c); }
"""


def _render(source: str, precision: str) -> str:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             trim_blocks=True, lstrip_blocks=True)
    return env.from_string(source).render(c=sincos_constants(precision),
                                          ctype=CTYPES[precision])


def _compile(compiler: str, source: Path, output: Path, flags: list[str],
             libraries: tuple[str, ...] = ()) -> None:
    done = subprocess.run([compiler, *flags, str(source), "-o", str(output), *libraries],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module", params=["double", "single"])
def program(request, tmp_path_factory) -> tuple[str, Path]:
    if CC is None:
        pytest.skip("no C compiler: neither cc nor gcc is on PATH")
    precision = request.param
    directory = tmp_path_factory.mktemp(precision)
    source = directory / "harness.c"
    source.write_text(_render(HARNESS, precision))
    flags = WARNINGS + ["-O2"] + (SINGLE_WARNINGS if precision == "single" else [])
    _compile(CC, source, directory / "harness", flags, ("-lm",))
    return precision, directory / "harness"


def _run(program: Path, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fast sin, fast cos, libm sin, libm cos of x."""
    x.tofile(program.with_suffix(".in"))
    subprocess.run([str(program), str(program.with_suffix(".in")),
                    str(program.with_suffix(".out"))], check=True)
    values = np.fromfile(program.with_suffix(".out"), dtype=x.dtype).reshape(-1, 4)
    return values[:, 0], values[:, 1], values[:, 2], values[:, 3]


def _points(precision: str, rng: np.random.Generator) -> np.ndarray:
    """Uniform on [-B, B], dense near 0, ±3 ulp around multiples of π/4, tiny values."""
    dtype, bound = DTYPES[precision], FORMATS[precision].bound
    wide = np.longdouble if precision == "double" else np.float64
    quarter_pi = np.arctan(wide(1))
    k = np.concatenate([np.arange(-200, 201), rng.integers(-int(bound / quarter_pi),
                                                           int(bound / quarter_pi), 6000)])
    multiples = (k.astype(wide) * quarter_pi).astype(dtype)
    near = [multiples]
    for direction in (np.inf, -np.inf):
        step = multiples
        for _ in range(3):
            step = np.nextafter(step, dtype(direction))
            near.append(step)
    finfo = np.finfo(dtype)
    special = [0.0, finfo.smallest_subnormal, finfo.smallest_normal,
               1e-300 if dtype is np.float64 else 1e-40, 2.0**-30, bound,
               np.nextafter(dtype(bound), dtype(0))]
    sign = rng.choice([-1.0, 1.0], 20_000)
    x = np.concatenate([
        rng.uniform(-bound, bound, 120_000),
        rng.uniform(-1.0, 1.0, 20_000),
        sign * 2.0 ** rng.uniform(-60.0, np.log2(bound), 20_000),
        rng.uniform(-1.0, 1.0, 100) * float(finfo.smallest_normal),
        np.array(special),
        -np.array(special),
    ]).astype(dtype)
    return np.concatenate([x, *near])


def _errors(x: np.ndarray, values: np.ndarray, function: str) -> np.ndarray:
    """Error of values = function(x) in ulp of the correctly rounded result."""
    if x.dtype == np.float64 and np.finfo(np.longdouble).eps >= 1e-18:
        return _errors_mpmath(x[::20], values[::20], function)
    wide = np.float64 if x.dtype == np.float32 else np.longdouble
    reference = getattr(np, function)(x.astype(wide))
    ulp = np.spacing(np.abs(reference.astype(x.dtype))).astype(wide)
    return (np.abs(values.astype(wide) - reference) / ulp).astype(np.float64)


def _errors_mpmath(x: np.ndarray, values: np.ndarray, function: str) -> np.ndarray:
    """As _errors, against mpmath at 80 bits (no 80-bit long double here)."""
    with mpmath.workprec(80):
        exact = [getattr(mpmath, function)(v) for v in x.tolist()]
        return np.array([float(abs(v - e)) / np.spacing(abs(float(e)))
                         for v, e in zip(values.tolist(), exact)])


def test_fast_path_accuracy(program, rng):
    precision, path = program
    x = _points(precision, rng)
    sin, cos, libm_sin, libm_cos = _run(path, x)
    # the fast path is the one measured: it differs from libm in the last bit somewhere
    assert np.any(sin != libm_sin) and np.any(cos != libm_cos)
    limit = FORMATS[precision].max_ulp
    assert _errors(x, sin, "sin").max() <= limit
    assert _errors(x, cos, "cos").max() <= limit
    zero = x == 0
    assert np.array_equal(np.signbit(sin[zero]), np.signbit(x[zero]))  # sin(-0) = -0
    assert np.all(sin[zero] == 0) and np.all(cos[zero] == 1)


def _large(dtype, bound, rng) -> np.ndarray:
    """|x| > B: up to 2^40 B, the floats nearest multiples of pi/2 up to 2^127 (where the
    rest cancels most), the largest float."""
    finfo = np.finfo(dtype)
    k = np.unique(np.concatenate([rng.integers(1, 2**62, 3000, dtype=np.uint64).astype(float)
                                  * 2.0 ** rng.integers(0, 64, 3000),
                                  2.0 ** np.arange(8, 127)]))
    with mpmath.workprec(300):
        multiples = np.array([float(mpmath.mpf(float(v)) * mpmath.pi / 2) for v in k])
    multiples = multiples[multiples < float(finfo.max)].astype(dtype)
    near = [multiples, np.nextafter(multiples, dtype(np.inf)),
            np.nextafter(multiples, dtype(0))]
    large = np.concatenate([
        bound * 2.0 ** rng.uniform(0.0, 40.0, 2000),
        2.0 ** rng.uniform(np.log2(bound), 127.9, 4000),
        [np.nextafter(dtype(bound), dtype(np.inf)), 1e30, float(finfo.max)], *near,
    ]).astype(dtype)
    large = large[large > bound]
    return np.concatenate([large, -large])


def test_slow_path(program, rng):
    """Beyond B: double calls libm (the same bits); single reduces x itself (Payne-Hanek,
    the routine's _large) and meets the fast path's bound, no libm call; inf and NaN give
    NaN."""
    precision, path = program
    dtype, bound = DTYPES[precision], FORMATS[precision].bound
    large = _large(dtype, bound, rng)
    sin, cos, libm_sin, libm_cos = _run(path, large)
    if precision == "double":
        assert np.array_equal(sin.view(f"u{sin.itemsize}"), libm_sin.view(f"u{sin.itemsize}"))
        assert np.array_equal(cos.view(f"u{cos.itemsize}"), libm_cos.view(f"u{cos.itemsize}"))
    else:
        limit = FORMATS[precision].max_ulp
        sin_error = _errors_mpmath_single(large, sin, "sin")
        cos_error = _errors_mpmath_single(large, cos, "cos")
        assert max(sin_error.max(), cos_error.max()) <= limit, (sin_error.max(),
                                                                cos_error.max())
        assert np.any(sin != libm_sin)  # the routine is what was measured
    sin, cos, _, _ = _run(path, np.array([np.inf, -np.inf, np.nan, -np.nan], dtype=dtype))
    assert np.all(np.isnan(sin)) and np.all(np.isnan(cos))


def _errors_mpmath_single(x: np.ndarray, values: np.ndarray, function: str) -> np.ndarray:
    """Error in float ulp of the float nearest function(x), against mpmath at 100 bits
    (x up to 2^128: float64's sin of such an x is exact enough, but slow to trust)."""
    with mpmath.workprec(100):
        exact = [getattr(mpmath, function)(mpmath.mpf(float(v))) for v in x]
        spacing = np.spacing(np.abs(np.array([float(e) for e in exact]).astype(np.float32)))
        return np.array([float(abs(mpmath.mpf(float(v)) - e) / mpmath.mpf(float(u)))
                         for v, e, u in zip(values, exact, spacing)])


def _undefined_symbols(nm: str, obj: Path) -> set[str]:
    out = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


# The single routine calls no libm (its slow path reduces x itself).
FLOAT_LIBM: set[str] = set()


def test_single_has_no_double_arithmetic_x86(tmp_path):
    objdump, nm = shutil.which("objdump"), shutil.which("nm")
    if CC is None or objdump is None or nm is None:
        pytest.skip("needs cc or gcc, objdump and nm (binutils) on PATH")
    source = tmp_path / "probe.c"
    source.write_text(_render(PROBE, "single"))
    _compile(CC, source, tmp_path / "probe.o", WARNINGS + SINGLE_WARNINGS + ["-O2", "-c"])
    listing = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(tmp_path / "probe.o")],
                             capture_output=True, text=True, check=True).stdout
    mnemonics = {line.split("\t")[1].split()[0] for line in listing.splitlines()
                 if re.match(r"\s+[0-9a-f]+:\t\S", line)}
    assert "mulss" in mnemonics
    assert not {m for m in mnemonics if re.search(r"(sd|pd)$|sd2|2sd", m)}
    assert _undefined_symbols(nm, tmp_path / "probe.o") <= FLOAT_LIBM


def test_single_has_no_double_arithmetic_cortex_m4(tmp_path):
    gcc, nm = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-nm")
    if gcc is None or nm is None:
        pytest.skip("arm-none-eabi-gcc / arm-none-eabi-nm not installed")
    source = tmp_path / "probe.c"
    source.write_text(_render(PROBE, "single"))
    flags = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-Os", "-c"]
    _compile(gcc, source, tmp_path / "probe.o", WARNINGS + SINGLE_WARNINGS + flags)
    undefined = _undefined_symbols(nm, tmp_path / "probe.o")
    assert undefined <= FLOAT_LIBM, undefined  # no __aeabi_*, sinf, cosf, fabsf, memcpy


def _value(text: str) -> float:
    """The number a C literal of sincos_constants() denotes."""
    return float(np.float32(text[:-1])) if text.endswith("f") else float(text)


def _values(literals: list[str]) -> list[Fraction]:
    return [Fraction(_value(text)) for text in literals]


def _significant_bits(value: Fraction) -> int:
    numerator = abs(value.numerator)
    return (numerator // (numerator & -numerator)).bit_length()


@pytest.mark.parametrize("precision", ["double", "single"])
def test_literals(precision):
    fmt, c = FORMATS[precision], sincos_constants(precision)
    for text in [*c["sin"], *c["cos"], *c["pio2"], c["two_over_pi"], c["magic"], c["bound"]]:
        if precision == "single":
            assert re.fullmatch(r"-?\d\.\d{8}e[+-]\d\df", text)
            assert text == f"{_value(text):.8e}f"  # 9 digits of a binary32 number
        else:
            value = float(text)
            assert re.fullmatch(r"-?\d\.\d+e[+-]\d\d", text)
            digits = next(d for d in range(1, 18) if float(f"{value:.{d - 1}e}") == value)
            assert text == f"{value:.{max(digits - 1, 1)}e}"  # as few digits as repr
    with mpmath.workprec(200):
        two_over_pi = 2 / mpmath.pi
    with mpmath.workprec(fmt.bits):
        assert _value(c["two_over_pi"]) == float(+two_over_pi)
    assert _value(c["magic"]) == 1.5 * 2.0 ** (fmt.bits - 1)


@pytest.mark.parametrize("precision", ["double", "single"])
def test_polynomials(precision):
    """Relative error below 2^-(p+3) on |r| <= π/4 (2,000 points, mpmath at 160 bits), and
    one coefficient fewer misses that: the degrees are the smallest."""
    fmt, c = FORMATS[precision], sincos_constants(precision)
    target = 2.0 ** -(fmt.bits + 3)
    sin = [_value(text) for text in reversed(c["sin"])]  # highest degree first
    cos = [_value(text) for text in reversed(c["cos"])]
    with mpmath.workprec(160):
        worst = 0.0
        for i in range(1, 1001):
            r = mpmath.pi / 4 * i / 1000
            z = r * r
            s = r + r * z * mpmath.polyval(sin, z)
            cs = 1 - z / 2 + z * z * mpmath.polyval(cos, z)
            worst = max(worst, abs(s / mpmath.sin(r) - 1), abs(cs / mpmath.cos(r) - 1))
    assert worst < target  # odd and even in r: [-π/4, 0) is the mirror image
    for function, count in zip(("sin", "cos"), fmt.counts):
        assert fit_polynomial(function, precision, count - 1)[1] > target


def _pio2(bits: int) -> Fraction:
    """π/2 to within 2^-bits."""
    with mpmath.workprec(bits + 16):
        return Fraction(int(mpmath.nint(mpmath.pi * mpmath.mpf(2) ** (bits - 1))), 2**bits)


@pytest.mark.parametrize("precision", ["double", "single"])
def test_cody_waite_parts(precision):
    """P1, P2 have p - K significant bits (k*P exact for |k| < 2^K), P3 is a p-bit number,
    all are positive (sin(-0) = -0 needs that), P1 + P2 + P3 = π/2 within 2^-(3p - 2K - 2),
    and |x| <= B keeps |k| < 2^K."""
    fmt, c = FORMATS[precision], sincos_constants(precision)
    p1, p2, p3 = _values(c["pio2"])
    assert _significant_bits(p1) <= fmt.bits - fmt.k_bits
    assert _significant_bits(p2) <= fmt.bits - fmt.k_bits
    assert _significant_bits(p3) <= fmt.bits
    assert min(p1, p2, p3) > 0
    assert abs(_pio2(400) - p1 - p2 - p3) <= Fraction(2) ** -(3 * fmt.bits - 2 * fmt.k_bits - 2)
    two_over_pi = _values([c["two_over_pi"]])[0]
    largest = fmt.bound * two_over_pi * (1 + Fraction(2) ** (2 - fmt.bits))
    assert largest < 2**fmt.k_bits - Fraction(1, 2)


@pytest.mark.parametrize("precision", ["double", "single"])
def test_reduction_worst_case(precision):
    """For every |k| < 2^K, the number nearest k·π/2 (the most cancellation for that k):
    k·(π/2 − P1 − P2 − P3) plus the rounding of k·P3 stays below 0.03 ulp of r.
    The other operations are exact or captured in y."""
    fmt = FORMATS[precision]
    scale = 4 * fmt.bits + 64
    half_pi = int(_pio2(scale + 64) * 2**scale)  # all values in units of 2^-scale
    parts = [int(v * 2**scale) for v in _values(sincos_constants(precision)["pio2"])]
    delta = half_pi - sum(parts)

    def rounded(value: int) -> int:  # to fmt.bits significant bits
        shift = abs(value).bit_length() - fmt.bits
        return ((value + (1 << (shift - 1))) >> shift) << shift if shift > 0 else value

    worst = Fraction(0)
    for k in range(1, 2**fmt.k_bits):
        r = rounded(k * half_pi) - k * half_pi
        error = abs(k * delta) + abs(rounded(k * parts[2]) - k * parts[2])
        worst = max(worst, Fraction(error, 1 << (abs(r).bit_length() - fmt.bits)))
    assert worst < Fraction(3, 100)


def test_stored_fits_are_what_the_fit_gives():
    """trig_fits.json, which a derive reads, is what `python -m cso_codegen.codegen.trig
    --refit` writes: every shipped fit recomputed in mpmath equals it bit for bit, inputs
    (range, points, precisions) included."""
    from cso_codegen.codegen import trig

    assert trig.main(["--check"]) == 0
    stored = {(e["function"], e["precision"], e["count"]) for e in
              __import__("json").loads(trig.FITS_FILE.read_text())["fits"]}
    assert stored == set(trig.SHIPPED_FITS)


def test_constants_read_no_fit(monkeypatch):
    """The routines' constants come from the stored fits: no Remez exchange runs while
    the firmware's sin/cos, atan2 and exp constants are made (issue 24: 32 exchanges,
    3–5 s of every derive). A stored fit whose inputs changed is fitted afresh."""
    from cso_codegen.codegen import trig

    monkeypatch.setattr(trig, "_remez", lambda *a: pytest.fail("a Remez exchange ran"))
    trig.fit_polynomial.cache_clear()
    try:
        for precision in ("double", "single"):
            trig.sincos_constants(precision)
        trig.atan2_constants()
        trig.exp_constants()
        calls = []
        monkeypatch.setattr(trig, "refit", lambda *a: calls.append(a) or ((0.0,), 0.0))
        monkeypatch.setattr(trig, "_GRID_POINTS", trig._GRID_POINTS + 1)
        trig.fit_polynomial.cache_clear()
        trig.sincos_constants("double")
        assert calls == [("sin", "double", 6), ("cos", "double", 6)]
    finally:
        trig.fit_polynomial.cache_clear()
