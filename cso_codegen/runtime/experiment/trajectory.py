"""Desired trajectory x_d(t) of the paper's experiment (Section 4).

A fifth-order polynomial per task coordinate from ``start`` to ``goal`` in ``t_final``
seconds, with zero velocity and acceleration at both ends, held at ``goal`` after
``t_final`` (Fig. 3 of the paper plots 0–16 s for t_f = 15 s). With τ = t / t_f:

    x_d  = x_0 + Δ (10 τ³ − 15 τ⁴ + 6 τ⁵),
    ẋ_d  = Δ / t_f   (30 τ² − 60 τ³ + 30 τ⁴),
    ẍ_d  = Δ / t_f²  (60 τ − 180 τ² + 120 τ³),       Δ = goal − start,

exact (no differencing), for a scalar time or an array of times. `quintic` is the one
written form of these polynomials: `QuinticTrajectory.sample` evaluates it on numpy
arrays, the compiled closed loop (closed_loop.py) on CasADi symbols, with the same
operations in the same order; the firmware's C copy is tested against it bit for bit
(tests/test_quintic.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def quintic(tau, start, delta, t_final, t_final_sq):
    """(x_d, ẋ_d, ẍ_d) at τ = t / t_f already clipped to [0, 1] (Horner form).

    Works on anything with +, * and / (floats, numpy arrays, CasADi SX); ``t_final_sq``
    is t_f² (passed in, so that every caller squares t_f the same way).
    """
    tau2 = tau * tau
    shape = tau2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    shape_dot = tau2 * (30.0 + tau * (-60.0 + 30.0 * tau))
    shape_ddot = tau * (60.0 + tau * (-180.0 + 120.0 * tau))
    return (start + delta * shape, delta * shape_dot / t_final,
            delta * shape_ddot / t_final_sq)


@dataclass(frozen=True)
class QuinticTrajectory:
    """Rest-to-rest quintic from ``start`` to ``goal`` (SI task units) in ``t_final`` s."""

    start: tuple[float, ...]
    goal: tuple[float, ...]
    t_final: float

    def __post_init__(self) -> None:
        start = tuple(float(v) for v in np.atleast_1d(np.asarray(self.start, dtype=float)))
        goal = tuple(float(v) for v in np.atleast_1d(np.asarray(self.goal, dtype=float)))
        if len(start) != len(goal):
            raise ValueError(f"trajectory: start has {len(start)} coordinates, goal has "
                             f"{len(goal)}; they must have the same length")
        if not all(np.isfinite(start + goal)):
            raise ValueError("trajectory: start and goal must be finite")
        if not (np.isfinite(self.t_final) and self.t_final > 0):
            raise ValueError(f"trajectory: t_final must be a positive number of seconds, "
                             f"got {self.t_final!r}")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)
        object.__setattr__(self, "t_final", float(self.t_final))

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, ẋ_d, ẍ_d) at time(s) ``t``: shape (n,) for a scalar t, (N, n) for N times.

        Before t = 0 the trajectory rests at ``start``, after ``t_final`` at ``goal``.
        """
        t_arr = np.asarray(t, dtype=float)
        scalar = t_arr.ndim == 0
        # Clipping τ to [0, 1] holds the ends: both derivative polynomials vanish there.
        tau = np.clip(np.atleast_1d(t_arr) / self.t_final, 0.0, 1.0)[:, None]
        x0 = np.asarray(self.start)
        x_d, xd_dot, xd_ddot = quintic(tau, x0, np.asarray(self.goal) - x0, self.t_final,
                                       self.t_final**2)
        if scalar:
            return x_d[0], xd_dot[0], xd_ddot[0]
        return x_d, xd_dot, xd_ddot
