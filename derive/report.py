"""The derived equations in LaTeX, for a human to check against the paper (MODEL.md)."""

from __future__ import annotations

import sympy as sp

from .model import RobotModel


def model_report(model: RobotModel) -> dict:
    """LaTeX strings and parameter tables of ``model`` (rendered by the MODEL template)."""
    kin, dyn = model.kinematics, model.dynamics
    sym = model.symbols
    names = {p.symbol: p.latex for p in sym.kinematic + sym.dynamic + sym.theta}
    for i, (q, qd) in enumerate(zip(sym.q, sym.qd), start=1):
        names[q] = f"q_{{{i}}}"
        names[qd] = f"\\dot q_{{{i}}}"

    def _tex(expr) -> str:
        return sp.latex(expr, mat_delim="[", mat_str="matrix", symbol_names=names)

    def _columns(mat: sp.Matrix, name: str) -> list[dict]:
        """One equation per column: keeps wide matrices (C, J⁻¹) readable."""
        return [{"lhs": f"{name}_{{:,{j + 1}}}", "rhs": _tex(mat[:, j])}
                for j in range(mat.shape[1])]

    theta = [p.symbol for p in model.theta]
    return {
        "q": _tex(sym.q),
        "x": _tex(kin.x),
        "jacobian": _tex(kin.jacobian),
        "jacobian_det": _tex(kin.jacobian_det),
        "jacobian_inv": _columns(kin.jacobian_inv, "J^{-1}"),
        "inertia": [
            {"lhs": f"h_{{{i + 1}{j + 1}}}", "rhs": _tex(dyn.inertia[i, j])}
            for i in range(dyn.inertia.shape[0]) for j in range(i, dyn.inertia.shape[1])
        ],
        "coriolis": [
            {"lhs": f"c_{{{i + 1}{j + 1}}}", "rhs": _tex(dyn.coriolis[i, j])}
            for i in range(dyn.coriolis.shape[0]) for j in range(dyn.coriolis.shape[1])
        ],
        "gravity": [{"lhs": f"g_{{{i + 1}}}", "rhs": _tex(e)} for i, e in enumerate(dyn.gravity)],
        "friction": _tex(dyn.friction),
        "theta": _tex(sp.Matrix(theta)),
        "theta_table": [
            {"symbol": _tex(p.symbol), "value": f"{p.value:.6g}", "meaning": p.meaning}
            for p in model.theta
        ],
        "theta_unused": [
            {"symbol": _tex(p.symbol), "meaning": p.meaning}
            for k, p in enumerate(sym.theta) if k not in dyn.theta_used
        ],
        "constants": [
            {"symbol": _tex(p.symbol), "value": f"{p.value:.6g}", "meaning": p.meaning}
            for p in sym.kinematic + sym.dynamic
        ],
    }
