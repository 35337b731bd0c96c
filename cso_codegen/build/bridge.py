"""SymPy → CasADi SX, one cached walk over the expression graph.

SymPy shares equal subexpressions in memory; a walk without a cache pays for the tree
written out in full (DESIGN.md: 1.36 M SX nodes at six axes against ~9,000 with one).
:class:`SxConverter` memoizes every visited node, so each distinct subexpression
becomes one SX node, and maps parameter symbols to numeric constants (substitution at
emission) or to SX symbols.
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import sympy as sp


class ConversionError(ValueError):
    """A SymPy expression uses something the bridge cannot express in CasADi."""


_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.tanh: ca.tanh,
}


class SxConverter:
    """Convert SymPy expressions to SX with a cache shared across all calls."""

    def __init__(self, bindings: Mapping[sp.Symbol, object]):
        self._cache: dict[sp.Basic, ca.SX] = {}
        for symbol, value in bindings.items():
            self._cache[symbol] = value if isinstance(value, ca.SX) else ca.SX(float(value))

    def matrix(self, mat: sp.MatrixBase) -> ca.SX:
        """A dense SX matrix of the same shape (structural zeros kept as entries)."""
        rows, cols = mat.shape
        out = ca.SX.zeros(rows, cols)
        for r in range(rows):
            for c in range(cols):
                out[r, c] = self.scalar(mat[r, c])
        return out

    def scalar(self, expr: sp.Basic) -> ca.SX:
        # Iterative post-order walk: deep sums never hit Python's recursion limit.
        cache = self._cache
        stack = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if node in cache:
                continue
            if not ready and node.args and not node.is_Number:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if a not in cache)
                continue
            cache[node] = self._node(node)
        return cache[expr]

    def _node(self, node: sp.Basic) -> ca.SX:
        cache = self._cache
        if node.is_Rational or node.is_Float:
            return ca.SX(float(node))
        if node is sp.pi:
            return ca.SX(float(sp.pi.evalf(30)))
        if node.is_Symbol:
            raise ConversionError(f"symbol {node} is neither an input nor a parameter")
        args = [cache[a] for a in node.args]
        if node.is_Add:
            out = args[0]
            for a in args[1:]:
                out = out + a
            return out
        if node.is_Mul:
            out = args[0]
            for a in args[1:]:
                out = out * a
            return out
        if node.is_Pow:
            base, exponent = node.args
            if exponent.is_Integer:
                k = int(exponent)
                if k == -1:
                    return 1 / args[0]
                if k == 2:
                    return args[0] * args[0]
                return ca.constpow(args[0], float(k))
            if exponent == sp.Rational(1, 2):
                return ca.sqrt(args[0])
            return ca.power(args[0], args[1])
        if node.func is sp.atan2:
            return ca.atan2(args[0], args[1])
        fn = _UNARY.get(node.func)
        if fn is not None:
            return fn(args[0])
        raise ConversionError(f"no CasADi counterpart for {node.func.__name__} in {node}")
