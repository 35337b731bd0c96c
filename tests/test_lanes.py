"""The vector C of runtime/load/lanes.py against CasADi's own C: every operation it writes, on
special and random operands, bit for bit in every lane (2 and 4 lanes, AVX where the CPU
has it); the non-finite flags; sin and cos through the memory of each site."""

from __future__ import annotations

import ctypes
import itertools

import casadi as ca
import numpy as np
import pytest

from cso_codegen.runtime.load import lanes as L
from cso_codegen.runtime.load.compiled import CompiledCasadi, compiler
from cso_codegen.runtime.loop.batch import _FEATURE_EXTRA

pytestmark = [pytest.mark.compiler,
              pytest.mark.skipif(compiler() is None, reason="no C compiler")]

# one shim per unit: groups of LANES input sets through the lane function (as vectors: lane
# l of element j), the sin/cos memory kept from call to call
_SHIM = """
{guard}
{prelude}
{function}
static lanes_trig trig;
static int ready;

int shim_{tag}(long groups, const double* x, double* y, int* flags)
{{
{check}
    vd in[{n_in}], out[{n_out}];
    const vd* a[1];
    vd* r[1];
    long g;
    int j, l;
    if (!ready) {{
        lanes_trig_init(&trig);
        ready = 1;
    }}
    a[0] = in;
    r[0] = out;
    for (g = 0; g < groups; ++g) {{
        for (l = 0; l < LANES; ++l)
            for (j = 0; j < {n_in}; ++j) in[j][l] = x[(g * LANES + l) * {n_in} + j];
        flags[g] = lane_function(a, r, &trig);
        for (l = 0; l < LANES; ++l)
            for (j = 0; j < {n_out}; ++j) y[(g * LANES + l) * {n_out} + j] = out[j][l];
    }}
    return 1;
}}
{tail}
"""
_FEATURE = ("#if defined(__x86_64__) && defined(__GNUC__)\n"
            '#define LANES_FN static __attribute__((unused, target("{0}")))\n')
_NO_FEATURE = ("#else\nint shim_{tag}(long groups, const double* x, double* y, int* flags)\n"
               "{{ (void)groups; (void)x; (void)y; (void)flags; return 0; }}\n#endif")
_PLAIN = "#define LANES_FN static __attribute__((unused))"
# "4avx2batch": the AVX2 unit as runtime/loop/batch.py writes it (its vptest and vroundpd)
UNITS = (("2", 2, _PLAIN, ""), ("4", 4, _PLAIN, ""),
         ("4avx2", 4, _FEATURE.format("avx2"), _NO_FEATURE),
         ("4avx2batch", 4, _FEATURE.format("avx2") + _FEATURE_EXTRA["avx2"], _NO_FEATURE),
         ("8avx512", 8, _FEATURE.format("avx512f"), _NO_FEATURE))


def _every_operation():
    x = ca.SX.sym("x", 3)
    a, b, c = x[0], x[1], x[2]
    out = [a + b, a - b, a * b, a / b, -a, 2 * a, a ** 2, 1 / a, a < b, a <= b, a == b,
           a != b, ca.logic_not(a), ca.logic_and(a, b), ca.logic_or(a, b),
           ca.if_else(c, a, 0), ca.fabs(a), ca.sign(a), ca.exp(a), ca.log(a), ca.sqrt(a),
           ca.floor(a), ca.ceil(a), ca.tan(a), ca.tanh(a), ca.asin(a), ca.acos(a),
           ca.atan(a), ca.fmin(a, b), ca.fmax(a, b), ca.copysign(a, b), ca.atan2(a, b),
           a ** b, a ** 2.5, ca.fmod(a, b), ca.sin(a), ca.cos(a), ca.sin(b) * ca.cos(c),
           ca.cos(a + b)]
    return ca.Function("every_operation", [x], [ca.vertcat(*out)])


@pytest.fixture(scope="module")
def every():
    fn = _every_operation()
    sources = {}
    for tag, lanes, guard, tail in UNITS:
        feature = guard.split('target("')[1].split('"')[0] if "target" in guard else ""
        sources[f"lanes_{tag}.c"] = _SHIM.format(
            guard=guard, prelude=L.prelude(lanes),
            function=L.lanes_function(fn, "lane_function", lanes), tag=tag,
            n_in=fn.numel_in(0), n_out=fn.numel_out(0), tail=tail.format(tag=tag),
            check=f'    if (!__builtin_cpu_supports("{feature}")) return 0;' if feature else "")
    compiled = CompiledCasadi(fn, "lanes_test", sources)
    return fn, compiled


def _operands(rng) -> np.ndarray:
    special = [0.0, -0.0, 1.0, -1.0, 0.5, -2.5, 3.0, 1e-310, -1e-310, 1e300, -7.25, np.pi / 2,
               np.inf, -np.inf, np.nan]
    pairs = np.array(list(itertools.product(special, special)))
    conditions = np.resize([0.0, 1.0, np.nan, -0.0, 2.0], len(pairs))
    grid = np.column_stack([pairs, conditions])
    random = rng.normal(scale=3.0, size=(240, 3)) * rng.choice([1e-3, 1.0, 1e3], (240, 3))
    operands = np.vstack([grid, random, random])
    operands = operands[:len(operands) // 8 * 8]
    # each group of 8 rows again at once: every lane finds its x at every site (2, 4, 8
    # lanes), then the same with every other row moved: some lanes find theirs, some not
    again = operands.reshape(-1, 8, 3)
    moved = again.copy()
    moved[:, ::2] = np.nextafter(moved[:, ::2], np.inf)
    return np.concatenate([again, again, moved], axis=1).reshape(-1, 3)


def _scalar(fn, compiled, X) -> np.ndarray:
    call = compiled.bind()
    out = []
    for x in X:
        call.inputs[0][:] = x
        call.call()
        out.append(call.output.copy())
    return np.array(out)


def _lanes(compiled, tag, lanes, X, n_out):
    shim = getattr(compiled.library, f"shim_{tag}")
    shim.argtypes = (ctypes.c_long,) + (ctypes.c_void_p,) * 3
    shim.restype = ctypes.c_int
    X = np.ascontiguousarray(X)
    Y = np.full((len(X), n_out), 7.0)
    flags = np.zeros(len(X) // lanes, dtype=np.intc)
    if not shim(len(X) // lanes, X.ctypes.data, Y.ctypes.data, flags.ctypes.data):
        return None, None
    return Y, flags


def _same_bits(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Equal bits, or both NaN (a NaN's payload is not a number's value)."""
    return (a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))


def test_every_operation_is_covered(every):
    fn, _ = every
    used = {L.NAMES[fn.instruction_id(k)] for k in range(fn.n_instructions())}
    written = set(L._OPERATORS) | set(L._SELECTIONS) | set(L._CALLS) | {
        "SIN", "COS", "INPUT", "OUTPUT", "CONST"}
    assert written <= used, written - used


@pytest.mark.parametrize("tag,lanes", [(t, n) for t, n, *_ in UNITS])
def test_lanes_equal_casadi_c_bit_for_bit(every, tag, lanes):
    fn, compiled = every
    X = _operands(np.random.default_rng(3))
    reference = _scalar(fn, compiled, X)
    Y, flags = _lanes(compiled, tag, lanes, X, fn.numel_out(0))
    if Y is None:
        pytest.skip(f"no {tag} unit on this CPU")
    same = _same_bits(Y, reference)
    rows, cols = np.nonzero(~same)
    assert same.all(), [(X[r].tolist(), int(c), Y[r, c], reference[r, c])
                        for r, c in zip(rows[:5], cols[:5])]
    bad = ~np.isfinite(reference).all(axis=1)
    expected = (bad.reshape(-1, lanes) * (1 << np.arange(lanes))).sum(axis=1)
    assert np.array_equal(flags, expected)


def test_a_site_tells_minus_zero_from_plus_zero(every):
    """The memory of a site compares bits: sin(-0.0) is -0.0, right after sin(+0.0) in the
    same lane (an x == comparison would give +0.0), and back."""
    fn, compiled = every
    X = np.array([[s * 0.0, s * 0.0, s * 0.0] for s in (1, -1, -1, 1, 1, -1)
                  for _ in range(8)])
    reference = _scalar(fn, compiled, X)
    assert np.signbit(reference[8:24, -4]).all() and not np.signbit(reference[:8, -4]).any()
    for tag, lanes, *_ in UNITS:
        Y, _ = _lanes(compiled, tag, lanes, X, fn.numel_out(0))
        if Y is not None:
            assert _same_bits(Y, reference).all(), tag


def test_sites_beyond_the_memories_share_them(every):
    """More sin/cos sites than LANES_TRIG_SITES: sites share memories, values unchanged."""
    x = ca.SX.sym("x")
    sites = 300
    fn = ca.Function("many_sites", [x], [ca.vertcat(*[ca.sin(x + 0.01 * i) * ca.cos(x - i)
                                                      for i in range(1, sites + 1)])])
    assert L.lanes_function(fn, "lane_function", 2).count("lanes_sincos(") == 2 * sites
    source = _SHIM.format(guard=_PLAIN, prelude=L.prelude(2),
                          function=L.lanes_function(fn, "lane_function", 2), tag="m",
                          n_in=1, n_out=sites, tail="", check="")
    compiled = CompiledCasadi(fn, "lanes_many_sites", {"lanes_many.c": source})
    rng = np.random.default_rng(11)
    X = np.repeat(rng.uniform(-4, 4, size=(40, 1)), 2, axis=0)[::-1].copy()
    X = np.vstack([X, X])
    Y, _ = _lanes(compiled, "m", 2, X, sites)
    assert _same_bits(Y, _scalar(fn, compiled, X)).all()


def test_what_the_emitter_refuses():
    x = ca.SX.sym("x")
    with pytest.raises(L.LaneError, match="ERF"):
        L.lanes_function(ca.Function("f", [x], [ca.erf(x)]), "g", 2)
    with pytest.raises(L.LaneError, match="sparse"):
        L.lanes_function(ca.Function("f", [x], [ca.SX(2, 1)]), "g", 2)
    with pytest.raises(L.LaneError, match="not an SX Function"):
        L.lanes_function(ca.Function("f", [m := ca.MX.sym("m")], [2 * m]), "g", 2)
    with pytest.raises(L.LaneError, match="lanes must be 1, 2, 4 or 8"):
        L.prelude(3)


_TIE_FIRST = """\
#include <math.h>
/* a libm that answers a tie with its first operand (C leaves the sign of fmin(-0, +0)
   open; glibc answers with the second) */
static double tie_first_fmin(double x, double y) { return x == y ? x : fmin(x, y); }
static double tie_first_fmax(double x, double y) { return x == y ? x : fmax(x, y); }
#define LANES_LIBM_FMIN tie_first_fmin
#define LANES_LIBM_FMAX tie_first_fmax
"""


@pytest.mark.parametrize("lanes", [2, 4])
def test_fmin_fmax_ties_are_the_libms_whatever_it_answers(lanes):
    """Equal operands (−0 against +0) are libm's to decide, lane by lane: with a libm that
    answers ties with the first operand the lanes do too. The selection alone (x < y ?
    x : y) would answer +0 for fmin(−0, +0)."""
    x = ca.SX.sym("x", 2)
    fn = ca.Function("ties", [x], [ca.vertcat(ca.fmin(x[0], x[1]), ca.fmax(x[0], x[1]))])
    source = _TIE_FIRST + _SHIM.format(
        guard=_PLAIN, prelude=L.prelude(lanes), function=L.lanes_function(fn, "lane_function",
                                                                           lanes),
        tag="t", n_in=2, n_out=2, tail="", check="")
    compiled = CompiledCasadi(fn, f"lanes_ties_{lanes}", {"lanes_ties.c": source})
    X = np.array([[-0.0, 0.0], [0.0, -0.0]] * lanes)  # no NaN in any vector: no libm path
    Y, _ = _lanes(compiled, "t", lanes, X, 2)
    first_sign = np.signbit(X[:, 0])
    assert np.array_equal(np.signbit(Y[:, 0]), first_sign)  # fmin: the first operand's zero
    assert np.array_equal(np.signbit(Y[:, 1]), first_sign)  # fmax too
    distinct = np.array([[1.0, 2.0], [-3.0, -4.0]] * lanes)
    Y, _ = _lanes(compiled, "t", lanes, distinct, 2)
    assert np.array_equal(Y, np.column_stack([distinct.min(axis=1), distinct.max(axis=1)]))
