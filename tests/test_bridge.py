"""The SymPy → SX bridge: trigonometry of joint-angle combinations from one sin and one
cos per joint (bridge.py), checked against SymPy's own numbers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from cso_codegen.codegen.bridge import SxConverter

q1, q2, q3, a = sp.symbols("q1 q2 q3 a")
ARGUMENTS = [q1, q1 + q2, q1 + q2 + q3, q2 + q3, -q2, q2 - q3, 2 * q2 + q3, -3 * q1 + q3,
             q1 + sp.pi / 2, q2 - sp.pi, q3 + sp.Rational(1, 3), 2 * q1 - sp.pi / 4]


def _convert(expressions, basis=(q1, q2, q3), bindings=None):
    q = ca.SX.sym("q", 3)
    conv = SxConverter({q1: q[0], q2: q[1], q3: q[2], **(bindings or {})}, trig_basis=basis)
    out = ca.vertcat(*[conv.scalar(e) for e in expressions])
    return ca.Function("f", [q], [out], {"cse": True})


def _trig_calls(fn: ca.Function) -> dict[str, int]:
    ops = {ca.OP_SIN: "sin", ca.OP_COS: "cos"}
    counts = {"sin": 0, "cos": 0}
    for k in range(fn.n_instructions()):
        name = ops.get(fn.instruction_id(k))
        if name:
            counts[name] += 1
    return counts


@pytest.mark.parametrize("func", [sp.sin, sp.cos])
def test_combinations_equal_the_direct_functions(func, rng):
    expressions = [func(arg) for arg in ARGUMENTS]
    fn = _convert(expressions)
    direct = sp.lambdify([(q1, q2, q3)], expressions, "numpy")
    for _ in range(200):
        q = rng.uniform(-4.0, 4.0, size=3)
        np.testing.assert_allclose(np.asarray(fn(q)).ravel(), direct(q), rtol=0, atol=4e-15)


def test_one_sin_and_one_cos_per_joint():
    expressions = [f(arg) for arg in ARGUMENTS for f in (sp.sin, sp.cos)]
    assert _trig_calls(_convert(expressions)) == {"sin": 3, "cos": 3}
    # Without a basis every distinct argument costs its own calls.
    assert sum(_trig_calls(_convert(expressions, basis=())).values()) > 6


def test_multiples_of_half_pi_are_exact():
    fn = _convert([sp.sin(q1 + sp.pi / 2), sp.cos(q2 - sp.pi), sp.sin(q3 + sp.pi)])
    q = np.array([0.3, -1.2, 2.5])
    np.testing.assert_array_equal(np.asarray(fn(q)).ravel(),
                                  [np.cos(q[0]), -np.cos(q[1]), -np.sin(q[2])])


def test_arguments_it_cannot_expand_are_evaluated_directly(rng):
    # a parameter inside the argument, a non-integer coefficient, a non-linear argument
    expressions = [sp.sin(q1 + a), sp.cos(q2 / 2), sp.sin(q1 * q2)]
    fn = _convert(expressions, bindings={a: 0.25})
    q = rng.uniform(-2.0, 2.0, size=3)
    expected = [np.sin(q[0] + 0.25), np.cos(q[1] / 2), np.sin(q[0] * q[1])]
    np.testing.assert_allclose(np.asarray(fn(q)).ravel(), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("exponent", [sp.Rational(1, 2), sp.Rational(-1, 2), sp.Rational(3, 2),
                                      sp.Rational(-3, 2), sp.Rational(5, 2), sp.Rational(-5, 2)])
def test_half_integer_powers_are_square_roots(exponent, rng):
    # x^(p/2) from sqrt x (no pow call; bridge.py), equal to the power to rounding.
    expression = (q1 * q1 + q2 * q2 + 1) ** exponent
    fn = _convert([expression, sp.sqrt(q1 * q1 + q2 * q2 + 1)])
    ids = [fn.instruction_id(k) for k in range(fn.n_instructions())]
    assert ca.OP_POW not in ids and ca.OP_CONSTPOW not in ids
    assert ids.count(ca.OP_SQRT) == 1  # shared with the plain square root
    for _ in range(50):
        q = rng.uniform(-3.0, 3.0, size=3)
        value = float(q[0] ** 2 + q[1] ** 2 + 1)
        np.testing.assert_allclose(float(fn(q)[0]), value ** float(exponent), rtol=1e-15)
