"""The first guess of the gains, from the sampled closed loop at the start pose.

The controller is model-free; its first gains need not be. Before any tuning, this
module chooses them from what the project knows at generation time and at the start
pose q₀: the plant's inertia H(q₀) (the model seeds the gains here and never enters the
controller), the torque per volt b_i, the voltage limit u_max,i, the encoder resolution
δ_i, the sample period T and the joint path of the move. The derivation, with the
numbers it rests on, is in docs/FIRST_GUESS.md; in short:

1. **Modes.** With scalar task gains (Λ_x = Λ_z = λI, K_β, K_γ, k_d) and
   K_p,i = κ m_i / b_i, the law (18) linearised at q₀ (J, H constant, no friction,
   no gravity) gives ẍ = −J H⁻¹ B K_p J⁻¹ s_o. That matrix has the eigenvalues
   κ e_j, e_j = eig(H⁻¹ M) with M = diag(m) (real, positive: H⁻¹ M is similar to the
   symmetric M^½ H⁻¹ M^½). In its eigenbasis the loop splits into scalar loops, one
   per mode, each the law on a unit mass with gain κ e_j (`loop_matrix`). The modes
   are read over every plant the goal covers (`plant_inertias`): H at q₀ and at the
   end of the move, each also with the default payload at the tool (H + m J_pᵀ J_p).
1'. **Joint scaling.** m narrows the modes over those plants: the local minimum of
   log(e_max / e_min) by coordinate descent on log m from diag H(q₀)
   (`joint_scaling`), scaled so that the fastest mode stays where diag H(q₀) puts it.
2. **Sampled stability.** Each scalar loop is sampled exactly as the generated step
   runs it (forward Euler at T, zero-order hold on the plant), a 5 × 5 map. Its
   spectral radius is below 1 for κ e T < 2 and, with k_d = 3λ and the integral of
   rule 5, for κ e ≥ 0.6λ. The rule keeps κ e_max T ≤ ``FAST_MODE_STEP`` (0.8: at
   twice the sample period, a tuning scenario, 1.6) and κ e_min ≥ λ.
3. **Encoder noise.** The reading q̃ = q + n, n the quantisation error, reaches the
   input through one direct path: u = −K_p J⁻¹ s_o and s_o contains k_d z, so a
   count moves u_i by K_p,i k_d δ_i at once and the input's variation per second
   from n is about K_p,i k_d ν_i, where ν_i = Σ_k |n_{k+1} − n_k| / duration along
   the move's joint path (the encoder's own noise rate, computed here). It is held to
   ``NOISE_SHARE`` of the smoothness goal 3 u_max,i per second, and one count to
   ``COUNT_SHARE`` of u_max,i.
4. **Bandwidth.** κ = λ max(4, 1/e_min) and k_d = 3λ (the stable corner of the
   scalar loop with its slowest pole near −0.8λ); λ is the largest value that keeps
   rules 2 and 3, at most ``BANDWIDTH_CAP`` (24 1/s, the paper's average Λ_x).
5. **Integral.** σ̇ = K_β s_1 + sign(s_1) (16) enters s_o as K_γ σ: a PI on s_1 with
   corner μ = K_β K_γ, set to λ/4 (``INTEGRAL_PER_LAMBDA``), plus the sign term, which
   moves u at up to Σ_j |K_p,i (J⁻¹)_ij| K_γ volts per second while s_1 chatters about
   0. K_γ is the largest value, at most ``K_GAMMA_CAP``, that keeps that rate within
   the rest of the smoothness goal, (1 − ``NOISE_SHARE``) 3 u_max,i; K_β = μ / K_γ.
   k = 0.01 and the exact sign, as in the paper.

`first_guess` returns the gains and every number of the derivation (`FirstGuess`), so
the experiment file and the tuner can say which rule bound the bandwidth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .task import position_count

BANDWIDTH_CAP = 24.0  # 1/s: the paper's average Λ_x; the loop needs no more
KAPPA_PER_LAMBDA = 4.0  # κ = 4λ (velocity loop over position loop)
KD_PER_LAMBDA = 3.0  # k_d = 3λ (observer over position loop)
FAST_MODE_STEP = 0.8  # κ e_max T: the fastest mode's step; at 2T it is 1.6, under the limit 2
NOISE_SHARE = 0.5  # of the smoothness goal TV ≤ 3 u_max per second, for encoder noise
COUNT_SHARE = 0.05  # of u_max: the input step one encoder count may cause
TV_GOAL_PER_U_MAX = 3.0  # the smoothness goal: TV ≤ 3 u_max per second
INTEGRAL_PER_LAMBDA = 0.25  # μ = K_β K_γ = λ / 4: the PI corner below the position loop
K_GAMMA_CAP = 0.3  # task units/s per unit of σ: the sign term's largest ramp
DECAY = 0.01


@dataclass(frozen=True)
class FirstGuess:
    """The first-guess gains and the numbers they were derived from (SI units)."""

    gains: dict  # a [gains] table: Kp (per joint), the task gains, k_d, k, sign_eps
    bandwidth: float  # λ [1/s]
    kappa: float  # κ [1/s]
    mode_spread: tuple[float, float]  # (e_min, e_max) of M H⁻¹ over the plants checked
    bound_by: str  # "encoder", "sampling" or "cap": the rule that set λ
    noise_rate: tuple[float, ...]  # ν_i [rad/s or m/s]
    count_step: tuple[float, ...]  # K_p,i k_d δ_i [V]: the input step of one count
    noise_tv: tuple[float, ...]  # K_p,i k_d ν_i [V/s]: expected variation from the encoder
    spectral_radius: float  # of the sampled scalar loop, largest over the modes
    sample_period: float  # T [s]
    scaling: tuple[float, ...] = ()  # m_i / H_ii(q₀): rule 1's joint scaling
    payload: float = 0.0  # [kg] the tool mass whose plant joined the modes

    def summary(self) -> list[str]:
        """The derivation in a few lines (for the experiment file and the tuner)."""
        e_min, e_max = self.mode_spread
        return [
            f"first guess from the sampled loop at q0 (docs/FIRST_GUESS.md): "
            f"lambda = {self.bandwidth:.3g} 1/s (bound by {self.bound_by}), "
            f"kappa = {self.kappa:.3g} 1/s, k_d = {KD_PER_LAMBDA:g} lambda",
            "modes of M H^-1 (M = diag(m), m/H_ii = "
            + ", ".join(f"{v:.3g}" for v in self.scaling)
            + f"; payload {self.payload:.3g} kg): {e_min:.3g} ... {e_max:.3g}; fastest step "
            f"kappa e T = {self.kappa * e_max * self.sample_period:.3g}; spectral radius "
            f"{self.spectral_radius:.6f}",
            "one encoder count moves u by " + ", ".join(f"{v:.3g}" for v in self.count_step)
            + " V; expected encoder variation " + ", ".join(f"{v:.3g}" for v in self.noise_tv)
            + " V/s",
        ]


def loop_matrix(kappa: float, lam_x: float, lam_z: float, k_d: float, k_beta: float,
                k_gamma: float, T: float) -> np.ndarray:
    """The sampled scalar loop of one mode (module docstring, rule 1): the map of
    [p, ṗ, x̂, x̂˙_o, σ] over one sample, regulation (x_d ≡ 0, s_d ≡ 0, sign term out).

    The controller is the generated step's: z = p − x̂, x̂˙ = x̂˙_o + (λ_z + k_d) z (7),
    s = x̂˙ + λ_x x̂ (11), s_o = s − λ_z z + K_γ σ (17), then forward Euler of
    x̂, x̂˙_o (8) and σ (16). The plant is a unit mass under p̈ = −κ s_o, held over T.
    """
    e = np.eye(5)
    z = e[0] - e[2]
    xhat_dot = e[3] + (lam_z + k_d) * z
    s = xhat_dot + lam_x * e[2]
    s_o = s - lam_z * z + k_gamma * e[4]
    accel = -kappa * s_o
    return np.array([
        e[0] + T * e[1] + 0.5 * T * T * accel,
        e[1] + T * accel,
        e[2] + T * xhat_dot,
        e[3] + T * (-lam_x * xhat_dot + k_d * lam_z * z),
        e[4] + T * k_beta * s,
    ])


def spectral_radius(A: np.ndarray) -> float:
    """The largest |eigenvalue| of A: the sampled loop is stable when it is below 1."""
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def plant_inertias(robot, poses: np.ndarray, payload: float = 0.0) -> list[np.ndarray]:
    """H(q) at every pose of ``poses`` and, for ``payload`` > 0, H(q) + m J_pᵀ J_p too: a
    point mass m at the tool (J_p: the position rows of the analytical Jacobian), the
    heaviest plant the goal's payload range covers."""
    k = position_count(robot.manifest)
    out = []
    for q in np.atleast_2d(poses):
        H = np.asarray(robot.inertia(q), dtype=float)
        out.append(H)
        if payload > 0:
            J_p = np.asarray(robot.jacobian(q), dtype=float)[:k]
            out.append(H + payload * J_p.T @ J_p)
    return out


def _modes(m: np.ndarray, inertias: list[np.ndarray]) -> tuple[float, float]:
    """(smallest, largest) eigenvalue of M H⁻¹ over ``inertias``, M = diag(m)."""
    lows, highs = [], []
    r = 1.0 / np.sqrt(m)
    scale = np.outer(r, r)
    for H in inertias:
        e = 1.0 / np.linalg.eigvalsh(H * scale)  # eig(M H⁻¹) = 1/eig(M^-½ H M^-½)
        lows.append(e.min())
        highs.append(e.max())
    return float(min(lows)), float(max(highs))


def joint_scaling(inertias: list[np.ndarray], start: np.ndarray,
                  tolerance: float = 1e-3) -> np.ndarray:
    """The diagonal M = diag(m) that narrows the modes of M H⁻¹ over ``inertias`` (rule 1'):
    m minimises log(e_max / e_min), found by coordinate descent on log m from ``start``
    (diag H(q₀)), each coordinate moved by ±step while that lowers the spread, the step
    halved from 1 down to ``tolerance``. Deterministic; a local minimum of a non-convex
    function, never worse than ``start``. Scaled so that the geometric mean of m / start
    is 1 (the spread does not depend on the scale)."""
    x = np.log(np.asarray(start, dtype=float))

    def spread(y: np.ndarray) -> float:
        low, high = _modes(np.exp(y), inertias)
        return math.log(high / low)

    best, step = spread(x), 1.0
    while step >= tolerance:
        moved = False
        for i in range(x.size):
            for sign in (1.0, -1.0):
                y = x.copy()
                y[i] += sign * step
                value = spread(y)
                if value < best - 1e-12:
                    x, best, moved = y, value, True
        if not moved:
            step /= 2
    x -= np.mean(x - np.log(start))
    return np.exp(x)


def encoder_noise_rate(q_path: np.ndarray, resolution: np.ndarray, duration: float
                       ) -> np.ndarray:
    """ν_i = Σ_k |n_{k+1} − n_k| / duration, n = round(q/δ) δ − q the quantisation error
    of the reading along ``q_path`` (one row per sample)."""
    q_path = np.asarray(q_path, dtype=float)
    n = np.round(q_path / resolution) * resolution - q_path
    return np.abs(np.diff(n, axis=0)).sum(axis=0) / duration


def joint_path(q_samples: np.ndarray, t_samples: np.ndarray, T: float, duration: float
               ) -> np.ndarray:
    """The joint path at every sample 0, T, …, duration, by linear interpolation of
    (t_samples, q_samples) and held at its last value."""
    t = np.arange(0.0, duration + 0.5 * T, T)
    return np.column_stack([np.interp(t, t_samples, q_samples[:, i])
                            for i in range(q_samples.shape[1])])


def first_guess(robot, q0: np.ndarray, q_path: np.ndarray, T: float, duration: float,
                poses: np.ndarray | None = None, payload: float = 0.0) -> FirstGuess:
    """The first-guess gains (module docstring) for ``robot`` at ``q0``.

    ``q_path``: the move's joint path at the sample period (rows), for the encoder's
    noise rate; ``poses``: joint configurations whose modes must stay inside the rules
    (default: q₀ and the path's last row); ``payload`` [kg]: the heaviest point mass at
    the tool the gains must hold (its plant joins the modes of rules 1 and 2)."""
    joints = robot.manifest["plant"]["joints"]
    b = np.array([float(j["torque_per_volt"]) for j in joints])
    u_max = np.array([float(j["voltage_limit"]) for j in joints])
    delta = np.array([float(j["encoder_resolution"]) for j in joints])
    q0 = np.asarray(q0, dtype=float)
    poses = np.vstack([q0, q_path[-1]]) if poses is None else poses
    inertias = plant_inertias(robot, poses, payload)
    diagonal = np.diag(np.asarray(robot.inertia(q0), dtype=float))
    m = joint_scaling(inertias, diagonal)
    low, high = _modes(m, inertias)
    e_max = _modes(diagonal, inertias)[1]  # the fastest mode stays where diag H puts it:
    m *= e_max / high  # the modes scale with m
    e_min = low * e_max / high
    ratio = max(KAPPA_PER_LAMBDA, 1.0 / e_min)  # κ / λ: the slowest mode keeps κ e ≥ λ
    nu = encoder_noise_rate(q_path, delta, duration)
    # K_p,i k_d = (κ m_i / b_i) (3λ) = 3 ratio λ² m_i / b_i, bounded per joint by
    # the noise share of the TV goal and by one count's step
    budget = np.minimum(NOISE_SHARE * TV_GOAL_PER_U_MAX * u_max / np.maximum(nu, 1e-300),
                        COUNT_SHARE * u_max / delta)
    lam_encoder = float(np.sqrt(np.min(budget * b / m) / (KD_PER_LAMBDA * ratio)))
    lam_sampling = FAST_MODE_STEP / (T * e_max * ratio)
    candidates = {"encoder": lam_encoder, "sampling": lam_sampling, "cap": BANDWIDTH_CAP}
    bound_by = min(candidates, key=candidates.get)
    lam = candidates[bound_by]
    kappa = ratio * lam
    k_d = KD_PER_LAMBDA * lam
    kp = kappa * m / b
    sign_rate = np.abs(kp[:, None] * np.asarray(robot.jacobian_inv(q0))).sum(axis=1)
    k_gamma = float(min(K_GAMMA_CAP, np.min((1.0 - NOISE_SHARE) * TV_GOAL_PER_U_MAX * u_max
                                            / sign_rate)))
    k_beta = INTEGRAL_PER_LAMBDA * lam / k_gamma
    radius = max(spectral_radius(loop_matrix(kappa * e, lam, lam, k_d, k_beta, k_gamma, T))
                 for e in (e_min, e_max))
    gains = {"Kp": [float(f"{v:.4g}") for v in kp],
             "Lambda_x": float(f"{lam:.4g}"), "Lambda_z": float(f"{lam:.4g}"),
             "K_beta": float(f"{k_beta:.4g}"), "K_gamma": float(f"{k_gamma:.4g}"),
             "k_d": float(f"{k_d:.4g}"), "k": DECAY, "sign_eps": 0.0}
    guess = FirstGuess(gains, lam, kappa, (e_min, e_max), bound_by,
                       tuple(float(v) for v in nu), tuple(float(v) for v in kp * k_d * delta),
                       tuple(float(v) for v in kp * k_d * nu), radius, float(T),
                       tuple(float(v) for v in m / np.diag(inertias[0])), float(payload))
    if not math.isfinite(lam) or lam <= 0:
        raise ValueError(f"{robot.name}: first guess: no positive bandwidth "
                         f"({', '.join(f'{k} {v:.3g}' for k, v in candidates.items())})")
    return guess
