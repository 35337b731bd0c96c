"""The symbolic model of one robot: everything `derive` hands on to code generation."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from .description import RobotDescription
from .dynamics import Dynamics, derive_dynamics
from .kinematics import Kinematics, derive_kinematics
from .symbols import ModelSymbols, Parameter, make_symbols
from .task_space import TaskSpaceModel, derive_task_space


@dataclass(frozen=True)
class RobotModel:
    """Description, symbols and derived expressions of one robot (SymPy only)."""

    description: RobotDescription
    symbols: ModelSymbols
    kinematics: Kinematics
    dynamics: Dynamics
    task_space: TaskSpaceModel

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        """Every numeric constant: lengths, gravity, θ (substituted at emission)."""
        return self.symbols.kinematic + self.symbols.dynamic + self.symbols.theta

    @property
    def theta(self) -> tuple[Parameter, ...]:
        """The θ entries that the regressor has columns for (Property 3)."""
        return tuple(self.symbols.theta[k] for k in self.dynamics.theta_used)

    def numeric(self) -> dict[sp.Symbol, float]:
        return {p.symbol: p.value for p in self.parameters}


def derive_model(desc: RobotDescription,
                 progress: Callable[[str, float], None] | None = None) -> RobotModel:
    """Run the SymPy derivation of ``desc``; ``progress(stage, seconds)`` per stage."""
    def stage(name, fn, *args):
        start = time.perf_counter()
        out = fn(*args)
        if progress is not None:
            progress(name, time.perf_counter() - start)
        return out

    sym = stage("symbols", make_symbols, desc)
    kin = stage("kinematics: x(q), J, J_dot, J_inv, J_inv_dot", derive_kinematics, desc, sym)
    dyn = stage("dynamics: H, C (Christoffel), g, D, regressor", derive_dynamics, desc, sym)
    task = stage("task-space model: H_r, C_r, D_r, g_r", derive_task_space, kin, dyn)
    return RobotModel(desc, sym, kin, dyn, task)
