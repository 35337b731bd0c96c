"""SymPy → CasADi SX, one cached walk over the expression graph.

SymPy shares equal subexpressions in memory; a walk without a cache pays for the tree
written out in full (docs/DESIGN.md: 1.36 M SX nodes at six axes against ~9,000 with one).
:class:`SxConverter` memoizes every visited node, so each distinct subexpression
becomes one SX node, and maps parameter symbols to numeric constants (substitution at
emission) or to SX symbols.

Trigonometry of the joint angles (``trig_basis``): sin and cos of an argument
Σ kᵢ qᵢ + c (integer kᵢ, numeric c) are written from sin qᵢ and cos qᵢ by the addition
theorems, so a function evaluates one sin and one cos per joint and no more (a compiler
merges the pair into one ``sincos``). The planar arm's x, J⁻¹, H, C and g use the nine
arguments q₁, q₁+q₂, q₁+q₂+q₃, q₂, q₃, q₂+q₃ …; evaluating each is about three times the
libm work. The identities are exact; the rounding differs from a direct evaluation by a
few ulp.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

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
    """Convert SymPy expressions to SX with a cache shared across all calls.

    ``trig_basis``: the joint coordinates whose sin and cos every trigonometric function
    of a linear integer combination of them is built from (module docstring); they must
    be bound to SX in ``bindings``. ``trig_values``: optional (sin, cos) SX vectors that
    stand for sin qᵢ and cos qᵢ (inputs of a function that takes them precomputed);
    by default they are ``sin(qᵢ)`` and ``cos(qᵢ)`` of the bound SX.
    """

    def __init__(self, bindings: Mapping[sp.Symbol, object],
                 trig_basis: Sequence[sp.Symbol] = (),
                 trig_values: tuple[ca.SX, ca.SX] | None = None):
        self._cache: dict[sp.Basic, ca.SX] = {}
        for symbol, value in bindings.items():
            self._cache[symbol] = value if isinstance(value, ca.SX) else ca.SX(float(value))
        self._basis = tuple(trig_basis)
        self._basis_index = {q: i for i, q in enumerate(self._basis)}
        self._sincos: dict[tuple[int, ...], tuple[ca.SX, ca.SX]] = {}
        if trig_values is not None:
            for i in range(len(self._basis)):
                unit = tuple(int(j == i) for j in range(len(self._basis)))
                self._sincos[unit] = (trig_values[0][i], trig_values[1][i])

    def bind(self, assignments) -> None:
        """Bind each symbol of a straight-line program ``(symbol, expr), …`` (in order) to
        the SX of its expression: the program's intermediate symbols become SX nodes."""
        for symbol, expr in assignments:
            self._cache[symbol] = self.scalar(expr)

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
                return _integer_power(args[0], int(exponent))
            if exponent.is_Rational and exponent.q == 2:
                return _half_power(args[0], int(exponent.p))
            return ca.power(args[0], args[1])
        if node.func is sp.atan2:
            return ca.atan2(args[0], args[1])
        if node.func in (sp.sin, sp.cos) and self._basis:
            expanded = self._trig(node.args[0])
            if expanded is not None:
                return expanded[0] if node.func is sp.sin else expanded[1]
        fn = _UNARY.get(node.func)
        if fn is not None:
            return fn(args[0])
        raise ConversionError(f"no CasADi counterpart for {node.func.__name__} in {node}")

    def _trig(self, arg: sp.Basic) -> tuple[ca.SX, ca.SX] | None:
        """(sin, cos) of arg = Σ kᵢ qᵢ + c from the basis, or None if arg is not such."""
        constant, dependent = arg.as_independent(*self._basis, as_Add=True)
        if constant.free_symbols or dependent == 0:
            return None
        index = self._basis_index
        coefficients = [0] * len(self._basis)
        for term, k in dependent.as_coefficients_dict().items():
            if term not in index or not k.is_Integer:
                return None
            coefficients[index[term]] += int(k)
        sin_a, cos_a = self._sincos_of(tuple(coefficients))
        if constant == 0:
            return sin_a, cos_a
        sin_c, cos_c = (float(sp.sin(constant).evalf(30)), float(sp.cos(constant).evalf(30)))
        # sin(a + c) = sin a cos c + cos a sin c; cos(a + c) = cos a cos c − sin a sin c
        return (_weighted(sin_a, cos_c, cos_a, sin_c), _weighted(cos_a, cos_c, sin_a, -sin_c))

    def _sincos_of(self, k: tuple[int, ...]) -> tuple[ca.SX, ca.SX]:
        """(sin, cos) of Σ kᵢ qᵢ: the first term split off, the rest cached and reused."""
        if k in self._sincos:
            return self._sincos[k]
        first = next(i for i, ki in enumerate(k) if ki != 0)
        head = tuple(ki if i == first else 0 for i, ki in enumerate(k))
        rest = tuple(0 if i == first else ki for i, ki in enumerate(k))
        if any(rest):
            out = _angle_sum(self._sincos_of(head), self._sincos_of(rest))
        elif abs(k[first]) == 1:
            q = self._cache[self._basis[first]]
            out = (ca.sin(q), ca.cos(q))
            if k[first] < 0:
                out = (-out[0], out[1])
        else:  # k q = (k − 1) q + q, k ≥ 2 or ≤ −2
            step = -1 if k[first] < 0 else 1
            out = _angle_sum(
                self._sincos_of(tuple(ki - step if i == first else ki for i, ki in enumerate(k))),
                self._sincos_of(tuple(step if i == first else 0 for i in range(len(k)))))
        self._sincos[k] = out
        return out


def _integer_power(x: ca.SX, k: int) -> ca.SX:
    """x^k: x for k = 1, a division for k = −1, a product for k = 2, else constpow."""
    if k == 1:
        return x
    if k == -1:
        return 1 / x
    if k == 2:
        return x * x
    return ca.constpow(x, float(k))


def _half_power(x: ca.SX, p: int) -> ca.SX:
    """x^(p/2), p odd, from sqrt x: 1/x^(−p/2) for p < 0, x^((p−1)/2)·sqrt x else. No
    pow() call (≈ 240 Thumb-2 instructions in newlib's powf) and the sqrt x is shared by
    CSE with any sqrt of the same x (the Jacobian of an atan2 of a square root)."""
    if p < 0:
        return 1 / _half_power(x, -p)
    root = ca.sqrt(x)
    return root if p == 1 else _integer_power(x, (p - 1) // 2) * root


def _angle_sum(a: tuple[ca.SX, ca.SX], b: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """(sin, cos) of α + β from (sin α, cos α) and (sin β, cos β)."""
    return a[0] * b[1] + a[1] * b[0], a[1] * b[1] - a[0] * b[0]


def _weighted(x: ca.SX, wx: float, y: ca.SX, wy: float) -> ca.SX:
    """wx·x + wy·y with exact zero weights dropped (c a multiple of π/2)."""
    terms = [w * v if abs(w) != 1.0 else (v if w > 0 else -v)
             for v, w in ((x, wx), (y, wy)) if w != 0.0]
    return terms[0] if len(terms) == 1 else terms[0] + terms[1]
