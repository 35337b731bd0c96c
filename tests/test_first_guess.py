"""The first guess of the gains from the sampled closed loop (runtime/experiment/first_guess.py).

The scalar loop is checked against the paper's equations written here again as a
continuous-time linear system (SymPy, independent of the module), the encoder's noise
rate against its two analytic limits, the mode decomposition against Pinocchio's H, and
the rule against its own constraints. The closed-loop runs of the first guess on every
shipped robot are the proof that matters: each converges without saturating, within
5 mm / 2° after settling (the issue's bar for a guess before any tuning).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from cso_codegen.runtime.experiment import first_guess as fg


def _continuous_matrix(kappa, lam_x, lam_z, k_d, k_beta, k_gamma) -> np.ndarray:
    """d/dt [p, ṗ, x̂, x̂˙_o, σ] of (5)–(18) with x_d ≡ 0, s_d ≡ 0, no sign term, on
    p̈ = −κ s_o, from the paper's equations (docs/EQUATIONS.md)."""
    p, v, xh, w, sig = sp.symbols("p v xh w sig")
    z = p - xh                                  # (5)
    xh_dot = w + lam_z * z + k_d * z            # (7)
    s = xh_dot + lam_x * xh                     # (11), x_d = 0
    s1 = s                                      # (12), s_d = 0
    s_o = (xh_dot - lam_z * z) - (-lam_x * xh - k_gamma * sig)   # (17) = (6) − (10)
    rhs = [v, -kappa * s_o, xh_dot, -lam_x * xh_dot + k_d * lam_z * z, k_beta * s1]
    return np.array(sp.Matrix(rhs).jacobian([p, v, xh, w, sig]), dtype=float)


@pytest.mark.parametrize("gains", [(96.0, 24.0, 24.0, 72.0, 20.0, 0.3),
                                   (40.0, 7.0, 13.0, 25.0, 3.0, 0.08)])
def test_loop_matrix_is_the_sampled_paper_loop(gains):
    """(A(T) − I)/T → the continuous loop of the paper's equations as T → 0, and the
    error is first order in T (forward Euler)."""
    A_c = _continuous_matrix(*gains)
    errors = []
    for T in (1e-5, 1e-6):
        errors.append(np.abs((fg.loop_matrix(*gains, T) - np.eye(5)) / T - A_c).max())
    assert errors[1] < 1e-3 * np.abs(A_c).max()
    assert 5 < errors[0] / errors[1] < 20  # first order


def test_sampled_loop_stability_limit():
    """The velocity loop's step κT: stable below 2, unstable above (the plant's Euler
    velocity update v(1 − κT)); the rule keeps the fastest mode at FAST_MODE_STEP."""
    lam, T = 24.0, 1e-3
    args = (lam, lam, 3 * lam, lam, 0.25)
    assert fg.spectral_radius(fg.loop_matrix(1.5 / T, *args, T)) < 1.0
    assert fg.spectral_radius(fg.loop_matrix(2.5 / T, *args, T)) > 1.0
    # a mode too slow for its observer is unstable too (κ e < λ/5 with k_d = 3λ)
    assert fg.spectral_radius(fg.loop_matrix(0.1 * lam, *args, T)) > 1.0
    assert fg.spectral_radius(fg.loop_matrix(1.0 * lam, *args, T)) < 1.0


def test_encoder_noise_rate_limits():
    """Slow motion: the reading's error is a sawtooth, ν = 2|v|; fast motion (many counts
    a sample, at a changing speed): the error is uniform and independent from sample to
    sample, E|n_{k+1} − n_k| = δ/3, so ν = δ/(3T)."""
    delta, T, duration = 1e-3, 1e-3, 20.0
    t = np.arange(0.0, duration + T / 2, T)[:, None]
    slow = fg.encoder_noise_rate(0.01 * t, np.array([delta]), duration)
    assert slow[0] == pytest.approx(2 * 0.01, rel=0.02)
    fast = fg.encoder_noise_rate(t * t, np.array([delta]), duration)  # v = 2t
    assert fast[0] == pytest.approx(delta / (3 * T), rel=0.05)


@pytest.fixture(scope="module", params=["a465", "rrp_arm", "two_link_planar"])
def shipped(request):
    from generated_robots import load_shipped

    return load_shipped(request.param, backend="serialized")


def test_modes_are_the_linearised_task_loop(shipped):
    """With K_p,i = κ m_i / b_i, the task-space loop gain J H⁻¹ B K_p J⁻¹ has the
    eigenvalues κ eig(M H⁻¹), with and without the payload at the tool (H from
    Pinocchio, the payload's H + m J_pᵀ J_p from its Jacobian: the same numbers from
    elsewhere); the guess's e_min is the smallest of them over its poses."""
    pin_ref = pytest.importorskip("pinocchio_reference")
    from cso_codegen.runtime.experiment.default_experiment import build_default_experiment
    from cso_codegen.runtime.experiment.scenarios import default_payload
    from cso_codegen.runtime.experiment.task import position_count

    desc, robot = shipped
    default = build_default_experiment(robot)
    guess = default.guess
    q0 = default.q_start
    ref = pin_ref.Reference.from_description(desc)
    H = ref.inertia(q0)
    k = position_count(robot.manifest)
    J_p = np.asarray(robot.jacobian(q0))[:k]
    m = default_payload(robot)
    assert guess.payload == pytest.approx(m) and m > 0
    b = np.array([j.torque_per_volt for j in desc.joints])
    kp = np.asarray(default.gains["Kp"])
    M = np.asarray(guess.scaling) * np.diag(H)
    J = np.asarray(robot.jacobian(q0))
    slowest = []
    for plant in (H, H + m * J_p.T @ J_p):
        loop = J @ np.linalg.solve(plant, np.diag(b * kp)) @ np.linalg.inv(J)
        modes = np.sort(np.linalg.eigvals(loop).real)
        expected = np.sort(np.linalg.eigvals(np.linalg.solve(plant, np.diag(M))).real)
        assert modes == pytest.approx(guess.kappa * expected, rel=2e-3)  # Kp to 4 digits
        slowest.append(modes[0])
    assert guess.kappa * guess.mode_spread[0] <= min(slowest) * (1 + 2e-3)


def _spread(m, inertias):
    """e_max / e_min of eig(diag(m) H⁻¹) over ``inertias``, by generalised eigenvalues
    (numpy's eig of H⁻¹ M, not the module's symmetric form)."""
    e = np.concatenate([np.linalg.eigvals(np.linalg.solve(H, np.diag(m))).real
                        for H in inertias])
    return e.max() / e.min()


def _spd(rng, n, coupling):
    A = rng.normal(size=(n, n))
    d = np.exp(rng.uniform(-3, 1, n))
    H = np.diag(d) + coupling * (A @ A.T) * np.sqrt(np.outer(d, d)) / n
    return H


def test_joint_scaling_two_joints_is_the_diagonal():
    """For one 2 × 2 plant, equal diagonals of M^-½ H M^-½ minimise its condition
    number (closed form: the eigenvalues are (1 ± |c|/√(ad)) a/m₁ then), so the
    scaling is diag H itself, up to scale."""
    H = np.array([[2.0, 0.9], [0.9, 0.7]])
    m = fg.joint_scaling([H], np.array([1.0, 1.0]))
    assert m[0] / m[1] == pytest.approx(H[0, 0] / H[1, 1], rel=2e-3)
    c = 0.9 / np.sqrt(2.0 * 0.7)
    assert _spread(m, [H]) == pytest.approx((1 + c) / (1 - c), rel=1e-5)
    assert np.prod(m) == pytest.approx(1.0)  # the geometric mean of m / start is 1


def test_joint_scaling_against_a_grid_search():
    """Three joints, a plant and a heavier one (a payload's rank-3 term): the coordinate
    descent reaches the grid search's minimum over the two free log-ratios (0.02 steps),
    and is never worse than diag H; a diagonal plant needs no scaling at all."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        H = _spd(rng, 3, 2.0)
        P = rng.normal(size=(3, 3)) * 0.5
        inertias = [H, H + P.T @ P]
        m = fg.joint_scaling(inertias, np.diag(H))
        r = np.arange(-3.0, 3.0, 0.02)
        a, c = (g.ravel() for g in np.meshgrid(r, r))
        grid = np.diag(H) * np.exp(np.column_stack([np.zeros_like(a), a, c]))  # (N, 3)
        e = np.concatenate([np.linalg.eigvals(np.linalg.inv(X)[None] * grid[:, None, :]).real
                            for X in inertias], axis=1)  # eig(H⁻¹ M) for every grid M
        best = float(np.min(e.max(axis=1) / e.min(axis=1)))
        assert _spread(m, inertias) <= best * (1 + 2e-3)
        assert _spread(m, inertias) <= _spread(np.diag(H), inertias) * (1 + 1e-12)
    D = np.diag([3.0, 0.2, 0.05])
    assert _spread(fg.joint_scaling([D], np.ones(3)), [D]) <= np.exp(2e-3)  # the tolerance


def test_joint_scaling_narrows_a_coupled_seven_axis_plant():
    """A strongly coupled seven-axis plant with a payload: the scaling narrows the modes
    (on the Panda, 110 → 70), and no single coordinate moved by twice the tolerance
    narrows them further (a local minimum)."""
    rng = np.random.default_rng(3)
    H = _spd(rng, 7, 4.0)
    P = rng.normal(size=(3, 7)) * 0.4
    inertias = [H, H + P.T @ P]
    m = fg.joint_scaling(inertias, np.diag(H))
    spread = _spread(m, inertias)
    assert spread < 0.9 * _spread(np.diag(H), inertias)
    for i in range(7):
        for step in (2e-3, -2e-3):
            y = m.copy()
            y[i] *= np.exp(step)
            assert _spread(y, inertias) >= spread * (1 - 1e-9)


def test_rule_keeps_its_constraints(shipped):
    """Every constraint of the rule holds, and the binding one is tight."""
    from cso_codegen.runtime.experiment.default_experiment import build_default_experiment

    desc, robot = shipped
    guess = build_default_experiment(robot).guess
    u_max = np.array([j.voltage_limit for j in desc.joints])
    e_min, e_max = guess.mode_spread
    T = guess.sample_period
    assert guess.kappa * e_max * T <= fg.FAST_MODE_STEP * (1 + 1e-9)
    assert guess.kappa * e_min >= guess.bandwidth * (1 - 1e-9)
    assert guess.bandwidth <= fg.BANDWIDTH_CAP
    limit = fg.NOISE_SHARE * fg.TV_GOAL_PER_U_MAX * u_max
    assert np.all(np.asarray(guess.noise_tv) <= limit * 1.01)  # gains rounded to 4 digits
    assert np.all(np.asarray(guess.count_step) <= fg.COUNT_SHARE * u_max * 1.01)
    if guess.bound_by == "encoder":
        tight = np.max(np.maximum(np.asarray(guess.noise_tv) / limit,
                                  np.asarray(guess.count_step) / (fg.COUNT_SHARE * u_max)))
        assert tight == pytest.approx(1.0, rel=0.01)
    assert guess.spectral_radius < 1.0
    g = guess.gains
    assert g["k_d"] == pytest.approx(fg.KD_PER_LAMBDA * g["Lambda_x"], rel=1e-3)
    assert g["K_beta"] * g["K_gamma"] == pytest.approx(
        fg.INTEGRAL_PER_LAMBDA * g["Lambda_x"], rel=2e-3)
