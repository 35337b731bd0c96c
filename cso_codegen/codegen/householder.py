"""J⁻¹ of a general chain from a Householder QR factorisation unrolled in the SX graph.

The law needs J⁻¹(q) s_o, eq. (18), and the conditioning n / (|J|_F |J⁻¹|_F)
(Assumption 1); the model functions need J⁻¹ and J̇⁻¹ = −J⁻¹ J̇ J⁻¹ (App. B). With
J = Q R (Q = H₁ ⋯ H_{n−1}, Householder reflectors Hₖ = 1 − βₖ vₖ vₖᵀ, R upper
triangular): J⁻¹ v = R⁻¹ (Qᵀ v), and |J⁻¹|_F = |R⁻¹|_F because Q is orthogonal, so
the triangular R⁻¹ (n divisions, about n³/6 multiply-adds) serves both the product and
the measure. QR needs no pivoting to be backward stable, so the graph has no
data-dependent row swaps; the reflector's sign is chosen against cancellation
(αₖ = −copysign(|x|, x₀), no branch and no select).

Exactly singular J: some r_kk = 0, R⁻¹ holds ±inf or NaN; :func:`conditioning` maps
that to 0 (fmax(NaN, 0) = 0), which the C API reports as its singularity error.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class HouseholderQR:
    """J = Q R with Q as reflectors (k, vₖ, βₖ) and the inverse of R precomputed."""

    reflectors: tuple[tuple[int, tuple[ca.SX, ...], ca.SX], ...]
    r: tuple[tuple[ca.SX, ...], ...]  # R, row-major; zeros below the diagonal
    r_inv: tuple[tuple[ca.SX, ...], ...]  # R⁻¹, row-major, upper triangular

    @property
    def n(self) -> int:
        return len(self.r)

    def q_transpose_times(self, b: list[ca.SX]) -> list[ca.SX]:
        """Qᵀ b = H_{n−1} ⋯ H₁ b."""
        b = list(b)
        for k, v, beta in self.reflectors:
            s = beta * _dot(v, b[k:])
            b[k:] = [bi - s * vi for bi, vi in zip(b[k:], v)]
        return b

    def solve(self, b: ca.SX) -> ca.SX:
        """J⁻¹ b (a column vector) = R⁻¹ (Qᵀ b)."""
        y = self.q_transpose_times([b[i] for i in range(self.n)])
        n = self.n
        return ca.vertcat(*[_dot(self.r_inv[i][i:], y[i:]) for i in range(n)])

    def inverse(self) -> ca.SX:
        """J⁻¹ = R⁻¹ Qᵀ = (Q R⁻ᵀ)ᵀ as a dense SX matrix: the reflectors applied, last
        first, to the triangular R⁻ᵀ (its zeros save work; 896 operations at n = 6
        against 1,027 for R⁻¹ (Qᵀ eⱼ) column by column)."""
        n = self.n
        M = [[self.r_inv[j][i] for j in range(n)] for i in range(n)]  # R⁻ᵀ, row-major
        for k, v, beta in reversed(self.reflectors):
            for j in range(n):
                s = beta * _dot(v, [M[i][j] for i in range(k, n)])
                for i in range(k, n):
                    M[i][j] = M[i][j] - s * v[i - k]
        return ca.vertcat(*[ca.horzcat(*row) for row in M]).T

    def inverse_frobenius_squared(self) -> ca.SX:
        """|J⁻¹|_F² = |R⁻¹|_F²."""
        return _dot([e for row in self.r_inv for e in row],
                    [e for row in self.r_inv for e in row])


def _dot(a, b) -> ca.SX:
    terms = [x * y for x, y in zip(a, b)
             if not (_is_zero(x) or _is_zero(y))]
    if not terms:
        return ca.SX(0)
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _is_zero(x) -> bool:
    return isinstance(x, ca.SX) and x.is_zero() or (not isinstance(x, ca.SX) and x == 0)


def householder_qr(A: ca.SX) -> HouseholderQR:
    """The factorisation of a square SX matrix (module doc), unrolled."""
    n = A.shape[0]
    R = [[A[i, j] for j in range(n)] for i in range(n)]
    reflectors = []
    for k in range(n - 1):
        x = [R[i][k] for i in range(k, n)]
        tail = _dot(x[1:], x[1:])
        norm = ca.sqrt(x[0] * x[0] + tail)
        alpha = -ca.copysign(norm, x[0])
        v = [x[0] - alpha] + x[1:]
        vtv = v[0] * v[0] + tail
        beta = 2 / (vtv + (vtv == 0))  # x = 0: v = 0, any finite β leaves R as it is
        for j in range(k + 1, n):
            s = beta * _dot(v, [R[i][j] for i in range(k, n)])
            for i in range(k, n):
                R[i][j] = R[i][j] - s * v[i - k]
        R[k][k] = alpha
        for i in range(k + 1, n):
            R[i][k] = ca.SX(0)
        reflectors.append((k, tuple(v), beta))
    d_inv = [1 / R[i][i] for i in range(n)]
    X = [[ca.SX(0)] * n for _ in range(n)]
    for j in range(n):
        X[j][j] = d_inv[j]
        for i in reversed(range(j)):
            X[i][j] = -d_inv[i] * _dot(R[i][i + 1:j + 1], [X[k][j] for k in range(i + 1, j + 1)])
    return HouseholderQR(tuple(reflectors), tuple(tuple(r) for r in R),
                         tuple(tuple(r) for r in X))


def conditioning(J: ca.SX, qr: HouseholderQR) -> ca.SX:
    """n / (|J|_F |J⁻¹|_F) with |J⁻¹|_F = |R⁻¹|_F; 0 (not NaN) at an exact singularity."""
    value = J.shape[0] / ca.sqrt(ca.sumsqr(J) * qr.inverse_frobenius_squared())
    return ca.fmax(value, 0.0)
