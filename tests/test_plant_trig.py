"""The plant's own sin and cos (cso_codegen/runtime/loop/plant_trig.py): the shipped
constants, accuracy against an 80-bit reference and mpmath, the SX graph is the arithmetic
as written (CasADi simplified none of it), NaN beyond the bound, and `own_trig` changes
nothing but the sin and cos of a Function."""

from __future__ import annotations

import casadi as ca
import mpmath
import numpy as np
import pytest

from cso_codegen.runtime.loop import plant_trig
from cso_codegen.runtime.loop.plant_trig import BOUND, own_trig, sincos

LIMIT = 0.77  # ulp: the double routine's measured bound (tests/test_trig.py)


def _sx_sincos(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = ca.SX.sym("x")
    fn = ca.Function("sincos", [s], list(sincos(s))).map(x.size)
    out = fn(x.reshape(1, -1))
    return np.asarray(out[0]).ravel(), np.asarray(out[1]).ravel()


def _points(rng) -> np.ndarray:
    """Uniform over the bound and near zero, log-uniform magnitudes, and the doubles
    nearest multiples of π/2 (the most cancellation) for k up to 2^18."""
    k = np.unique(np.concatenate([rng.integers(1, 2**18, 3000), 2 ** np.arange(19) - 1,
                                  np.arange(1, 200)])).astype(float)
    with mpmath.workprec(200):
        multiples = np.array([float(mpmath.mpf(v) * mpmath.pi / 2) for v in k])
    multiples = multiples[multiples <= BOUND]
    near = [multiples, np.nextafter(multiples, np.inf), np.nextafter(multiples, 0)]
    x = np.concatenate([rng.uniform(-BOUND, BOUND, 60_000), rng.uniform(-4.0, 4.0, 40_000),
                        rng.choice([-1.0, 1.0], 10_000) * 2.0 ** rng.uniform(-40, 18.6, 10_000),
                        *near, -np.concatenate(near), [0.0, np.pi / 4, -np.pi / 4, BOUND]])
    return x


def _ulp_error(x: np.ndarray, values: np.ndarray, function: str) -> np.ndarray:
    if np.finfo(np.longdouble).eps < 1e-18:  # x86-64's 80-bit long double
        reference = getattr(np, function)(x.astype(np.longdouble))
        ulp = np.spacing(np.abs(reference.astype(np.float64))).astype(np.longdouble)
        return (np.abs(values.astype(np.longdouble) - reference) / ulp).astype(float)
    x, values = x[::25], values[::25]
    with mpmath.workprec(100):
        exact = [getattr(mpmath, function)(mpmath.mpf(v)) for v in x.tolist()]
        return np.array([float(abs(v - e)) / np.spacing(abs(float(e)))
                         for v, e in zip(values.tolist(), exact)])


def test_constants_are_the_shipped_fits():
    from cso_codegen.codegen.trig import FORMATS, sincos_constants

    c = sincos_constants("double")
    assert plant_trig.SIN == tuple(float(v) for v in c["sin"])
    assert plant_trig.COS == tuple(float(v) for v in c["cos"])
    assert plant_trig.PIO2 == tuple(float(v) for v in c["pio2"])
    assert plant_trig.TWO_OVER_PI == float(c["two_over_pi"])
    assert BOUND == FORMATS["double"].bound


def test_accuracy_within_the_bound():
    rng = np.random.default_rng(7)
    x = _points(rng)
    s, c = _sx_sincos(x)
    sin_error, cos_error = _ulp_error(x, s, "sin"), _ulp_error(x, c, "cos")
    assert sin_error.max() <= LIMIT, sin_error.max()
    assert cos_error.max() <= LIMIT, cos_error.max()
    # not libm's bits everywhere: the routine measured is the routine that runs
    assert np.any(s != np.sin(x)) and np.any(c != np.cos(x))
    # a sample of the points against mpmath too (independent of the platform's sinl)
    pick = rng.choice(x.size, 400, replace=False)
    with mpmath.workprec(120):
        for i in pick:
            for value, f in ((s[i], mpmath.sin), (c[i], mpmath.cos)):
                exact = f(mpmath.mpf(float(x[i])))
                assert abs(value - exact) <= LIMIT * np.spacing(abs(float(exact)))


def test_the_graph_is_the_arithmetic_as_written():
    """CasADi builds SX with simplifications ((a + M) − M is folded to a); the graph must
    compute what the Python floats compute with the same operations, bit for bit."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-10, 10, 4000), rng.uniform(-BOUND, BOUND, 1000),
                        [0.0, 1e-300, np.pi / 2, -np.pi]])
    s, c = _sx_sincos(x)
    expected = np.array([sincos(float(v)) for v in x])
    assert np.array_equal(s.view(np.int64), expected[:, 0].view(np.int64))
    assert np.array_equal(c.view(np.int64), expected[:, 1].view(np.int64))


def test_beyond_the_bound_and_non_finite_give_nan():
    x = np.array([np.nextafter(BOUND, np.inf), -np.nextafter(BOUND, np.inf), 1e6, -1e300,
                  np.inf, -np.inf, np.nan])
    s, c = _sx_sincos(x)
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))
    s, c = _sx_sincos(np.array([BOUND, -BOUND]))
    assert np.all(np.isfinite(s)) and np.all(np.isfinite(c))


def test_own_trig_rewrites_sin_and_cos_only():
    x = ca.SX.sym("x", 3)
    H = ca.SX.sym("H", ca.Sparsity.lower(2))
    a, b = x[0] * x[1] + 0.3, ca.fmax(x[2], 0.1)
    outputs = [ca.vertcat(ca.sin(a) * ca.cos(a) + ca.sqrt(b), ca.cos(b) / (1 + H[0] ** 2),
                          ca.if_else(x[0] > 0, ca.sin(x[2]), H[1])),
               H * 2.0, ca.SX(ca.Sparsity.dense(2, 1))]
    fn = ca.Function("f", [x, H], outputs)
    ours = own_trig(fn)
    names = {ca.OP_SIN, ca.OP_COS}
    assert not any(ours.instruction_id(k) in names for k in range(ours.n_instructions()))
    # the same graph written by hand with sincos in place of sin and cos
    sa, ca_ = sincos(a)
    sb, cb = sincos(b)
    s2, _ = sincos(x[2])
    hand = ca.Function("hand", [x, H], [
        ca.vertcat(sa * ca_ + ca.sqrt(b), cb / (1 + H[0] ** 2), ca.if_else(x[0] > 0, s2, H[1])),
        H * 2.0, ca.SX(ca.Sparsity.dense(2, 1))])
    rng = np.random.default_rng(5)
    for _ in range(200):
        args = [rng.uniform(-3, 3, 3), ca.DM(ca.Sparsity.lower(2), rng.uniform(-2, 2, 3))]
        got, want = ours(*args), hand(*args)
        for g, w in zip(got, want):
            assert g.sparsity() == w.sparsity()
            assert np.array_equal(np.asarray(ca.DM(g).nonzeros()).view(np.int64),
                                  np.asarray(ca.DM(w).nonzeros()).view(np.int64))
    # a Function without sin or cos keeps every bit
    plain = ca.Function("plain", [x], [ca.vertcat(x[0] / x[1] - x[2], ca.floor(x[2] * 7.3))])
    same = own_trig(plain)
    for _ in range(50):
        v = rng.uniform(-3, 3, 3)
        assert np.array_equal(np.asarray(same(v)), np.asarray(plain(v)))


@pytest.mark.parametrize("name", ["a465", "rrp_arm"])
def test_the_plants_model_functions_against_libm(name):
    """The serialized model functions (MX calling SX helpers) with the plant's trig: no
    SIN or COS left, and the values of the libm originals to rounding."""
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.runtime.loop.plant import plant_function, serialized_function

    robot = load_robot(name, backend="serialized")
    rng = np.random.default_rng(11)
    for function in ("forward_dynamics", "inertia", "jacobian", "jacobian_dot"):
        original, ours = serialized_function(robot, function), plant_function(robot, function)
        assert not any(ours.instruction_id(k) in (ca.OP_SIN, ca.OP_COS)
                       for k in range(ours.n_instructions())), function
        for _ in range(20):
            args = [rng.uniform(-3, 3, original.nnz_in(i)) for i in range(original.n_in())]
            got, want = np.asarray(ours(*args)), np.asarray(original(*args))
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max(),
                                       err_msg=function)


def test_the_pose_in_the_plants_arithmetic():
    """plant_pose: compiled in chunks and in CasADi's VM the same bits, at chunk edges too;
    the generated f(q) (libm) to rounding."""
    from cso_codegen.runtime.load.compiled import compiler
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.runtime.loop.plant import POSE_CHUNK, plant_pose

    robot = load_robot("a465", backend="compiled" if compiler() else "serialized")
    rng = np.random.default_rng(2)
    for rows in (1, POSE_CHUNK, POSE_CHUNK + 1, 3 * POSE_CHUNK - 7):
        q = rng.uniform(-3, 3, (rows, robot.dof))
        vm = plant_pose(robot, q, backend="vm")
        assert vm.shape == (rows, 6)
        if compiler():
            assert np.array_equal(plant_pose(robot, q, backend="compiled").view(np.int64),
                                  vm.view(np.int64)), rows
        np.testing.assert_allclose(vm, robot.fk.batch(q), rtol=0, atol=1e-14)
