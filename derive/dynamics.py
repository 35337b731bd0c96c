"""Lagrangian dynamics (1): H(q), C(q, q̇) from Christoffel symbols, g(q), D, Y·θ.

Written in the barycentric parameters of each link (mass m, first moment h = m c and
inertia I_o about the link-frame origin), in which the kinetic energy

    T = ½ m vᵀv + vᵀ(ω × R h) + ½ ωᵀ R I_o Rᵀ ω     (v: frame-origin velocity)

and the potential energy U = −gᵀ(m p + R h) are linear: so are H, C, g, D, and the
regressor of Property 3 is exactly Y = ∂(H q̈ + C q̇ + D q̇ + g)/∂θ.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.simplify.fu import TR8

from .description import RobotDescription
from .kinematics import _diff, link_frames
from .symbols import ModelSymbols


def _skew(v: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


@dataclass(frozen=True)
class Dynamics:
    inertia: sp.Matrix  # H(q), links + reflected rotor inertia
    coriolis: sp.Matrix  # C(q, q̇), Christoffel symbols of the first kind
    gravity: sp.Matrix  # g(q) = ∂U/∂q
    friction: sp.Matrix  # D, constant diagonal
    inverse_dynamics: sp.Matrix  # H q̈ + C q̇ + D q̇ + g
    regressor: sp.Matrix  # Y(q, q̇, q̈), columns for θ_used
    theta_used: tuple  # indices into ModelSymbols.theta of the columns of Y


def inertia_matrix(desc: RobotDescription, sym: ModelSymbols) -> sp.Matrix:
    """H(q) = Σ_links [m JvᵀJv + JvᵀS(Rh)ᵀJω + JωᵀS(Rh)Jv + Jωᵀ R I_o Rᵀ Jω] + diag(I_r)."""
    frames, _ = link_frames(desc, sym)
    return _inertia_from_jacobians(
        [(frame.origin.jacobian(sym.q), frame.angular_jacobian, frame.rotation)
         for frame in frames], sym)


def _inertia_from_jacobians(links, sym: ModelSymbols) -> sp.Matrix:
    """Σ over (Jv, Jω, R) per link of the barycentric kinetic-energy form, + diag(I_r)."""
    n = len(links)
    H = sp.zeros(n, n)
    for (jv, jw, rotation), link in zip(links, sym.links):
        rh = rotation * sp.Matrix(link.first_moment)
        cross = jv.T * _skew(rh).T * jw
        jw_local = rotation.T * jw
        H += link.mass * (jv.T * jv) + cross + cross.T + jw_local.T * link.inertia * jw_local
    for i, link in enumerate(sym.links):
        H[i, i] += link.rotor_inertia
    return H


def coriolis_matrix(H: sp.Matrix, q: sp.Matrix, qd: sp.Matrix) -> sp.Matrix:
    """c_kj = Σᵢ ½ (∂h_kj/∂q_i + ∂h_ki/∂q_j − ∂h_ij/∂q_k) q̇_i (Property 2 holds)."""
    n = H.shape[0]
    dH = [_diff(H, qi) for qi in q]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(
                (sp.Rational(1, 2) * (dH[i][k, j] + dH[j][k, i] - dH[k][i, j]) * qd[i]
                 for i in range(n)),
                sp.S.Zero,
            )
    return C


def gravity_vector(desc: RobotDescription, sym: ModelSymbols) -> sp.Matrix:
    """g(q) = ∂U/∂q with U = −Σ g_vecᵀ (m p + R h)."""
    frames, _ = link_frames(desc, sym)
    g_vec = sym.gravity * sp.Matrix(desc.gravity_direction)
    potential = sp.S.Zero
    for frame, link in zip(frames, sym.links):
        moment = link.mass * frame.origin + frame.rotation * sp.Matrix(link.first_moment)
        potential -= (g_vec.T * moment)[0, 0]
    return sp.Matrix([potential]).jacobian(sym.q).T


def product_to_sum(expr: sp.Matrix) -> sp.Matrix:
    """Exact, cheap normal form for sums of sin/cos products of joint-angle sums.

    Expanding, rewriting products as sums (Fu's TR8) and expanding again turns
    l1 m2 (cos q1 cos(q1+q2) + sin q1 sin(q1+q2)) into l1 m2 cos q2 in milliseconds,
    where `trigsimp` needs seconds (docs/DESIGN.md, pitfalls). Equal entries (H is
    symmetric) are rewritten once.
    """
    done: dict[sp.Expr, sp.Expr] = {}

    def one(e: sp.Expr) -> sp.Expr:
        if e not in done:
            done[e] = sp.expand(TR8(sp.expand(e)))
        return done[e]

    return expr.applyfunc(one)


def derive_dynamics(desc: RobotDescription, sym: ModelSymbols) -> Dynamics:
    """Model (1) and its regressor form (Property 3)."""
    H = product_to_sum(inertia_matrix(desc, sym))
    C = product_to_sum(coriolis_matrix(H, sym.q, sym.qd))
    g = product_to_sum(gravity_vector(desc, sym))
    D = sp.diag(*[link.viscous_friction for link in sym.links])
    tau = H * sym.qdd + C * sym.qd + D * sym.qd + g
    theta = [p.symbol for p in sym.theta]
    Y_full = tau.jacobian(theta)
    used = tuple(k for k in range(len(theta)) if any(e != 0 for e in Y_full[:, k]))
    Y = Y_full[:, list(used)]
    return Dynamics(H, C, g, D, tau, Y, used)


# --- general serial chains -------------------------------------------------------------


@dataclass(frozen=True)
class SpatialDynamics:
    """The closed-form H(q), g(q) and D of a general chain: MODEL.md, θ, and the referee.

    At six axes the Christoffel symbols written out by SymPy cost seconds and a tree of
    millions of nodes (docs/DESIGN.md), and even H alone compiles to thousands of operations
    per entry; so the emitted dynamics come from the recursion (:mod:`derive.recursion`),
    and these closed forms are what MODEL.md prints, what fixes the θ entries that have
    a column in Y (``theta_used``), and what the tests check the recursion against
    (C = ½ (Ḣ + ∂(H q̇)/∂q − ∂(H q̇)/∂qᵀ) by AD of this H: the Christoffel C).
    """

    inertia: sp.Matrix
    gravity: sp.Matrix
    friction: sp.Matrix
    theta_used: tuple  # indices into ModelSymbols.theta that enter H, g or D
    coriolis = None
    inverse_dynamics = None
    regressor = None


def spatial_inertia_matrix(frames, sym: ModelSymbols) -> sp.Matrix:
    """H(q) = Σ_links [m JvᵀJv + JvᵀS(Rh)ᵀJω + JωᵀS(Rh)Jv + Jωᵀ R I_o Rᵀ Jω] + diag(I_r),
    with the geometric Jacobians of the link-frame origins (no symbolic differentiation)."""
    return _inertia_from_jacobians(
        [(f.linear_jacobian, f.angular_jacobian, f.rotation) for f in frames], sym)


def spatial_gravity_vector(desc: RobotDescription, frames, sym: ModelSymbols) -> sp.Matrix:
    """g_j = ∂U/∂q_j, U = −g_vecᵀ Σᵢ (mᵢ pᵢ + Rᵢ hᵢ): the virtual work of gravity on joint
    j, −g_vecᵀ Σ_{i≥j} zⱼ × (mᵢ (pᵢ − oⱼ) + Rᵢ hᵢ) (revolute) or −g_vecᵀ zⱼ Σ mᵢ (prismatic)."""
    g_vec = sym.gravity * sp.Matrix(desc.gravity_direction)
    n = len(frames)
    out = sp.zeros(n, 1)
    for j, fj in enumerate(frames):
        if fj.revolute:
            total = sp.zeros(3, 1)
            for frame, link in zip(frames[j:], sym.links[j:]):
                rh = frame.rotation * sp.Matrix(link.first_moment)
                total += link.mass * (frame.origin - fj.origin) + rh
            force = fj.axis.cross(total)
        else:
            force = fj.axis * sum((link.mass for link in sym.links[j:]), sp.S.Zero)
        out[j] = -(g_vec.T * force)[0, 0]
    return out


def dag_free_symbols(exprs) -> set:
    """Free symbols of expressions, visiting each shared subexpression once."""
    seen, found = set(), set()
    stack = list(exprs)
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        if node.is_Symbol:
            found.add(node)
        stack.extend(node.args)
    return found


def derive_spatial_dynamics(desc: RobotDescription, sym: ModelSymbols,
                            frames) -> SpatialDynamics:
    H = spatial_inertia_matrix(frames, sym)
    g = spatial_gravity_vector(desc, frames, sym)
    D = sp.diag(*[link.viscous_friction for link in sym.links])
    present = dag_free_symbols(list(H) + list(g) + list(D))
    used = tuple(k for k, p in enumerate(sym.theta) if p.symbol in present)
    return SpatialDynamics(H, g, D, used)
