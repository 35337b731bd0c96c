"""The float firmware's own exp (templates/_expf.c.j2, constants from
cso_codegen/codegen/trig.py): the wrapper's exp(−k T) and, through <robot>_float_math.h,
any exp of the float kernels.

Compiled with the host C compiler and checked against float64 exp (far below a float
ulp) on ~400,000 points: all of [−87, 87], the small arguments where exp x ≈ 1 + x, and
the points next to each k·ln 2 ± ln 2 / 2 where k switches. Error in ulp of the float
nearest the reference, as tests/test_trig.py measures. The limit asserted is
EXP_MAX_ULP, which the comment above the C states. Then the exact cases (exp 0 = 1),
the libm fallback beyond ±87 and for inf and NaN, and no double arithmetic on the
Cortex-M4F.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest
from float_routines import build, cortex_m4_undefined, render

from cso_codegen.codegen.trig import EXP_COUNT, EXP_MAX_ULP, exp_constants, fit_exp

SOURCE = """\
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
{% from "_expf.c.j2" import expf %}

{{ expf("own_expf", c) }}

float probe(float x);
float probe(float x) { return own_expf(x); }
{% if main %}

/* argv[1]: floats; argv[2]: per float, own expf and libm expf. */
int main(int argc, char **argv)
{
    FILE *in, *out;
    float v, r[2];
    if (argc != 3 || (in = fopen(argv[1], "rb")) == NULL || (out = fopen(argv[2], "wb")) == NULL) {
        return 2;
    }
    while (fread(&v, sizeof v, 1, in) == 1) {
        r[0] = own_expf(v);
        r[1] = expf(v);
        if (fwrite(r, sizeof r[0], 2, out) != 2) {
            return 3;
        }
    }
    return fclose(in) == 0 && fclose(out) == 0 ? 0 : 4;
}
{% endif %}
"""


def _render(main: bool) -> str:
    return render(SOURCE, c=exp_constants(), main=main)


@pytest.fixture(scope="module")
def program(tmp_path_factory) -> Path:
    return build(tmp_path_factory.mktemp("expf"), _render(main=True))


def _run(program: Path, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(own, libm) expf(x)."""
    x.astype(np.float32).tofile(program.with_suffix(".in"))
    subprocess.run([str(program), str(program.with_suffix(".in")),
                    str(program.with_suffix(".out"))], check=True)
    values = np.fromfile(program.with_suffix(".out"), dtype=np.float32).reshape(-1, 2)
    return values[:, 0], values[:, 1]


def _points(rng: np.random.Generator) -> np.ndarray:
    n = 200_000
    k = np.arange(-125, 126)
    switch = np.concatenate([(k + 0.5) * np.log(2.0), (k - 0.5) * np.log(2.0)])
    near_switch = (switch[:, None] * (1 + rng.uniform(-1e-6, 1e-6, (switch.size, 200)))).ravel()
    small = np.concatenate([2.0 ** rng.uniform(-40.0, -1.0, n // 4),
                            -(2.0 ** rng.uniform(-40.0, -1.0, n // 4))])
    x = np.concatenate([rng.uniform(-87.0, 87.0, n), small, near_switch])
    return x[np.abs(x) <= 87.0].astype(np.float32)


def test_accuracy(program, rng):
    x = _points(rng)
    own, libm = _run(program, x)
    reference = np.exp(x.astype(np.float64))
    ulp = np.spacing(reference.astype(np.float32)).astype(np.float64)
    error = np.abs(own.astype(np.float64) - reference) / ulp
    assert error.max() <= EXP_MAX_ULP, error.max()
    assert error.max() > 0.5  # the bound is tight: above half an ulp somewhere
    assert np.any(own != libm)  # the polynomial is what was measured


def test_exact_cases_and_the_libm_fallback(program):
    own, _ = _run(program, np.array([0.0, -0.0], np.float32))
    np.testing.assert_array_equal(own, [1.0, 1.0])
    beyond = np.array([87.5, 88.7, 89.0, -87.5, -100.0, -104.0, np.inf, -np.inf, np.nan],
                      np.float32)
    own, libm = _run(program, beyond)
    assert np.array_equal(own.view(np.uint32), libm.view(np.uint32))
    edges = np.array([87.0, -87.0], np.float32)  # the fast path's ends: normal results
    own, _ = _run(program, edges)
    np.testing.assert_allclose(own, np.exp(edges.astype(np.float64)), rtol=2 ** -23)


def test_polynomial():
    """exp r = 1 + r + r²·E(r) to within 2^-27 relative (an eighth of an ulp) on
    |r| <= ln 2 / 2 (2,001 points, mpmath at 160 bits)."""
    c = exp_constants()
    e = [float(np.float32(text[:-1])) for text in reversed(c["E"])]
    assert len(e) == EXP_COUNT
    with mpmath.workprec(160):
        half = mpmath.log(2) / 2
        worst = max(abs((1 + r + r * r * mpmath.polyval(e, r)) / mpmath.exp(r) - 1)
                    for r in (half * (i - 1000) / 1000 for i in range(2001)))
    assert worst < 2.0 ** -27
    assert fit_exp()[1] < 2.0 ** -27


def test_three_part_ln2():
    """L1 and L2 carry 16 significant bits (k·L1 and k·L2 exact for |k| < 2^8) and the
    three parts sum to ln 2 within 2^-60."""
    c = exp_constants()
    parts = [float(np.float32(t[:-1])) for t in c["ln2"]]
    for part in parts[:2]:
        mantissa, _ = np.frexp(part)
        assert float(mantissa * 2**16).is_integer()
    with mpmath.workprec(200):
        assert abs(sum(mpmath.mpf(p) for p in parts) - mpmath.log(2)) < 2.0 ** -60


def test_no_double_arithmetic_cortex_m4(tmp_path):
    assert cortex_m4_undefined(tmp_path, _render(main=False)) <= {"expf", "fabsf"}
