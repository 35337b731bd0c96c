"""The double firmware's own atan2 (templates/_atan2.c.j2 ``atan2_double``, constants from
cso_codegen/codegen/trig.py), which <robot>_double_math.h puts in place of libm's atan2
in the double kernels when <ROBOT>_CSO_OWN_MATH is defined (the firmware builds).

Compiled with the host C compiler and checked against mpmath's atan2 at 120 bits on
~150,000 pairs: every angle in all four quadrants, magnitudes from 2^-1074 to 2^1023,
ratios near 0, 2^-30 (where the polynomial starts), 1/2 (where the reduction starts), 1
and the axes, subnormals, both arguments beyond 2^500 or below 2^-500 (the scaled
products). Error in ulp of the double nearest the reference (np.spacing). The limit
asserted is ATAN2_DOUBLE_MAX_ULP, which the comment above the C states, and it is tight
(the measured worst is within 0.05 of it). Then every case of C99 F.9.1.4 (signed
zeros, infinities, NaN), bit for bit; mutants of the routine (arguments swapped, a term
or a correction dropped) fail these checks; no libm call and no soft-float helper on
the Cortex-M7.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest
from float_routines import build, render

from cso_codegen.codegen.trig import (
    ATAN2_DOUBLE_MAX_ULP,
    ATAN_DOUBLE_COUNT,
    atan2_double_constants,
    fit_polynomial,
)

SOURCE = """\
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
{% from "_atan2.c.j2" import atan2_double %}

{{ atan2_double("own_atan2", c) }}

double probe(double y, double x);
double probe(double y, double x) { return own_atan2(y, x); }
{% if main %}

/* argv[1]: (y, x) double pairs; argv[2]: per pair, own atan2 and libm atan2. */
int main(int argc, char **argv)
{
    FILE *in, *out;
    double v[2], r[2];
    if (argc != 3 || (in = fopen(argv[1], "rb")) == NULL || (out = fopen(argv[2], "wb")) == NULL) {
        return 2;
    }
    while (fread(v, sizeof v[0], 2, in) == 2) {
        r[0] = own_atan2(v[0], v[1]);
        r[1] = atan2(v[0], v[1]);
        if (fwrite(r, sizeof r[0], 2, out) != 2) {
            return 3;
        }
    }
    return fclose(in) == 0 && fclose(out) == 0 ? 0 : 4;
}
{% endif %}
"""


def render_source(main: bool, mutate=None) -> str:
    text = render(SOURCE, c=atan2_double_constants(), main=main)
    return mutate(text) if mutate else text


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    return build(tmp_path_factory.mktemp("atan2_double"), render_source(main=True))


def run(program: Path, y: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(own, libm) atan2(y, x)."""
    np.stack([y, x], axis=1).astype(np.float64).tofile(program.with_suffix(".in"))
    subprocess.run([str(program), str(program.with_suffix(".in")),
                    str(program.with_suffix(".out"))], check=True)
    values = np.fromfile(program.with_suffix(".out"), dtype=np.float64).reshape(-1, 2)
    return values[:, 0], values[:, 1]


def points(rng: np.random.Generator, n: int = 40_000) -> tuple[np.ndarray, np.ndarray]:
    angle = rng.uniform(-np.pi, np.pi, n)
    size = 2.0 ** rng.uniform(-60.0, 60.0, n)
    wide = 2.0 ** rng.uniform(-1070.0, 1020.0, (2, n // 4))  # any two magnitudes
    big = 2.0 ** rng.uniform(500.0, 1023.0, n // 8)
    small = 2.0 ** rng.uniform(-1074.0, -500.0, n // 8)
    m = n // 8
    near = {1.0: 1e-12, 0.5: 1e-12, 2.0 ** -30: 2.0 ** -60}
    ys, xs = [size * np.sin(angle), wide[0], big, small, big * rng.uniform(0.01, 1, n // 8),
              small * rng.uniform(0.01, 1, n // 8)], [size * np.cos(angle), wide[1],
                                                      big[::-1], small[::-1], big, small]
    for ratio, spread in near.items():  # t on both sides of 1, 1/2, 2^-30
        t = ratio * (1 + rng.uniform(-1, 1, m) * spread / ratio)
        scale = 2.0 ** rng.uniform(-20, 20, m)
        ys.append(t * scale)
        xs.append(scale)
    ys.append(rng.uniform(0, 1, m))  # t in [0, 1]
    xs.append(np.ones(m))
    ys.append(np.ones(m))
    xs.append(rng.uniform(0, 1, m))
    y, x = np.concatenate(ys), np.concatenate(xs)
    signs = rng.integers(0, 4, y.size)  # every quadrant
    y = np.where(signs & 1, -y, y)
    x = np.where(signs & 2, -x, x)
    return y, x


def ulp_errors(result: np.ndarray, reference: list) -> np.ndarray:
    """|result - reference| in ulp of the double nearest reference (mpmath values)."""
    spacing = np.spacing(np.abs(np.array([float(r) for r in reference])))
    with mpmath.workprec(120):  # the ratio in mpmath: a subnormal difference would round
        return np.array([float(abs(mpmath.mpf(float(v)) - r) / mpmath.mpf(float(u)))
                         for v, r, u in zip(result, reference, spacing)])


def reference(y: np.ndarray, x: np.ndarray) -> list:
    """atan2 at 120 bits; mpmath has no -0, so the sign of y is applied after."""
    with mpmath.workprec(120):
        return [(-1 if math.copysign(1.0, a) < 0 else 1)
                * mpmath.atan2(mpmath.mpf(abs(float(a))), mpmath.mpf(float(b)))
                for a, b in zip(y, x)]


def worst_error(program: Path, y: np.ndarray, x: np.ndarray) -> float:
    own, _ = run(program, y, x)
    return float(ulp_errors(own, reference(y, x)).max())


@pytest.fixture(scope="module")
def measured(program):
    y, x = points(np.random.default_rng(20062))
    own, libm = run(program, y, x)
    return y, x, own, libm, ulp_errors(own, reference(y, x))


def test_accuracy(measured):
    y, x, own, libm, error = measured
    assert error.max() <= ATAN2_DOUBLE_MAX_ULP
    assert error.max() > ATAN2_DOUBLE_MAX_ULP - 0.05  # the bound is tight
    assert np.any(own != libm)  # the routine is what was measured


# (y, x, expected) of C99 F.9.1.4, and finite cases whose answer is exact in double.
PI, PIO2, PIO4 = math.pi, math.pi / 2, math.pi / 4
INF, NAN = math.inf, math.nan
ANNEX_F = [
    (0.0, -0.0, PI), (-0.0, -0.0, -PI), (0.0, 0.0, 0.0), (-0.0, 0.0, -0.0),
    (0.0, -1.0, PI), (-0.0, -1.0, -PI), (0.0, -INF, PI), (-0.0, -INF, -PI),
    (0.0, 1.0, 0.0), (-0.0, 1.0, -0.0), (0.0, INF, 0.0), (-0.0, INF, -0.0),
    (-1.0, 0.0, -PIO2), (-1.0, -0.0, -PIO2), (1.0, 0.0, PIO2), (1.0, -0.0, PIO2),
    (5e-324, 0.0, PIO2), (-5e-324, -0.0, -PIO2), (1e308, 0.0, PIO2),
    (1.0, -INF, PI), (-1.0, -INF, -PI), (1.0, INF, 0.0), (-1.0, INF, -0.0),
    (INF, 1.0, PIO2), (-INF, 1.0, -PIO2), (INF, -1.0, PIO2), (-INF, -1e308, -PIO2),
    (INF, 0.0, PIO2), (-INF, -0.0, -PIO2),
    (INF, -INF, 3 * PI / 4), (-INF, -INF, -3 * PI / 4), (INF, INF, PIO4), (-INF, INF, -PIO4),
    (1.0, 1.0, PIO4), (-3.0, 3.0, -PIO4), (2.0, -2.0, 3 * PI / 4), (-7e300, -7e300, -3 * PI / 4),
    (5e-324, 5e-324, PIO4), (1.7976931348623157e308, 1.7976931348623157e308, PIO4),
    (5e-324, 1.0, 5e-324), (-1e-310, 1.0, -1e-310), (1e-300, 1e8, 1e-308),
    (1e-300, -1.0, PI), (1.0, 1e-300, PIO2), (-1.0, -1e-300, -PIO2)]
NAN_CASES = [(NAN, 1.0), (1.0, NAN), (NAN, NAN), (NAN, INF), (-INF, NAN), (NAN, 0.0),
             (-0.0, NAN)]


def annex_f_failures(program: Path) -> list:
    y, x, expected = (np.array(c) for c in zip(*ANNEX_F))
    own, _ = run(program, y, x)
    wrong = [(a, b, e, o) for a, b, e, o in zip(y, x, expected, own)
             if not (o == e and np.signbit(o) == np.signbit(e))]
    y, x = (np.array(c) for c in zip(*NAN_CASES))
    own, _ = run(program, y, x)
    return wrong + [(a, b, "nan", o) for a, b, o in zip(y, x, own) if not np.isnan(o)]


def test_annex_f_cases(program):
    """3π/4, π/2 and π are the doubles nearest (correctly rounded); 1e-300/1e8 = 1e-308
    as the division rounds (atan t = t there)."""
    assert 3 * PI / 4 == float(mpmath.mpf(3) * mpmath.pi / 4)
    assert annex_f_failures(program) == []


MUTANTS = {
    "arguments swapped": lambda s: s.replace("return own_atan2(v[0], v[1])",
                                             "return own_atan2(v[1], v[0])").replace(
        "r[0] = own_atan2(v[0], v[1]);", "r[0] = own_atan2(v[1], v[0]);"),
    "last coefficient dropped": lambda s: _drop_first_horner(s),
    "division error tl dropped": lambda s: s.replace("lo = lo + tl / (1.0 + z);", ""),
    "reduced error dropped": lambda s: s.replace(
        "tl = (((nh - q) - qe) + (tl - u * sl)) / sh;",
        "tl = (tl + 0.0 * (((nh - q) - qe) - u * sl)) / sh;"),
    "low parts of the constants dropped": lambda s: s.replace(
        "+ (pieces[index][1] + lo));", "+ lo);"),
    "x < 0 read as x <= 0": lambda s: s.replace("neg = (int)(bx >> 63);",
                                                "neg = x < 0.0 || (x == 0.0 && 0);"),
    "sign of y dropped": lambda s: s.replace("bx |= sign;", "bx |= sign & 0u;"),
}


def _drop_first_horner(text: str) -> str:
    """The highest coefficient of A removed (the polynomial one degree shorter)."""
    lines = text.splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if line.strip().startswith("poly = poly"))
    coefficient = lines[first].split("+")[-1].strip().rstrip(";")
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("poly = ")
                 and "poly *" not in line)
    lines[start] = lines[start].split("=")[0] + f"= {coefficient};\n"
    del lines[first]
    return "".join(lines)


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_a_mutant_fails_the_checks(tmp_path, mutant):
    mutated = render_source(main=True, mutate=MUTANTS[mutant])
    assert mutated != render_source(main=True), mutant
    program = build(tmp_path, mutated)
    y, x = points(np.random.default_rng(20063), n=4_000)
    failures = annex_f_failures(program)
    assert failures or worst_error(program, y, x) > ATAN2_DOUBLE_MAX_ULP, mutant


def test_polynomial():
    """Relative error of atan t = t + t·z·A(z) below 2^-56 (an eighth of an ulp) on
    [0, 1/2] (2,000 points, mpmath at 160 bits)."""
    c = atan2_double_constants()
    a = [float(text) for text in reversed(c["atan"])]
    assert len(a) == ATAN_DOUBLE_COUNT
    with mpmath.workprec(160):
        worst = max(abs((t + t * t * t * mpmath.polyval(a, t * t)) / mpmath.atan(t) - 1)
                    for t in (mpmath.mpf(i) / 4000 for i in range(1, 2001)))
    assert worst < 2.0 ** -56
    assert fit_polynomial("atan", "double", ATAN_DOUBLE_COUNT)[1] < 2.0 ** -56


def test_constant_pieces():
    c = atan2_double_constants()
    with mpmath.workprec(200):
        for (hi, lo), k in zip(c["pieces"], (0, 1, 2, 1, 4, 3, 2, 3)):
            value = k * mpmath.pi / 4
            assert float(hi) == float(value)
            assert abs(mpmath.mpf(float(hi)) + mpmath.mpf(float(lo)) - value) < 2.0 ** -105


# Builds that must give the reference build's bits (gcc -O2 on this machine): both
# compilers at -O0/-O2/-Os, contraction off explicitly, an FMA machine (gcc in ISO C99
# mode does not contract, clang is held off by the routine's pragma), 32-bit x86 with SSE.
VARIANTS = [(cc, opt, extra) for cc in ("gcc", "clang") for opt in ("-O0", "-O2", "-Os")
            for extra in ((), ("-ffp-contract=off",), ("-march=haswell",),
                          ("-m32", "-msse2", "-mfpmath=sse"))]


def same_bits_everywhere(tmp_path: Path, text: str, inputs: np.ndarray) -> list:
    """The (cc, opt, flags) builds of ``text`` whose own column differs from gcc -O2's on
    ``inputs`` (a harness reading doubles and writing (own, libm) pairs); skipped builds
    (no compiler, no 32-bit libraries, no FMA on this CPU for the haswell build) are left
    out."""
    import shutil

    from float_routines import FLAGS

    def built(cc, opt, extra, name):
        exe = tmp_path / name
        (tmp_path / "harness.c").write_text(text)
        done = subprocess.run([cc, *FLAGS, opt, *extra, str(tmp_path / "harness.c"), "-o",
                               str(exe), "-lm"], capture_output=True, text=True)
        return exe if done.returncode == 0 else None

    def own(exe):
        inputs.astype(np.float64).tofile(tmp_path / "in")
        done = subprocess.run([str(exe), str(tmp_path / "in"), str(tmp_path / "out")])
        if done.returncode != 0:  # e.g. SIGILL: no FMA here
            return None
        return np.fromfile(tmp_path / "out", dtype=np.float64).reshape(-1, 2)[:, 0]

    reference = own(built("gcc", "-O2", (), "reference"))
    differ, compared = [], 0
    for k, (cc, opt, extra) in enumerate(VARIANTS):
        if shutil.which(cc) is None:
            continue
        exe = built(cc, opt, extra, f"variant{k}")
        result = own(exe) if exe else None
        compared += result is not None
        if result is not None and not np.array_equal(result.view(np.uint64),
                                                     reference.view(np.uint64)):
            differ.append((cc, opt, extra))
    assert compared >= len(VARIANTS) // 4, "too few of the builds could be made here"
    return differ


def test_the_same_bits_from_every_compiler_and_flag(tmp_path):
    y, x = points(np.random.default_rng(20066), n=20_000)
    y = np.concatenate([y, np.array([c[0] for c in ANNEX_F])])
    x = np.concatenate([x, np.array([c[1] for c in ANNEX_F])])
    assert same_bits_everywhere(tmp_path, render_source(main=True),
                                np.stack([y, x], axis=1).ravel()) == []


def test_no_libm_and_no_soft_float_on_the_cortex_m7(tmp_path):
    """The routine compiled for the M7 (FPv5-D16, -Os) leaves nothing undefined: no libm
    call, no __aeabi_* helper (the double FPU does the arithmetic)."""
    import shutil

    gcc, nm = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-nm")
    if gcc is None or nm is None:
        pytest.skip("arm-none-eabi-gcc / arm-none-eabi-nm not installed")
    from float_routines import FLAGS

    (tmp_path / "probe.c").write_text(render_source(main=False))
    subprocess.run([gcc, *FLAGS, "-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16",
                    "-mfloat-abi=hard", "-Os", "-c", str(tmp_path / "probe.c"), "-o",
                    str(tmp_path / "probe.o")], check=True)
    out = subprocess.run([nm, "-u", str(tmp_path / "probe.o")], capture_output=True,
                         text=True, check=True).stdout
    assert {line.split()[-1] for line in out.splitlines() if line.strip()} <= {"memcpy"}
