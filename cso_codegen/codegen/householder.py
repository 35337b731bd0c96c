"""J⁻¹ of a general chain from a Householder QR factorisation unrolled in the SX graph.

The law needs J⁻¹(q) s_o, eq. (18), and the conditioning n / (|J|_F |J⁻¹|_F)
(Assumption 1); the model functions need J⁻¹ and J̇⁻¹ = −J⁻¹ J̇ J⁻¹ (App. B). With
J = Q R (Q = H₁ ⋯ H_{n−1}, Householder reflectors Hₖ = 1 − βₖ vₖ vₖᵀ, R upper
triangular): J⁻¹ v = R⁻¹ (Qᵀ v), and |J⁻¹|_F = |R⁻¹|_F because Q is orthogonal, so
the triangular R⁻¹ (n divisions, about n³/6 multiply-adds) serves both the product and
the measure, and |J|_F = |R|_F, summed from R's 21 entries (n = 6) and the squared
column norms the reflectors compute anyway. QR needs no pivoting to be backward stable,
so the graph has no data-dependent row swaps; the reflector's sign is chosen against
cancellation (αₖ = −copysign(|x|, x₀), no branch and no select). The rows and columns
are taken in a static order read from J's structural zeros (:func:`pivot_order`), which
J⁻¹ = C R⁻¹ Qᵀ P and both norms do not see: on the six-axis A465, whose last column is
e₆ exactly (ψ̇ = q̇₆), the first step needs no reflector and the rest is a 5 × 5 QR.

Exactly singular J: some r_kk = 0, R⁻¹ holds ±inf or NaN; :func:`conditioning` maps
that to 0 (fmax(NaN, 0) = 0), which the C API reports as its singularity error.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class HouseholderQR:
    """P A C = Q R (P, C the static row and column orders of :func:`pivot_order`) with Q
    as reflectors (k, vₖ, βₖ), R⁻¹ precomputed and |R|_F² = |A|_F²."""

    reflectors: tuple[tuple[int, tuple[ca.SX, ...], ca.SX], ...]
    r: tuple[tuple[ca.SX, ...], ...]  # R, row-major; zeros below the diagonal
    r_inv: tuple[tuple[ca.SX, ...], ...]  # R⁻¹, row-major, upper triangular
    rows: tuple[int, ...]  # row i of P A is row rows[i] of A
    cols: tuple[int, ...]  # column j of A C is column cols[j] of A
    frobenius_squared: ca.SX  # |R|_F² = |A|_F² (P, Q, C orthogonal)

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
        """A⁻¹ b (a column vector) = C R⁻¹ Qᵀ P b, R⁻¹ y by back substitution with the
        diagonal's reciprocals: as many operations as R⁻¹ times y, fewer values alive
        at once (the a465's float step kernel: 1,136 -> 1,103 Thumb-2 instructions)."""
        n = self.n
        y = self.q_transpose_times([b[i] for i in self.rows])
        z = [ca.SX(0)] * n
        for i in reversed(range(n)):
            z[i] = (y[i] - _dot(self.r[i][i + 1:], z[i + 1:])) * self.r_inv[i][i]
        x = [ca.SX(0)] * n
        for i, j in enumerate(self.cols):
            x[j] = z[i]
        return ca.vertcat(*x)

    def inverse(self) -> ca.SX:
        """A⁻¹ = C R⁻¹ Qᵀ P, with R⁻¹ Qᵀ = (Q R⁻ᵀ)ᵀ: the reflectors applied, last first,
        to the triangular R⁻ᵀ (its zeros save work; 896 operations at n = 6 against
        1,027 for R⁻¹ (Qᵀ eⱼ) column by column)."""
        n = self.n
        M = [[self.r_inv[j][i] for j in range(n)] for i in range(n)]  # R⁻ᵀ, row-major
        for k, v, beta in reversed(self.reflectors):
            for j in range(n):
                s = beta * _dot(v, [M[i][j] for i in range(k, n)])
                for i in range(k, n):
                    M[i][j] = M[i][j] - s * v[i - k]
        # M = Q R⁻ᵀ = (R⁻¹ Qᵀ)ᵀ: entry (a, b) of A⁻¹ is M[rows⁻¹(b)][cols⁻¹(a)]
        out = [[ca.SX(0)] * n for _ in range(n)]
        for i, r in enumerate(self.rows):
            for j, c in enumerate(self.cols):
                out[c][r] = M[i][j]
        return ca.vertcat(*[ca.horzcat(*row) for row in out])

    def inverse_frobenius_squared(self) -> ca.SX:
        """|A⁻¹|_F² = |R⁻¹|_F²."""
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


def pivot_order(A: ca.SX) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Static row and column orders from A's structural zeros (no data-dependent pivoting).

    Step k takes the remaining column with the fewest structural nonzeros in the remaining
    rows (the first on a tie) and, as row k, its first such row. The reflector of that
    column touches only those rows, which take the union of their patterns (the fill-in
    followed here). A column with one nonzero needs no reflector at all. For a dense A
    both orders are the identity."""
    n = A.shape[0]
    nz = [[not _is_zero(A[i, j]) for j in range(n)] for i in range(n)]
    rows_left, cols_left = list(range(n)), list(range(n))
    rows, cols = [], []
    for _ in range(n):
        col = min(cols_left, key=lambda c: sum(nz[r][c] for r in rows_left))
        hit = [r for r in rows_left if nz[r][col]] or rows_left[:1]
        union = [any(nz[r][c] for r in hit) for c in range(n)]
        for r in hit:
            nz[r] = list(union)
        rows.append(hit[0])
        cols.append(col)
        rows_left.remove(hit[0])
        cols_left.remove(col)
    return tuple(rows), tuple(cols)


def householder_qr(A: ca.SX) -> HouseholderQR:
    """The factorisation of a square SX matrix (module doc), unrolled, in the static
    order of :func:`pivot_order`."""
    n = A.shape[0]
    rows, cols = pivot_order(A)
    R = [[A[i, j] for j in cols] for i in rows]
    reflectors, diagonal_squared = [], []
    for k in range(n):
        x = [R[i][k] for i in range(k, n)]
        tail = _dot(x[1:], x[1:])
        if _is_zero(tail):  # nothing below the diagonal: r_kk = x₀, no reflector
            diagonal_squared.append(x[0] * x[0])
            continue
        squared = x[0] * x[0] + tail
        norm = ca.sqrt(squared)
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
        diagonal_squared.append(squared)  # r_kk² = α² = |x|²
    upper = [R[i][j] for i in range(n) for j in range(i + 1, n)]
    frobenius_squared = _sum(diagonal_squared + [e * e for e in upper if not _is_zero(e)])
    d_inv = [1 / R[i][i] for i in range(n)]
    X = [[ca.SX(0)] * n for _ in range(n)]
    for j in range(n):
        X[j][j] = d_inv[j]
        for i in reversed(range(j)):
            X[i][j] = -d_inv[i] * _dot(R[i][i + 1:j + 1], [X[k][j] for k in range(i + 1, j + 1)])
    return HouseholderQR(tuple(reflectors), tuple(tuple(r) for r in R),
                         tuple(tuple(r) for r in X), rows, cols, frobenius_squared)


def _sum(terms: list[ca.SX]) -> ca.SX:
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def conditioning(J: ca.SX, qr: HouseholderQR) -> ca.SX:
    """n / (|J|_F |J⁻¹|_F) with |J|_F = |R|_F and |J⁻¹|_F = |R⁻¹|_F (``qr`` is J's);
    0 (not NaN) at an exact singularity."""
    value = J.shape[0] / ca.sqrt(qr.frobenius_squared * qr.inverse_frobenius_squared())
    return ca.fmax(value, 0.0)
