"""The simulated A465: RK4 against a hand-written integrator, fourth-order convergence,
energy, exact stick-slip, amplifier saturation and encoder quantisation."""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest
from toolchain import needs_compiler

from cso_codegen.runtime.loop.plant import (
    Plant,
    coulomb_velocity,
    friction_polish,
    sample_expressions,
    stiff_damping,
    stiff_viscous,
)

START = np.radians([90.0, -90.0, 0.0])


def _column(robot, key):
    return np.array([float(j[key]) for j in robot.manifest["plant"]["joints"]])


def _rk4_reference(robot, q, qd, tau, dt, substeps):
    """Classical RK4 on q̈ = forward_dynamics(q, q̇, τ), written out, τ held."""
    h = dt / substeps
    fd = robot.forward_dynamics
    for _ in range(substeps):
        k1q, k1v = qd, fd(q, qd, tau)
        k2q, k2v = qd + h / 2 * k1v, fd(q + h / 2 * k1q, qd + h / 2 * k1v, tau)
        k3q, k3v = qd + h / 2 * k2v, fd(q + h / 2 * k2q, qd + h / 2 * k2v, tau)
        k4q, k4v = qd + h * k3v, fd(q + h * k3q, qd + h * k3v, tau)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd


def test_without_coulomb_a_sample_is_rk4_of_the_generated_dynamics(robot):
    plant = Plant(robot, coulomb=False, substeps=10)
    q0, qd0 = np.radians([60.0, -40.0, 30.0]), np.array([0.7, -1.1, 2.0])
    plant.reset(q0, qd0)
    q, qd = q0, qd0
    tpv = _column(robot, "torque_per_volt")
    for k in range(25):
        u = np.array([1.5, -2.0, 0.5]) * np.cos(0.3 * k)
        plant.step(u)
        q, qd = _rk4_reference(robot, q, qd, tpv * u, 1e-3, 10)
        np.testing.assert_allclose(plant.q, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.qd, qd, rtol=0, atol=1e-11)
    assert plant.t == pytest.approx(0.025)


def test_rk4_converges_with_fourth_order(robot):
    q0, qd0, u = np.radians([60.0, -40.0, 30.0]), np.array([2.0, -3.0, 4.0]), [5.0, -4.0, 3.0]

    def run(substeps):
        plant = Plant(robot, coulomb=False, substeps=substeps, backend="vm")
        plant.reset(q0, qd0)
        for _ in range(20):
            plant.step(u)
        return np.r_[plant.q, plant.qd]

    fine = run(80)
    err5, err10 = (np.abs(run(s) - fine).max() for s in (5, 10))
    assert err10 < 1e-10
    assert 10 < err5 / err10 < 25  # 2⁴ = 16


@needs_compiler
def test_compiled_and_virtual_machine_plants_agree(robot):
    a, b = Plant(robot, backend="compiled"), Plant(robot, backend="vm")
    for plant in (a, b):
        plant.reset(START + 0.01)
    for k in range(200):
        u = np.array([0.9, 1.5, 0.1]) + 0.5 * np.sin(0.05 * k)
        a.step(u)
        b.step(u)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-13)
    np.testing.assert_allclose(a.tau_friction, b.tau_friction, rtol=0, atol=1e-10)


def _energy_terms(robot, qs, qds, dt):
    """Kinetic energy per sample and the cumulated ∫ g(q)ᵀq̇ dt, ∫ q̇ᵀ D q̇ dt (trapezoid)."""
    H = robot.inertia.batch(qs)
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", qds, H, qds)
    g = robot.gravity.batch(qs)
    D = _column(robot, "viscous_friction")
    power_g = np.einsum("ki,ki->k", g, qds)
    power_d = np.einsum("ki,ki->k", qds * D, qds)

    def cumulated(p):
        return np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * dt)])

    return kinetic, cumulated(power_g), cumulated(power_d)


def _free_run(robot, coulomb, samples=600):
    plant = Plant(robot, coulomb=coulomb)
    plant.reset(np.radians([70.0, -50.0, 20.0]), np.array([0.5, -0.8, 1.5]))
    qs, qds = [plant.q.copy()], [plant.qd.copy()]
    for _ in range(samples):
        plant.step(np.zeros(3))
        qs.append(plant.q.copy())
        qds.append(plant.qd.copy())
    return np.array(qs), np.array(qds)


def test_energy_balance_without_coulomb(robot):
    """u = 0: KE + U + viscous losses stays constant (U from ∫ gᵀ q̇, gravity = ∂U/∂q)."""
    qs, qds = _free_run(robot, coulomb=False)
    kinetic, potential, lost = _energy_terms(robot, qs, qds, 1e-3)
    total = kinetic + potential + lost
    swing = np.ptp(kinetic)
    assert swing > 1.0  # the arm really falls: joules move between KE and U
    assert np.max(np.abs(total - total[0])) < 1e-4 * swing


def test_coulomb_friction_only_removes_energy(robot):
    qs, qds = _free_run(robot, coulomb=True)
    kinetic, potential, lost = _energy_terms(robot, qs, qds, 1e-3)
    total = kinetic + potential + lost
    swing = np.ptp(kinetic)
    assert np.all(np.diff(total) < 1e-6 * swing)
    assert total[-1] < total[0] - 0.01 * swing  # and it does remove some


def test_stiction_holds_exactly_below_the_coulomb_level(robot):
    plant = Plant(robot)
    tpv, fc = _column(robot, "torque_per_volt"), _column(robot, "coulomb_friction")
    plant.reset(START)
    push = 0.9 * fc * np.array([1.0, -1.0, 1.0])
    u = (robot.gravity(START) + push) / tpv
    for _ in range(1000):
        plant.step(u)
    np.testing.assert_array_equal(plant.qd, np.zeros(3))
    # Bit for bit: a joint at rest at both ends of a sub-step keeps its q (no creep). RK4
    # alone would move q3 = 0 by ~1e-18 rad per 200 samples (the holding torque cancels
    # the push only to rounding), which a tolerance would let through.
    np.testing.assert_array_equal(plant.q, START)
    # The friction torque is the holding torque H (v⁺ − v_free)/h, inside its cone: at
    # rest, v_free = h H⁻¹ (τ_u − g), so it cancels the push to rounding.
    np.testing.assert_allclose(plant.tau_friction, -push, rtol=1e-12)
    assert np.all(np.abs(plant.tau_friction) <= fc)


@pytest.mark.parametrize("substeps", [1, 4])
def test_a_sliding_sample_is_rk4_under_the_coulomb_torque(robot, substeps):
    """No joint sticks: a sample is RK4 of the generated dynamics with τ_u − f_c sign(q̇)
    held, i.e. fourth order, and the reported friction torque is −f_c sign(q̇)."""
    tpv, fc = _column(robot, "torque_per_volt"), _column(robot, "coulomb_friction")
    plant = Plant(robot, substeps=substeps)
    q0, qd0 = np.radians([60.0, -40.0, 30.0]), np.array([2.0, -3.0, 6.0])
    plant.reset(q0, qd0)
    q, qd = q0, qd0
    for k in range(10):
        u = np.array([1.5, -2.0, 0.5]) * np.cos(0.3 * k)
        sign = np.sign(qd)
        plant.step(u)
        q, qd = _rk4_reference(robot, q, qd, tpv * u - fc * sign, 1e-3, substeps)
        assert np.all(np.sign(qd) == sign)  # still sliding the same way: the premise
        np.testing.assert_allclose(plant.q, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.qd, qd, rtol=0, atol=1e-11)
        np.testing.assert_allclose(plant.tau_friction, -fc * sign, rtol=1e-12)


@pytest.mark.parametrize("joint", [0, 2])
def test_breakaway_from_rest_feels_friction_in_its_first_sample(robot, joint):
    """From rest (q̇ = 0), pushed by 1.5 f_c: the joint slides in the first sample already,
    against τ_f = −f_c sign(v⁺), the sign of the END velocity (at the start it is 0)."""
    tpv, fc = _column(robot, "torque_per_volt"), _column(robot, "coulomb_friction")
    plant = Plant(robot)
    plant.reset(START)
    push = np.zeros(3)
    push[joint] = -1.5 * fc[joint]
    plant.step((robot.gravity(START) + push) / tpv)
    assert plant.qd[joint] < 0
    assert plant.tau_friction[joint] == pytest.approx(fc[joint], rel=1e-12)
    others = [i for i in range(3) if i != joint]
    np.testing.assert_array_equal(plant.qd[others], 0.0)  # held by friction


def test_a_velocity_reversal_inside_a_sample_takes_the_new_sign(robot):
    """Joint 3 slides at +1e-3 rad/s and is pushed hard the other way: within the sample it
    reverses, and the Coulomb torque opposes the new (negative) velocity, +f_c."""
    tpv, fc = _column(robot, "torque_per_volt"), _column(robot, "coulomb_friction")
    plant = Plant(robot)
    plant.reset(START, np.array([0.0, 0.0, 1e-3]))
    push = np.array([0.0, 0.0, -5.0 * fc[2]])
    plant.step((robot.gravity(START) + push) / tpv)
    assert plant.qd[2] < 0
    assert plant.tau_friction[2] == pytest.approx(fc[2], rel=1e-12)


def test_breakaway_above_the_coulomb_level(robot):
    """Joint 3 pushed by 1.5 f_c3 slides (to the viscous terminal speed) while 1, 2 stick."""
    plant = Plant(robot)
    tpv, fc = _column(robot, "torque_per_volt"), _column(robot, "coulomb_friction")
    d3 = _column(robot, "viscous_friction")[2]
    plant.reset(START)
    u = (robot.gravity(START) + np.array([0.0, 0.0, 1.5 * fc[2]])) / tpv
    for _ in range(100):
        plant.step(u)
    assert plant.qd[0] == 0.0 and plant.qd[1] == 0.0
    terminal = 0.5 * fc[2] / d3
    assert plant.qd[2] == pytest.approx(terminal, rel=0.05)
    np.testing.assert_allclose(plant.tau_friction[2], -fc[2], rtol=1e-9)


def test_coulomb_step_satisfies_the_friction_cone(robot, rng):
    """v⁺ of the implicit step: τ_f = H (v⁺ − v*)/h is −f sign(v⁺) when sliding, |τ_f| ≤ f
    when stuck (checked on random inertias of the workspace and random predictions)."""
    fc, h = _column(robot, "coulomb_friction"), 1e-4
    for _ in range(60):
        q = np.array([rng.uniform(0, np.pi), rng.uniform(-3.4, 0.3), rng.uniform(-1.8, 1.8)])
        H = robot.inertia(q)
        v_star = rng.normal(size=3) * rng.choice([1e-4, 1e-3, 1e-2])
        v = np.asarray(coulomb_velocity(ca.DM(H), ca.DM(v_star), ca.DM(h * fc), 40)).ravel()
        tau_f = H @ (v - v_star) / h
        sliding = v != 0
        np.testing.assert_allclose(tau_f[sliding], -fc[sliding] * np.sign(v[sliding]),
                                   rtol=1e-6, atol=1e-9)
        assert np.all(np.abs(tau_f[~sliding]) <= fc[~sliding] * (1 + 1e-6))


def _lcp_enumeration(H, v_star, bound, damping):
    """The implicit step's v⁺ by enumeration, independent of the coordinate descent:
    every joint sticks (v_i = 0, |τ_i| ≤ bound_i) or slides with a sign s_i
    (τ_i = −bound_i s_i, sign(v_i) = s_i), where H (v − v*) + damping ∘ v = τ. The
    problem is strictly convex, so exactly one of the 3ⁿ patterns is consistent."""
    n = len(v_star)
    found = []
    for pattern in itertools.product((0, 1, -1), repeat=n):
        s = np.array(pattern, dtype=float)
        slide = s != 0
        # unknowns: v_i (sliding joints), τ_i (sticking joints)
        A = np.where(slide, (H + np.diag(damping)), 0.0)
        A[:, ~slide] = -np.eye(n)[:, ~slide]
        x = np.linalg.solve(A, H @ v_star - bound * s)
        v, tau = np.where(slide, x, 0.0), np.where(slide, -bound * s, x)
        if (np.all(np.sign(v[slide]) == s[slide])
                and np.all(np.abs(tau[~slide]) <= bound[~slide] * (1 + 1e-12))):
            found.append(v)
    assert len(found) == 1
    return found[0]


#: a wrist-like inertia: the xArm6's last joint, 8e-5 kg m², on a 0.4 kg m² joint
#: (condition number 5e4), coupled
ILL_H = np.array([[0.4, 0.004, 0.001], [0.004, 8.3e-3, 5e-5], [0.001, 5e-5, 8e-5]])


#: strongly coupled and ill-conditioned: the correlations 0.8–0.95 of C on inertias
#: 0.4, 8e-3, 8e-5 kg m²; coordinate descent contracts by 0.94 per sweep here (the Z1's
#: worst pose: 0.95)
COUPLED_H = (np.array([[1, 0.9, 0.8], [0.9, 1, 0.95], [0.8, 0.95, 1]])
             * np.sqrt(np.outer([0.4, 8e-3, 8e-5], [0.4, 8e-3, 8e-5])))


def _predictions(rng, H, fc, h, count):
    """(v*, damping) around breakaway: impulses up to 2.5 h f_c, every other one with
    the last joint's viscous friction (1 N m s/rad) taken implicitly."""
    for trial in range(count):
        v_star = np.linalg.solve(H, h * fc * rng.uniform(-2.5, 2.5, size=len(fc)))
        yield v_star, (h * np.array([0.0, 0.0, 1.0]) if trial % 2 else np.zeros(3))


def test_implicit_step_matches_the_enumeration_on_an_ill_conditioned_inertia(rng):
    """coulomb_velocity (with and without implicit damping, polished or not) against
    `_lcp_enumeration` on the ill-conditioned but weakly coupled ILL_H, predictions around
    breakaway (sticking, sliding and mixed patterns all occur)."""
    h, fc = 1e-3, np.array([1.0, 1.0, 1.0])
    seen = set()
    for v_star, damping in _predictions(rng, ILL_H, fc, h, 200):
        want = _lcp_enumeration(ILL_H, v_star, h * fc, damping)
        for sweeps, polish in ((40, False), (12, True)):
            got = np.asarray(coulomb_velocity(ca.DM(ILL_H), ca.DM(v_star), ca.DM(h * fc),
                                              sweeps, ca.DM(damping), polish)).ravel()
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(v_star).max())
            np.testing.assert_array_equal(got == 0, want == 0)
        seen.add(tuple(want == 0))
    assert len(seen) >= 4


def test_polished_step_is_exact_where_the_sweeps_are_not(rng):
    """On COUPLED_H twelve sweeps of coordinate descent miss the minimiser (by more than
    1e-9 of |v*|) in most predictions around breakaway, often with the wrong stick-slip
    pattern; the polished step (`_polished`: block pivoting from the sweeps' pattern)
    is `_lcp_enumeration`'s to rounding in all but a few, and returns the sweeps' own
    result in those."""
    h, fc = 1e-3, np.array([1.0, 1.0, 1.0])
    H, bound = ca.DM(COUPLED_H), ca.DM(h * fc)
    swept_off = wrong_pattern = polished_off = 0
    for v_star, damping in _predictions(rng, COUPLED_H, fc, h, 200):
        want = _lcp_enumeration(COUPLED_H, v_star, h * fc, damping)
        tol = 1e-9 * np.abs(v_star).max()
        swept, polished = (np.asarray(coulomb_velocity(H, ca.DM(v_star), bound, 12,
                                                       ca.DM(damping), polish)).ravel()
                           for polish in (False, True))
        swept_off += np.abs(swept - want).max() > tol
        wrong_pattern += np.any((swept == 0) != (want == 0))
        if np.abs(polished - want).max() > tol:
            polished_off += 1
            np.testing.assert_array_equal(polished, swept)
    assert swept_off >= 150 and wrong_pattern >= 20
    assert polished_off <= 5


def _constant_inertia_sample(H, D, dt, viscous):
    """The plant's sample (`sample_expressions`, one sub-step) for a constant inertia H,
    viscous friction D and no gravity or Coriolis terms: H q̈ = τ − D q̇."""
    n = len(D)
    q, v, tau = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("tau", n)
    forward_dynamics = ca.Function("fd", [q, v, tau], [ca.solve(ca.DM(H), tau - D * v)])
    inertia = ca.Function("H", [q], [ca.SX(ca.DM(H))])
    x, u, p = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n), ca.SX.sym("p", 3 * n)
    x_next, _ = sample_expressions(forward_dynamics, inertia, x, u, p, dt, 1, 12,
                                   None if viscous is None else ca.DM(viscous))
    return ca.Function("sample", [x, u, p], [x_next])


def test_a_stiff_viscous_joint_is_damped_implicitly():
    """The xArm6's divergence: a joint whose viscous time constant (8e-5 kg m² over
    1 N m s/rad: 80 µs) is far below the sample (1 ms). Explicit RK4 multiplies that
    mode by R(−12.5) ≈ 785 per sample (the old plant: a breakaway of the wrist, then
    overflow); with the stiff joint damped implicitly the sliding arm follows the exact
    solution v(t) = v∞ + exp(−H⁻¹D t)(v₀ − v∞), v∞ = D⁻¹(τ − f_c): within 3 % of the
    change while the stiff mode decays (backward Euler is first order on it: 1/(1 + hρ)
    for exp(−hρ)), within 1e-6 after 0.1 s, and at v∞ exactly."""
    H, D, fc, dt = ILL_H[1:, 1:], np.array([1.0, 1.0]), np.array([0.2, 0.2]), 1e-3
    tau = np.array([1.2, 0.7])  # torque per volt 1: u = τ
    p = np.concatenate([np.ones(2), 100 * np.ones(2), fc])
    v_inf = (tau - fc) / D
    v0 = np.array([0.3, 0.2])
    S = np.sqrt(D)[:, None] * np.linalg.inv(H) * np.sqrt(D)[None, :]  # D^½ H⁻¹ D^½
    rho, U = np.linalg.eigh(S)
    assert dt * rho.max() > 10  # stiff
    np.testing.assert_array_equal(np.asarray(stiff_damping(H, ca.DM(D), dt)).ravel(), [0, 1])

    def exact(t):  # exp(−H⁻¹D t) = D^-½ U exp(−Λ t) Uᵀ D^½
        decay = (U * np.exp(-rho * t)) @ U.T
        return v_inf + (decay * np.sqrt(D)[None, :] / np.sqrt(D)[:, None]) @ (v0 - v_inf)

    for viscous in (None, D):
        step = _constant_inertia_sample(H, D, dt, viscous)
        x = np.concatenate([np.zeros(2), v0])
        errors = []
        for k in range(1, 301):
            x = np.asarray(step(x, tau, p)).ravel()
            want = exact(k * dt)
            assert np.all(want > 0)  # both joints slide throughout: the solution holds
            errors.append(np.abs(x[2:] - want).max())
        if viscous is None:
            assert not max(errors) < 1.0  # RK4 alone: the stiff mode grows without bound
        else:
            assert max(errors) < 0.03 * np.abs(v_inf - v0).max()
            assert max(errors[100:]) < 1e-6
            np.testing.assert_allclose(x[2:], v_inf, rtol=1e-12)


def test_a_joint_without_stiff_damping_keeps_the_bits_of_rk4(robot, rng):
    """On the A465 no joint is stiff at 1 ms: the sample with the implicit-damping
    branch gives the same bits as the sample without it, and the plant's own graph
    leaves the branch out (`stiff_viscous`), as it leaves out the polished Coulomb step:
    twelve sweeps converge on the A465 (`friction_polish`)."""
    assert stiff_viscous(robot, 1e-3) is None
    assert not friction_polish(robot, 12)
    from cso_codegen.runtime.loop.plant import serialized_function

    forward_dynamics = serialized_function(robot, "forward_dynamics")
    inertia = serialized_function(robot, "inertia")
    n = robot.dof
    x, u, p = ca.SX.sym("x", 2 * n), ca.SX.sym("u", n), ca.SX.sym("p", 3 * n)
    viscous = ca.DM(_column(robot, "viscous_friction"))
    with_branch, without = (
        ca.Function("s", [x, u, p], [sample_expressions(forward_dynamics, inertia, x, u, p,
                                                        1e-3, 1, 12, d)[0]])
        for d in (viscous, None))
    params = np.concatenate([_column(robot, "torque_per_volt"),
                             _column(robot, "voltage_limit"),
                             _column(robot, "coulomb_friction")])
    for _ in range(50):
        state = np.concatenate([START + rng.normal(size=n) * 0.3,
                                rng.normal(size=n) * rng.choice([0.0, 1e-3, 0.5])])
        volts = rng.normal(size=n) * 3
        np.testing.assert_array_equal(np.asarray(with_branch(state, volts, params)),
                                      np.asarray(without(state, volts, params)))


def test_amplifier_saturation(robot):
    plant = Plant(robot, coulomb=False)
    plant.reset(START)
    u = np.array([100.0, -100.0, 5.0])
    plant.step(u)
    tpv, limit = _column(robot, "torque_per_volt"), _column(robot, "voltage_limit")
    np.testing.assert_allclose(plant.tau_joint, tpv * np.clip(u, -limit, limit))
    np.testing.assert_array_equal(plant.saturated(u), [True, True, False])


def test_encoder_quantisation(robot, rng):
    plant = Plant(robot)
    counts = _column(robot, "encoder_counts")
    np.testing.assert_allclose(plant.resolution, 2 * np.pi / counts)  # revolute joints
    assert plant.resolution[0] == pytest.approx(1.5708e-5, rel=1e-4)  # 400,000 counts
    assert plant.resolution[2] == pytest.approx(3.1105e-5, rel=1e-4)  # 202,000 counts
    for _ in range(100):
        q = rng.uniform(-3.0, 3.0, size=3)
        plant.reset(q)
        m = plant.measure()
        ticks = m / plant.resolution
        np.testing.assert_allclose(ticks, np.round(ticks), rtol=0, atol=1e-6)
        assert np.all(np.abs(m - q) <= plant.resolution / 2 * (1 + 1e-9))
    exact = Plant(robot, quantize=False)
    exact.reset(q)
    np.testing.assert_array_equal(exact.measure(), q)


def test_a_prismatic_encoder_counts_per_metre(tmp_path):
    """rrp_arm's extend joint is prismatic: 100,000 counts are per metre (10 µm), its
    revolute joints' 2^18 (the reader's default) per revolution; the plant quantises q₃
    in metres."""
    from cso_codegen import load_robot

    rrp = load_robot("rrp_arm", backend="serialized")
    joints = rrp.manifest["plant"]["joints"]
    assert [j["encoder_counts"] for j in joints] == [2**18, 2**18, 100000]
    want = [2 * np.pi / 2**18, 2 * np.pi / 2**18, 1e-5]
    np.testing.assert_allclose([j["encoder_resolution"] for j in joints], want, rtol=1e-15)
    plant = Plant(rrp, quantize=True)
    np.testing.assert_allclose(plant.resolution, want, rtol=1e-15)
    plant.reset(np.array([0.3, -0.2, 0.1234567]))
    assert plant.measure()[2] == pytest.approx(0.12346, abs=1e-12)


def test_a_urdf_prismatic_joint_defaults_to_a_linear_encoder():
    from pathlib import Path

    import derive
    from derive.urdf import DEFAULT_ENCODER_COUNTS, DEFAULT_LINEAR_ENCODER_COUNTS

    urdf = Path(__file__).resolve().parents[1] / "derive" / "robots" / "rrp_arm.urdf"
    desc = derive.load_description(urdf)  # the URDF alone: no TOML wrapper
    assert [j.encoder_counts for j in desc.joints] == [
        DEFAULT_ENCODER_COUNTS, DEFAULT_ENCODER_COUNTS, DEFAULT_LINEAR_ENCODER_COUNTS]
    assert desc.joints[2].encoder_resolution == pytest.approx(1e-5, rel=1e-15)
    assert desc.joints[0].encoder_resolution == pytest.approx(2 * np.pi / 2**18, rel=1e-15)
    assert DEFAULT_ENCODER_COUNTS == 2**18


def test_bad_encoder_counts_name_the_unit_of_the_joint_type():
    from derive import DescriptionError
    from derive.fields import FieldReader

    reader = FieldReader("arm.toml")
    with pytest.raises(DescriptionError, match=r"joints\[2\]\.encoder_counts.*counts/m"):
        reader.counts(0, "joints[2].encoder_counts", revolute=False)
    with pytest.raises(DescriptionError, match=r"counts/rev"):
        reader.counts(4096.0, "joints[0].encoder_counts")


def test_plant_arguments_are_checked(robot):
    with pytest.raises(ValueError, match="substeps"):
        Plant(robot, substeps=0)
    with pytest.raises(ValueError, match="dt"):
        Plant(robot, dt=-1e-3)
    with pytest.raises(ValueError, match="coulomb_friction"):
        Plant(robot, coulomb_friction=[-1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="backend"):
        Plant(robot, backend="gpu")


def test_convergence_study_one_sample_errors_fall_with_sub_steps(robot):
    """plant_convergence.one_sample on the first 0.3 s of the paper's experiment (start,
    breakaway, sticking): the plant's one-sample error against 64 sub-steps falls as the
    count grows, and stays below one encoder count already at one sub-step."""
    from dataclasses import replace

    from cso_codegen.bench.plant_convergence import one_sample
    from cso_codegen.runtime.experiment.definition import paper_experiment

    experiment = replace(paper_experiment(), duration=0.3)
    rows = one_sample(robot, experiment, reference=8, fine=64, counts=(1, 4, 16))
    worst = [max(r["max_dq_counts"]) for r in rows]
    assert worst[0] < 1.0
    assert worst[0] > worst[1] > worst[2]
    assert all(isinstance(r["readings_off"], int) for r in rows)
