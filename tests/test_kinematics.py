"""Kinematics (3), (4), (21): J, J̇, J⁻¹, J̇⁻¹ against finite differences and CasADi AD."""

from __future__ import annotations

import casadi as ca
import numpy as np
from conftest import random_configurations


def _fd_jacobian(f, q, h=1e-6):
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.column_stack(cols)


def _smooth_path(rng, dof):
    """q(t) = a + b sin(w t + p): smooth, with exact q̇(t)."""
    a = random_configurations(rng, 1, dof)[0]
    b, w, p = rng.uniform(0.1, 0.4, dof), rng.uniform(0.5, 2.0, dof), rng.uniform(0, 6, dof)
    return (lambda t: a + b * np.sin(w * t + p)), (lambda t: b * w * np.cos(w * t + p))


def test_start_pose_is_the_papers(robot):
    x = robot.fk(np.radians([90.0, -90.0, 0.0]))
    np.testing.assert_allclose(x, [0.406, 0.305, 0.0], atol=1e-15)


def test_jacobian_matches_the_papers_closed_form(robot, rng):
    l1, l2, l3 = 0.305, 0.33, 0.076
    for q in random_configurations(rng, 100):
        s = np.sin(np.cumsum(q))
        c = np.cos(np.cumsum(q))
        paper = np.array([
            [-l1 * s[0] - l2 * s[1] - l3 * s[2], -l2 * s[1] - l3 * s[2], -l3 * s[2]],
            [l1 * c[0] + l2 * c[1] + l3 * c[2], l2 * c[1] + l3 * c[2], l3 * c[2]],
            [1.0, 1.0, 1.0],
        ])
        np.testing.assert_allclose(robot.jacobian(q), paper, atol=1e-14)


def test_jacobian_against_finite_differences_and_casadi_ad(robot, a465_fns, rng):
    qs = ca.SX.sym("q", 3)
    ad = ca.Function("ad", [qs], [ca.jacobian(a465_fns["fk"](qs), qs)])
    for q in random_configurations(rng, 100):
        J = robot.jacobian(q)
        np.testing.assert_allclose(J, _fd_jacobian(robot.fk, q), atol=1e-8)
        np.testing.assert_allclose(J, np.array(ad(q)), atol=1e-14)


def test_inverse_jacobian(robot, rng):
    for q in random_configurations(rng, 100):
        np.testing.assert_allclose(robot.jacobian_inv(q) @ robot.jacobian(q), np.eye(3),
                                   atol=1e-11)


def test_time_derivatives_along_smooth_paths(robot, rng):
    h = 1e-6
    for _ in range(50):
        q_of, qd_of = _smooth_path(rng, 3)
        for t in (0.0, 0.7, 1.9):
            q, qd = q_of(t), qd_of(t)
            fd_J = (robot.jacobian(q_of(t + h)) - robot.jacobian(q_of(t - h))) / (2 * h)
            np.testing.assert_allclose(robot.jacobian_dot(q, qd), fd_J, atol=1e-7)
            fd_Jinv = (robot.jacobian_inv(q_of(t + h)) - robot.jacobian_inv(q_of(t - h))) / (2 * h)
            scale = max(1.0, np.abs(fd_Jinv).max())
            np.testing.assert_allclose(robot.jacobian_inv_dot(q, qd), fd_Jinv, atol=1e-6 * scale)


def test_inverse_jacobian_derivative_identity(robot, rng):
    for q in random_configurations(rng, 100):
        qd = rng.normal(size=3)
        Ji = robot.jacobian_inv(q)
        np.testing.assert_allclose(robot.jacobian_inv_dot(q, qd),
                                   -Ji @ robot.jacobian_dot(q, qd) @ Ji,
                                   atol=1e-10 * max(1.0, np.abs(Ji).max() ** 2))


def test_conditioning_vanishes_at_the_elbow_singularity(robot):
    assert robot.conditioning(np.array([0.3, 1e-9, 0.2]))[0] < 1e-7
    straight = robot.conditioning(np.array([0.3, 1e-3, 0.2]))[0]
    bent = robot.conditioning(np.radians([90.0, -90.0, 0.0]))[0]
    assert 0.0 < straight < bent <= 1.0
