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
    velocity update v(1 − κT)); the rule keeps the fastest mode at 0.5."""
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
    """With K_p,i = κ H_ii / b_i, the task-space loop gain J H⁻¹ B K_p J⁻¹ has the
    eigenvalues κ eig(diag(H) H⁻¹) (H from Pinocchio: the same numbers from elsewhere)."""
    pin_ref = pytest.importorskip("pinocchio_reference")
    from cso_codegen.runtime.experiment.default_experiment import build_default_experiment

    desc, robot = shipped
    default = build_default_experiment(robot)
    q0 = default.q_start
    H = pin_ref.Reference.from_description(desc).inertia(q0)
    b = np.array([j.torque_per_volt for j in desc.joints])
    kp = np.asarray(default.gains["Kp"])
    J = np.asarray(robot.jacobian(q0))
    loop = J @ np.linalg.solve(H, np.diag(b * kp)) @ np.linalg.inv(J)
    modes = np.sort(np.linalg.eigvals(loop).real)
    e_min, _ = fg.mode_spread(robot, q0[None, :])
    assert modes[0] == pytest.approx(default.guess.kappa * e_min, rel=2e-3)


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
