"""Every robot's generated control-observer against a hand-written (5)–(18).

The reference below is written from the equations (docs/EQUATIONS.md) in numpy and shares
no code with the law's graph (cso_codegen/codegen/law.py): it takes x = f(q) and J(q)
from the robot's generated ``fk`` and ``jacobian`` (tested on their own against finite
differences and Pinocchio) and solves J v = s_o itself. It is run on gains that tell the
blocks apart: K_p = diag(6, 8, 11, …) not uniform, Λ_z ≠ Λ_x, every diagonal unequal,
and a reference already in motion at t = 0 (ẋ_d(0) ≠ 0, so s(0) = −ẋ_d(0) + Λ_x x̄(0)).

Checked for init and for 30 samples of the step, on the compiled C (when a compiler is
there), the serialized CasADi functions, and the firmware's step kernel.
"""

from __future__ import annotations

import numpy as np
import pytest
from generated_robots import load_shipped
from toolchain import needs_compiler

T = 1e-3
STEPS = 30
ROBOTS = {  # a configuration well away from singularities (conditioning > 0.15)
    "a465": np.radians([10.0, 20.0, -30.0, 20.0, -50.0, 30.0]),
    "a465_planar": np.radians([80.0, -75.0, 10.0]),
    "rrp_arm": np.array([0.4, 0.3, 0.25]),
    "two_link_planar": np.array([0.5, 1.2]),
}
BACKENDS = ["compiled", "serialized"]


def _diag(values, n):
    return np.array([values[i % len(values)] * (1 + 0.1 * (i // len(values)))
                     for i in range(n)])


def reference_gains(n: int, sign_eps: float) -> dict:
    """Unequal, non-uniform diagonals; Λ_z differs from Λ_x in every entry."""
    return {"Kp": _diag((6.0, 8.0, 11.0), n), "Lambda_x": _diag((19.0, 30.0, 24.0), n),
            "Lambda_z": _diag((41.0, 12.0, 57.0), n), "K_beta": _diag((8.0, 14.0, 10.0), n),
            "K_gamma": _diag((0.8, 0.3, 1.7), n), "k_d": 30.0, "k": 0.7,
            "sign_eps": sign_eps}


def gain_vector(layout: list[dict], g: dict) -> np.ndarray:
    size = max(e["offset"] + e["size"] for e in layout)
    vec = np.empty(size)
    for e in layout:
        vec[e["offset"]:e["offset"] + e["size"]] = g[e["name"]]
    return vec


def reference_in_motion(x_c: np.ndarray):
    """x_d(t) = x_c + a ⊙ sin(ω t + φ): moving at t = 0, with its exact derivatives."""
    n = x_c.size
    a = 0.01 * (1 + np.arange(n) % 3)
    w = 3.0 + np.arange(n)
    phi = 0.4 + 0.5 * np.arange(n)

    def at(t):
        return (x_c + a * np.sin(w * t + phi), a * w * np.cos(w * t + phi),
                -a * w**2 * np.sin(w * t + phi))
    return at


def _sign(v, eps):
    return v / (np.abs(v) + eps) if eps > 0 else np.sign(v)


class HandWrittenLaw:
    """(5)–(18), forward Euler at T for x̂, x̂˙_o and σ; state [x̂, x̂˙_o, σ, s(0)]."""

    def __init__(self, robot, g: dict):
        self.fk, self.jacobian, self.g = robot.fk, robot.jacobian, g

    def init(self, q0, x_d0, xd_dot0, start: str) -> np.ndarray:
        g = self.g
        x0 = self.fk(q0)
        xhat = x0.copy() if start == "measured" else np.array(x_d0, dtype=float)
        z0 = x0 - xhat
        xhat_dot_o = -g["Lambda_z"] * z0 - g["k_d"] * z0       # so that x̂˙(0) = 0 (7)
        s0 = 0.0 - xd_dot0 + g["Lambda_x"] * (xhat - x_d0)       # (11) at t = 0
        return np.concatenate([xhat, xhat_dot_o, np.zeros_like(xhat), s0])

    def step(self, q, t, state, x_d, xd_dot, xd_ddot):
        g = self.g
        n = q.size
        xhat, xhat_dot_o, sigma, s0 = (state[i * n:(i + 1) * n] for i in range(4))
        x = self.fk(q)
        z = x - xhat                                                     # (5)
        xhat_dot = xhat_dot_o + g["Lambda_z"] * z + g["k_d"] * z         # (7)
        xo_dot = xhat_dot - g["Lambda_z"] * z                            # (6)
        s = xhat_dot - xd_dot + g["Lambda_x"] * (xhat - x_d)            # (11)
        s_d = s0 * np.exp(-g["k"] * t)                                   # (13)
        s1 = s - s_d                                                     # (12)
        xr_dot = (xd_dot - g["Lambda_x"] * (xhat - x_d) + s_d
                  - g["K_gamma"] * sigma)                                # (10)
        s_o = xo_dot - xr_dot                                            # (17)
        tau = -g["Kp"] * np.linalg.solve(self.jacobian(q), s_o)          # (18)
        sigma_dot = g["K_beta"] * s1 + _sign(s1, g["sign_eps"])          # (16)
        xhat_ddot_o = (xd_ddot - g["Lambda_x"] * (xhat_dot - xd_dot) - g["k"] * s_d
                       + g["k_d"] * g["Lambda_z"] * z)                   # (8)
        nxt = np.concatenate([xhat + T * xhat_dot, xhat_dot_o + T * xhat_ddot_o,
                              sigma + T * sigma_dot, s0])
        return tau, nxt, dict(x=x, z=z, xhat_dot=xhat_dot, s=s, s1=s1)


@pytest.fixture(scope="module", params=[
    pytest.param((name, backend), id=f"{name}-{backend}",
                 marks=[needs_compiler] if backend == "compiled" else [])
    for name in ROBOTS for backend in BACKENDS])
def loaded(request):
    name, backend = request.param
    return name, load_shipped(name, backend=backend)[1]


def _joint_path(q_c: np.ndarray):
    """A wandering measured path near q_c (not a solution of anything)."""
    n = q_c.size
    return lambda k: q_c + 0.01 * np.sin(0.3 * k * (1 + np.arange(n)) + np.arange(n))


@pytest.mark.parametrize("start, sign_eps", [("desired", 0.0), ("measured", 0.0),
                                             ("measured", 0.05)])
def test_generated_law_matches_the_hand_written_one(loaded, start, sign_eps):
    name, robot = loaded
    q_c = ROBOTS[name]
    n = robot.dof
    g = reference_gains(n, sign_eps)
    controller = robot.manifest["controller"]
    kernel_outputs = [p["name"] for f in robot.manifest["functions"]
                      if f["name"] == "cso_step_kernel" for p in f["outputs"]]
    gains = gain_vector(controller["gain_layout"], g)
    ref = HandWrittenLaw(robot, g)
    x_d_at = reference_in_motion(robot.fk(q_c) + 0.004 * np.cos(np.arange(n)))
    path = _joint_path(q_c)
    t0 = 0.25  # the run starts mid-motion, and s_d has decayed a little
    x_d0, xd_dot0, _ = x_d_at(t0)
    assert np.all(np.abs(xd_dot0) > 1e-3)  # the premise: the reference moves at t = 0

    state = np.asarray(robot.cso_law_init(path(0), x_d0, xd_dot0, gains,
                                          controller["observer_start"][start])).ravel()
    expected = ref.init(path(0), x_d0, xd_dot0, start)
    np.testing.assert_allclose(state, expected, rtol=1e-12, atol=1e-12)
    kernel_state = state[:3 * n].copy()
    blocks = {e["name"]: gains[e["offset"]:e["offset"] + e["size"]]
              for e in controller["gain_layout"]}
    kernel_gains = [blocks[e["name"]] for e in controller["gain_layout"]]
    s0 = state[3 * n:]

    ref_state = expected
    for k in range(STEPS):
        t = t0 + k * T
        q = path(k)
        x_d, xd_dot, xd_ddot = x_d_at(t)
        tau, nxt, x, z, xhat_dot, s, s1, _ = robot.cso_law_step(
            q, t, state, x_d, xd_dot, xd_ddot, gains, T)
        tau_ref, ref_state, diag = ref.step(q, t, ref_state, x_d, xd_dot, xd_ddot)
        scale = 1e-9 * max(1.0, np.abs(tau_ref).max())
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=scale, err_msg=f"tau, k={k}")
        np.testing.assert_allclose(nxt, ref_state, rtol=1e-9, atol=1e-12,
                                   err_msg=f"state, k={k}")
        for key, value in zip(("x", "z", "xhat_dot", "s", "s1"), (x, z, xhat_dot, s, s1)):
            np.testing.assert_allclose(value, diag[key], rtol=1e-9, atol=1e-11,
                                       err_msg=f"{key}, k={k}")
        # The firmware's form of the same step: sin q, cos q and exp(−k t) as inputs.
        out = dict(zip(kernel_outputs,
                       robot.cso_step_kernel(q, np.sin(q), np.cos(q), np.exp(-g["k"] * t),
                                             np.concatenate([kernel_state, s0]), x_d,
                                             xd_dot, xd_ddot, *kernel_gains, T)))
        np.testing.assert_allclose(out["tau"], tau_ref, rtol=1e-9, atol=scale)
        np.testing.assert_allclose(out["state_next"], ref_state[:3 * n], rtol=1e-9,
                                   atol=1e-12)
        state, kernel_state = nxt, out["state_next"]
    assert np.abs(ref_state[2 * n:3 * n]).max() > 0  # σ has moved: K_γ σ enters τ
