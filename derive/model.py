"""The symbolic model of one robot: everything `derive` hands on to code generation."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from .description import RobotDescription
from .dynamics import Dynamics, SpatialDynamics, derive_dynamics, derive_spatial_dynamics
from .kinematics import (
    Kinematics,
    SpatialKinematics,
    derive_kinematics,
    derive_spatial_kinematics,
)
from .recursion import RecursiveDynamics, derive_recursive_dynamics
from .symbols import ModelSymbols, Parameter, make_symbols
from .task_space import TaskSpaceModel, derive_task_space

RECURSION_STAGE = "recursive dynamics: RNEA tau, CRBA H (straight-line program)"


@dataclass(frozen=True)
class RobotModel:
    """Description, symbols and derived expressions of one robot (SymPy only).

    Planar chains are derived completely here (J⁻¹ as adjugate over determinant, C from
    Christoffel symbols, all in a product-to-sum normal form). General chains
    (``symbolic_derivatives`` false) get x(q), J_A, and the closed-form H, g and D (for
    MODEL.md and as the referee of the recursion) from SymPy; their emitted dynamics come
    from ``recursion`` (RNEA and CRBA as straight-line programs, :mod:`derive.recursion`),
    and J̇, J⁻¹, C, the regressor and the task-space model are computed on the CasADi
    side (AD and a Householder QR), which is what keeps six axes small and fast.
    ``recursion`` is derived for every chain, so that the two formulations can be tested
    against each other on planar arms as well.
    """

    description: RobotDescription
    symbols: ModelSymbols
    kinematics: Kinematics | SpatialKinematics
    dynamics: Dynamics | SpatialDynamics
    task_space: TaskSpaceModel | None
    recursion: RecursiveDynamics

    @property
    def symbolic_derivatives(self) -> bool:
        return self.description.chain == "planar"

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every numeric constant: lengths, gravity, θ (substituted at emission)."""
        return self.symbols.kinematic + self.symbols.dynamic + self.symbols.theta

    @property
    def theta(self) -> tuple[Parameter, ...]:
        """The θ entries that the regressor has columns for (Property 3)."""
        return tuple(self.symbols.theta[k] for k in self.dynamics.theta_used)

    def numeric(self) -> dict[sp.Symbol, float]:
        """The description's number for every parameter symbol (for substitution and checks)."""
        return {p.symbol: p.value for p in self.parameters}


def derive_model(desc: RobotDescription,
                 progress: Callable[[str, float], None] | None = None,
                 started: Callable[[str], None] | None = None) -> RobotModel:
    """Run the SymPy derivation of ``desc``; ``started(stage)`` as each stage begins and
    ``progress(stage, seconds)`` as it ends."""
    def stage(name, fn, *args):
        if started is not None:
            started(name)
        start = time.perf_counter()
        out = fn(*args)
        if progress is not None:
            progress(name, time.perf_counter() - start)
        return out

    sym = stage("symbols", make_symbols, desc)
    if desc.chain == "planar":
        kin = stage("kinematics: x(q), J, J_dot, J_inv, J_inv_dot", derive_kinematics, desc,
                    sym)
        dyn = stage("dynamics: H, C (Christoffel), g, D, regressor", derive_dynamics, desc,
                    sym)
        task = stage("task-space model: H_r, C_r, D_r, g_r", derive_task_space, kin, dyn)
        rec = stage(RECURSION_STAGE, derive_recursive_dynamics, desc, sym)
        return RobotModel(desc, sym, kin, dyn, task, rec)
    kin = stage("kinematics: frames, x(q) = [p; phi], analytical J", derive_spatial_kinematics,
                desc, sym)
    dyn = stage("dynamics: H (Jacobian products), g, D", derive_spatial_dynamics, desc, sym,
                kin.frames)
    rec = stage(RECURSION_STAGE, derive_recursive_dynamics, desc, sym)
    return RobotModel(desc, sym, kin, dyn, None, rec)
