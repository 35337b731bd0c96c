"""Model (1) and Properties 1–3, and the task-space model of Appendix B."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_configurations
from toolchain import BACKEND, needs_compiler


def _skew_defect(M):
    return np.abs(M + M.T).max()


def test_inertia_symmetric_positive_definite(robot, rng):
    for q in random_configurations(rng, 200):
        H = robot.inertia(q)
        np.testing.assert_allclose(H, H.T, atol=1e-15)
        assert np.linalg.eigvalsh(H).min() > 0.0


def test_hdot_minus_2c_is_skew_symmetric(robot, rng):
    h = 1e-6
    for q in random_configurations(rng, 100):
        qd = rng.normal(scale=2.0, size=3)
        H_dot = (robot.inertia(q + h * qd) - robot.inertia(q - h * qd)) / (2 * h)
        N = H_dot - 2 * robot.coriolis(q, qd)
        assert _skew_defect(N) < 1e-8
        # and the defect is not trivially zero: N itself is nonzero in general
        assert np.abs(N).max() > 1e-4


def test_regressor_times_theta_is_inverse_dynamics(robot, rng):
    theta = np.array([p["value"] for p in robot.manifest["parameters"]["theta"]])
    for q in random_configurations(rng, 100):
        qd, qdd = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(robot.regressor(q, qd, qdd) @ theta,
                                   robot.inverse_dynamics(q, qd, qdd), atol=1e-12)


def test_inverse_dynamics_is_the_sum_of_its_terms(robot, rng):
    D = np.diag([j["viscous_friction"] for j in robot.manifest["plant"]["joints"]])
    for q in random_configurations(rng, 50):
        qd, qdd = rng.normal(size=3), rng.normal(size=3)
        expected = robot.inertia(q) @ qdd + robot.coriolis(q, qd) @ qd + D @ qd + robot.gravity(q)
        np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd), expected, atol=1e-12)


def test_forward_dynamics_inverts_inverse_dynamics(robot, rng):
    for q in random_configurations(rng, 100):
        qd, qdd = rng.normal(size=3), rng.normal(scale=5.0, size=3)
        tau = robot.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(robot.forward_dynamics(q, qd, tau), qdd, atol=1e-10)


def test_gravity_is_the_gradient_of_the_potential(robot, rng):
    """g = ∂U/∂q: the work of g along a closed loop vanishes; check g by its definition
    via the COM heights written independently from the description."""
    joints = robot.manifest["plant"]["joints"]
    lengths = [p["value"] for p in robot.manifest["parameters"]["kinematic"]]
    masses = [4.909, 3.017, 0.415]
    com = [0.0929, 0.1530, 0.0148]
    assert len(joints) == 3

    def potential(q):
        angles = np.cumsum(q)
        y, u = 0.0, 0.0
        for i in range(3):
            u += masses[i] * 9.81 * (y + com[i] * np.sin(angles[i]))
            y += lengths[i] * np.sin(angles[i])
        return u

    h = 1e-6
    for q in random_configurations(rng, 50):
        grad = [(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(robot.gravity(q), grad, atol=1e-7)


def test_gravity_loads_at_the_start_pose_match_the_parameter_sheet(robot):
    """docs/PARAMETERS.md: about 5.9, 5.9, 0.06 N m at the start pose."""
    g = robot.gravity(np.radians([90.0, -90.0, 0.0]))
    np.testing.assert_allclose(g, [5.9, 5.9, 0.06], rtol=0.02, atol=0.005)


def test_task_space_property_2(robot, rng):
    """Ḣ_r − 2C_r skew-symmetric (B.13)–(B.14), Ḣ_r by finite differences along q̇."""
    h = 1e-6
    for q in random_configurations(rng, 100):
        qd = rng.normal(size=3)
        Hr_dot = (robot.task_inertia(q + h * qd) - robot.task_inertia(q - h * qd)) / (2 * h)
        N = Hr_dot - 2 * robot.task_coriolis(q, qd)
        scale = max(1.0, np.abs(Hr_dot).max())
        assert _skew_defect(N) < 1e-6 * scale


def test_task_space_matrices_are_the_congruences(robot, rng):
    D = np.diag([j["viscous_friction"] for j in robot.manifest["plant"]["joints"]])
    for q in random_configurations(rng, 50):
        qd = rng.normal(size=3)
        Ji = robot.jacobian_inv(q)
        np.testing.assert_allclose(robot.task_inertia(q), Ji.T @ robot.inertia(q) @ Ji,
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.task_friction(q), Ji.T @ D @ Ji, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(robot.task_gravity(q), Ji.T @ robot.gravity(q),
                                   rtol=1e-12, atol=1e-12)
        Cr = Ji.T @ (robot.coriolis(q, qd) @ Ji + robot.inertia(q) @ robot.jacobian_inv_dot(q, qd))
        np.testing.assert_allclose(robot.task_coriolis(q, qd), Cr, rtol=1e-10, atol=1e-10)
        assert np.linalg.eigvalsh(robot.task_inertia(q)).min() > 0


def test_two_link_arm_matches_the_textbook_closed_form(rng):
    """Spong, Hutchinson, Vidyasagar, Robot Modeling and Control, Sec. 7.4.1 (written here
    independently of the derivation)."""
    from cso_codegen import load_robot

    two = load_robot("two_link_planar", backend=BACKEND)
    m1, m2, l1, lc1, lc2, I1, I2, d, g0 = 1.0, 0.8, 1.0, 0.5, 0.4, 0.0833, 0.0427, 0.1, 9.81
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.normal(size=2)
        c2 = np.cos(q[1])
        H = np.array([
            [m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2,
             m2 * (lc2**2 + l1 * lc2 * c2) + I2],
            [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2],
        ])
        h = -m2 * l1 * lc2 * np.sin(q[1])
        C = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
        g = np.array([
            (m1 * lc1 + m2 * l1) * g0 * np.cos(q[0]) + m2 * lc2 * g0 * np.cos(q[0] + q[1]),
            m2 * lc2 * g0 * np.cos(q[0] + q[1]),
        ])
        np.testing.assert_allclose(two.inertia(q), H, atol=1e-12)
        np.testing.assert_allclose(two.coriolis(q, qd), C, atol=1e-12)
        np.testing.assert_allclose(two.gravity(q), g, atol=1e-12)
        qdd = rng.normal(size=2)
        np.testing.assert_allclose(two.inverse_dynamics(q, qd, qdd),
                                   H @ qdd + C @ qd + d * qd + g, atol=1e-12)


@needs_compiler
@pytest.mark.parametrize("backend", ["compiled", "serialized"])
def test_backends_agree(backend, rng):
    from cso_codegen import load_robot

    a = load_robot("a465_planar", backend=backend)
    b = load_robot("a465_planar", backend="serialized" if backend == "compiled" else "compiled")
    Q = random_configurations(rng, 20)
    QD = rng.normal(size=(20, 3))
    np.testing.assert_allclose(a.coriolis.batch(Q, QD), b.coriolis.batch(Q, QD), atol=1e-13)
    for q, qd, C in zip(Q, QD, a.coriolis.batch(Q, QD)):
        np.testing.assert_allclose(a.coriolis(q, qd), C, atol=1e-13)
