"""J⁻¹ of general chains from the Householder QR in the graph: numbers, the conditioning,
and exact singularities through the firmware C API (ERR_SINGULAR, never NaN)."""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest
from generated_robots import artifacts_root, load_shipped

import derive
from cso_codegen.codegen.householder import conditioning, householder_qr
from cso_codegen.runtime.experiment.gains import Gains

N = 6


@pytest.fixture(scope="module")
def factorised():
    A = ca.SX.sym("A", N, N)
    b = ca.SX.sym("b", N)
    qr = householder_qr(A)
    R = ca.vertcat(*[ca.horzcat(*row) for row in qr.r])
    return ca.Function("qr", [A, b], [qr.inverse(), qr.solve(b), conditioning(A, qr), R])


def _evaluate(factorised, A, b):
    inv, x, cond, R = factorised(A, b)
    return np.array(inv), np.array(x).ravel(), float(cond), np.array(R)


def _check_against_numpy(fn, A, b) -> np.ndarray:
    """fn's inverse, solve and conditioning of A against numpy; its R (triangular)."""
    inv, x, cond, R = _evaluate(fn, A, b)
    ref = np.linalg.inv(A)
    np.testing.assert_allclose(inv, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-9,
                               atol=1e-12 * np.abs(ref).max())
    assert cond == pytest.approx(N / (np.linalg.norm(A) * np.linalg.norm(ref)), rel=1e-10)
    assert np.allclose(np.tril(R, -1), 0.0)
    return R


def test_inverse_solve_and_conditioning_equal_numpy(factorised, rng):
    for scale in (1.0, 1e-3, 1e3):
        A = scale * rng.normal(size=(N, N))
        b = rng.normal(size=N)
        R = _check_against_numpy(factorised, A, b)
        # R is the triangular factor: RᵀR = AᵀA (Q orthogonal)
        np.testing.assert_allclose(R.T @ R, A.T @ A, rtol=1e-10, atol=1e-12 * scale**2)


def test_reflector_sign_avoids_cancellation(factorised, rng):
    """Columns already almost triangular (x₀ ≈ |x|): the sign of αₖ must keep
    v₀ = x₀ − αₖ away from a difference of nearly equal numbers."""
    A = np.eye(N) + 1e-9 * rng.normal(size=(N, N))
    b = rng.normal(size=N)
    inv, x, _, _ = _evaluate(factorised, A, b)
    np.testing.assert_allclose(inv, np.linalg.inv(A), atol=1e-13)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), atol=1e-13)


# The structural pattern of the six-axis A465's J (its last column is e₆ exactly).
A465_PATTERN = np.array([[1, 1, 1, 1, 1, 0], [1, 1, 1, 1, 1, 0], [0, 1, 1, 1, 1, 0],
                         [1, 1, 1, 1, 1, 0], [0, 1, 1, 1, 1, 0], [0, 1, 1, 1, 1, 1]])


def _structured(pattern):
    A = ca.SX.sym("A", N, N)
    S = ca.SX(N, N)
    for i, j in zip(*np.nonzero(pattern)):
        S[i, j] = A[i, j]
    b = ca.SX.sym("b", N)
    qr = householder_qr(S)
    R = ca.vertcat(*[ca.horzcat(*row) for row in qr.r])
    fn = ca.Function("qr", [A, b], [qr.inverse(), qr.solve(b), conditioning(S, qr), R],
                     {"cse": True})
    return fn, qr


@pytest.mark.parametrize("pattern", [A465_PATTERN, A465_PATTERN.T, np.eye(N, dtype=int)
                                     + np.triu(np.ones((N, N), dtype=int), 3)])
def test_static_order_of_a_structured_matrix(pattern, rng):
    """Rows and columns in the order of the structural zeros (pivot_order): the same
    inverse, solve and conditioning, R the factor of P A C, and fewer operations."""
    fn, qr = _structured(pattern)
    assert sorted(qr.rows) == list(range(N)) and sorted(qr.cols) == list(range(N))
    for _ in range(5):
        A = pattern * rng.normal(size=(N, N))
        b = rng.normal(size=N)
        R = _check_against_numpy(fn, A, b)
        PAC = A[np.ix_(qr.rows, qr.cols)]
        np.testing.assert_allclose(R.T @ R, PAC.T @ PAC, rtol=1e-10, atol=1e-12)
    dense_fn, _ = _structured(np.ones((N, N), dtype=int))
    assert fn.n_instructions() < dense_fn.n_instructions()


def test_pivot_order_of_the_a465_pattern():
    _, qr = _structured(A465_PATTERN)
    # e₆ first (row 6, no reflector), then the column with three nonzeros
    assert qr.rows[0] == 5 and qr.cols[0] == 5 and qr.cols[1] == 0
    assert [k for k, _, _ in qr.reflectors] == [1, 2, 3, 4]
    _, dense = _structured(np.ones((N, N), dtype=int))
    assert dense.rows == dense.cols == tuple(range(N))


@pytest.mark.parametrize("kind", ["zero column", "equal columns", "zero matrix", "zero row"])
def test_exactly_singular_matrix_gives_conditioning_zero_not_nan(factorised, rng, kind):
    A = rng.normal(size=(N, N))
    if kind == "zero column":
        A[:, 2] = 0.0
    elif kind == "equal columns":
        A[:, 4] = A[:, 1]
    elif kind == "zero matrix":
        A[:] = 0.0
    else:
        A[3, :] = 0.0
    _, _, cond, _ = _evaluate(factorised, A, rng.normal(size=N))
    assert cond == 0.0 or cond < 1e-15
    assert not np.isnan(cond)


def test_generated_a465_jacobian_inverse_and_exact_wrist_singularity():
    _, robot = load_shipped("a465")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, size=6)
        J = robot.jacobian(q)
        ref = np.linalg.inv(J)
        np.testing.assert_allclose(robot.jacobian_inv(q), ref, rtol=1e-9,
                                   atol=1e-11 * np.abs(ref).max())
        assert float(robot.conditioning(q)[0]) == pytest.approx(
            6 / (np.linalg.norm(J) * np.linalg.norm(ref)), rel=1e-9)
    # q = 0: the wrist axes 4 and 6 are aligned exactly, J has rank 5 in floating point
    assert np.linalg.svd(robot.jacobian(np.zeros(6)))[1][-1] == 0.0
    assert float(robot.conditioning(np.zeros(6))[0]) == 0.0


@pytest.mark.parametrize("precision", ["double", "single"])
def test_firmware_reports_an_exactly_singular_jacobian_as_err_singular(precision, tmp_path):
    """The C API at q = 0 of the six-axis arm: ERR_SINGULAR from init and from step, the
    conditioning output 0 (not NaN) and tau zeroed."""
    from test_firmware import shared_api

    desc = derive.load_description(derive.shipped_descriptions()["a465"])
    folder = artifacts_root(desc) / "a465"
    api = shared_api(folder, precision, tmp_path)
    _, robot = load_shipped("a465")
    gains = Gains(Kp=12.0, Lambda_x=20.0, Lambda_z=20.0, K_beta=10.0, K_gamma=0.08,
                  k_d=30.0, k=0.01).vector(6, robot.manifest["controller"]["gain_layout"])
    g = api.gains(gains, 1e-3, min_conditioning=1e-3)
    good = np.radians([10, 20, -30, 20, -50, 30])
    x0 = robot.fk(good)
    ref = api.reference(x0, np.zeros(6), np.zeros(6))
    err_singular = 5  # <ROBOT>_CSO_ERR_SINGULAR
    state = api.State()
    status = api.init(ctypes.byref(state), ctypes.byref(g), ctypes.byref(api.vec(np.zeros(6))),
                      ctypes.byref(ref), 1)
    assert status == err_singular
    assert api.init(ctypes.byref(state), ctypes.byref(g), ctypes.byref(api.vec(good)),
                    ctypes.byref(ref), 1) == 0
    out = api.Output()
    assert api.step(ctypes.byref(state), ctypes.byref(g), ctypes.byref(api.vec(np.zeros(6))),
                    ctypes.byref(ref), ctypes.byref(out)) == err_singular
    outputs = api.outputs(out)
    assert outputs["conditioning"][0] == 0.0
    assert np.all(outputs["tau"] == 0.0)
