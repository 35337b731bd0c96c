"""The double firmware's own exp (templates/_exp.c.j2, constants from
cso_codegen/codegen/trig.py): the double wrapper's exp(−k T) and, through
<robot>_double_math.h with <ROBOT>_CSO_OWN_MATH, any exp of the double kernels.

Compiled with the host C compiler and checked against mpmath's exp at 120 bits on
~100,000 points: all of [−746, 710], the small arguments where exp x ≈ 1 + x, the points
next to each k·ln 2 ± ln 2 / 2 where k switches, the overflow edge and the subnormal
results. Error in ulp of the double nearest the reference (np.spacing). The limit
asserted is EXP_DOUBLE_MAX_ULP, which the comment above the C states, and it is tight.
Then the exact cases, overflow to inf, underflow to +0, NaN; mutants fail.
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
    EXP_DOUBLE_COUNTS,
    EXP_DOUBLE_MAX_ULP,
    exp_double_constants,
    fit_polynomial,
)

SOURCE = """\
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
{% from "_exp.c.j2" import exp_double %}

{{ exp_double("own_exp", c) }}

/* argv[1]: doubles; argv[2]: per double, own exp and libm exp. */
int main(int argc, char **argv)
{
    FILE *in, *out;
    double v, r[2];
    if (argc != 3 || (in = fopen(argv[1], "rb")) == NULL || (out = fopen(argv[2], "wb")) == NULL) {
        return 2;
    }
    while (fread(&v, sizeof v, 1, in) == 1) {
        r[0] = own_exp(v);
        r[1] = exp(v);
        if (fwrite(r, sizeof r[0], 2, out) != 2) {
            return 3;
        }
    }
    return fclose(in) == 0 && fclose(out) == 0 ? 0 : 4;
}
"""


def render_source(mutate=None) -> str:
    text = render(SOURCE, c=exp_double_constants())
    return mutate(text) if mutate else text


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    return build(tmp_path_factory.mktemp("exp_double"), render_source())


def run(program: Path, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(own, libm) exp(x)."""
    x.astype(np.float64).tofile(program.with_suffix(".in"))
    subprocess.run([str(program), str(program.with_suffix(".in")),
                    str(program.with_suffix(".out"))], check=True)
    values = np.fromfile(program.with_suffix(".out"), dtype=np.float64).reshape(-1, 2)
    return values[:, 0], values[:, 1]


def points(rng: np.random.Generator, n: int = 30_000) -> np.ndarray:
    k = rng.integers(-1075, 1024, n // 2).astype(float)
    ln2 = math.log(2)
    edges = np.concatenate([k * ln2 + ln2 / 2 * (1 + rng.uniform(-1e-9, 1e-9, k.size)),
                            k * ln2 - ln2 / 2 * (1 + rng.uniform(-1e-9, 1e-9, k.size))])
    x = np.concatenate([rng.uniform(-745.0, 709.7, n), rng.uniform(-1, 1, n // 2),
                        rng.uniform(-1e-3, 1e-3, n // 4) * 2.0 ** rng.uniform(-50, 0, n // 4),
                        rng.uniform(-0.4, 0.4, n // 2), edges,
                        rng.uniform(709.0, 709.78, n // 8), rng.uniform(-745.1, -708.0, n // 4)])
    return x[(x >= -745.13) & (x <= 709.78)]


def ulp_errors(result: np.ndarray, x: np.ndarray) -> np.ndarray:
    with mpmath.workprec(120):
        reference = [mpmath.exp(mpmath.mpf(float(v))) for v in x]
        spacing = np.spacing(np.array([float(r) for r in reference]))
        return np.array([float(abs(mpmath.mpf(float(v)) - r) / mpmath.mpf(float(u)))
                         for v, r, u in zip(result, reference, spacing)])


def special_failures(program: Path) -> list:
    cases = [(0.0, 1.0), (-0.0, 1.0), (1e-300, 1.0), (-1e-300, 1.0), (5e-324, 1.0),
             (710.0, math.inf), (709.79, math.inf), (1e10, math.inf), (math.inf, math.inf),
             (-746.0, 0.0), (-745.14, 0.0), (-1e10, 0.0), (-math.inf, 0.0),
             (-745.13, 5e-324), (-744.44, 5e-324), (-740.0, 85 * 5e-324),
             (math.log(2), 2.0), (1.0, math.e), (709.78, 1.7928227943945155e308)]
    x, expected = (np.array(c) for c in zip(*cases))
    own, _ = run(program, x)
    wrong = [(a, e, o) for a, e, o in zip(x, expected, own)
             if not (o == e and not np.signbit(o))]
    own, _ = run(program, np.array([math.nan, -math.nan]))
    return wrong + [("nan", o) for o in own if not np.isnan(o)]


@pytest.fixture(scope="module")
def measured(program):
    x = points(np.random.default_rng(20064))
    own, libm = run(program, x)
    return x, own, libm, ulp_errors(own, x)


def test_accuracy(measured):
    x, own, libm, error = measured
    assert error.max() <= EXP_DOUBLE_MAX_ULP
    assert error.max() > EXP_DOUBLE_MAX_ULP - 0.05  # the bound is tight
    assert np.any(own != libm)  # the routine is what was measured


def test_exact_and_limit_cases(program):
    """exp 0 = 1, 1 + tiny, exp(ln 2) = 2 and e rounded, the largest finite result
    below the overflow edge, the smallest subnormals (correctly rounded), inf beyond the
    overflow edge, +0 beyond the underflow edge, NaN."""
    assert special_failures(program) == []


MUTANTS = {
    "rounding error y dropped": lambda s: s.replace("result = y * h;", "result = 0.0 * y;"),
    "exact sum error hl dropped": lambda s: s.replace("result = h + (hl + ",
                                                      "result = h + (0.0 * hl + "),
    "odd part dropped": lambda s: s.replace("odd = odd * ps;", "odd = 0.0;"),
    "ln2 third part dropped": lambda s: s.replace(" - k * ", " - 0.0 * "),
    "one factor for every k": lambda s: s.replace("n >= -1022 && n <= 1023", "1"),
}


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_a_mutant_fails_the_checks(tmp_path, mutant):
    mutated = render_source(MUTANTS[mutant])
    assert mutated != render_source(), mutant
    program = build(tmp_path, mutated)
    x = points(np.random.default_rng(20065), n=4_000)
    own, _ = run(program, x)
    assert special_failures(program) or ulp_errors(own, x).max() > EXP_DOUBLE_MAX_ULP, mutant


def test_polynomials():
    """sinh r = r + r·z·S(z) and cosh r = 1 + z/2 + z²·C(z) within 2^-56 relative on
    |r| <= ln 2 / 2 (mpmath at 160 bits)."""
    c = exp_double_constants()
    s = [float(v) for v in reversed(c["S"])]
    k = [float(v) for v in reversed(c["C"])]
    with mpmath.workprec(160):
        for i in range(1, 1001):
            r = mpmath.log(2) / 2 * i / 1000
            z = r * r
            assert abs((r + r * z * mpmath.polyval(s, z)) / mpmath.sinh(r) - 1) < 2.0 ** -56
            assert abs((1 + z / 2 + z * z * mpmath.polyval(k, z)) / mpmath.cosh(r) - 1
                       ) < 2.0 ** -56
    for name, count in zip(("sinh", "cosh"), EXP_DOUBLE_COUNTS):
        assert fit_polynomial(name, "double", count)[1] < 2.0 ** -56


def test_the_same_bits_from_every_compiler_and_flag(tmp_path):
    """gcc and clang, -O0/-O2/-Os, contraction off, an FMA machine, 32-bit x86 with SSE:
    the bits of gcc -O2 (test_atan2_double.same_bits_everywhere)."""
    from test_atan2_double import same_bits_everywhere

    x = points(np.random.default_rng(20067), n=20_000)
    assert same_bits_everywhere(tmp_path, render_source(), x) == []


def test_no_libm_and_no_soft_float_on_the_cortex_m7(tmp_path):
    import shutil

    from float_routines import FLAGS

    gcc, nm = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-nm")
    if gcc is None or nm is None:
        pytest.skip("arm-none-eabi-gcc / arm-none-eabi-nm not installed")
    text = render_source().split("/* argv[1]")[0] + (
        "double probe(double x);\ndouble probe(double x) { return own_exp(x); }\n")
    (tmp_path / "probe.c").write_text(text)
    subprocess.run([gcc, *FLAGS, "-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16",
                    "-mfloat-abi=hard", "-Os", "-c", str(tmp_path / "probe.c"), "-o",
                    str(tmp_path / "probe.o")], check=True)
    out = subprocess.run([nm, "-u", str(tmp_path / "probe.o")], capture_output=True,
                         text=True, check=True).stdout
    assert {line.split()[-1] for line in out.splitlines() if line.strip()} <= {"memcpy"}
