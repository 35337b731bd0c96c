"""The task-space model of Appendix B: (B.13)–(B.15) and g_r = J⁻ᵀ g.

Pre-multiplying model (1) by J⁻ᵀ and writing q̇ = J⁻¹ ẋ gives
H_r ẍ + C_r ẋ + D_r ẋ + g_r = J⁻ᵀ τ with the matrices below; H_r, C_r keep Property 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .dynamics import Dynamics
from .kinematics import Kinematics


@dataclass(frozen=True)
class TaskSpaceModel:
    inertia: sp.Matrix  # H_r = J⁻ᵀ H J⁻¹            (B.13)
    coriolis: sp.Matrix  # C_r = J⁻ᵀ (C J⁻¹ + H J̇⁻¹)  (B.14)
    friction: sp.Matrix  # D_r = J⁻ᵀ D J⁻¹            (B.15)
    gravity: sp.Matrix  # g_r = J⁻ᵀ g


def derive_task_space(kin: Kinematics, dyn: Dynamics) -> TaskSpaceModel:
    """(B.13)–(B.15), unsimplified products (CSE at emission shares the factors)."""
    jinv_t = kin.jacobian_inv.T
    return TaskSpaceModel(
        inertia=jinv_t * dyn.inertia * kin.jacobian_inv,
        coriolis=jinv_t * (dyn.coriolis * kin.jacobian_inv + dyn.inertia * kin.jacobian_inv_dot),
        friction=jinv_t * dyn.friction * kin.jacobian_inv,
        gravity=jinv_t * dyn.gravity,
    )
