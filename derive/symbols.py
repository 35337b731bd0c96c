"""The symbols of a derivation: joint variables, kinematic constants, parameters θ.

Physical parameters stay symbolic through the derivation so that MODEL.md shows
parametric formulas; their numbers are attached here and substituted only at emission.
The dynamic parameters are the *barycentric* ones of each link (mass, first moment
m·c, inertia about the link-frame origin, reflected rotor inertia, viscous friction):
the dynamics are linear in them, which is what makes Property 3 (Y·θ) exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .description import RobotDescription

_AXES = "xyz"
_INERTIA_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class Parameter:
    """One numeric constant of the model, with its symbol and meaning."""

    symbol: sp.Symbol
    value: float
    meaning: str
    latex: str


@dataclass(frozen=True)
class LinkParameters:
    """θ-entries of one link (barycentric form); None where the value is exactly zero."""

    mass: sp.Symbol
    first_moment: tuple  # 3 entries: Symbol or 0, = m * c in the link frame
    inertia: sp.Matrix  # 3x3 about the link-frame origin, entries Symbol or 0
    rotor_inertia: sp.Expr
    viscous_friction: sp.Expr


@dataclass(frozen=True)
class ModelSymbols:
    q: sp.Matrix
    qd: sp.Matrix
    qdd: sp.Matrix
    lengths: tuple
    gravity: sp.Symbol
    links: tuple  # of LinkParameters
    kinematic: tuple  # Parameters: lengths
    dynamic: tuple  # Parameters: gravity (not part of θ)
    theta: tuple  # Parameters: θ in a fixed order
    origins: tuple = ()  # general chains: origin of joint frame i in its parent (3x1)
    tool_origin: sp.Matrix | None = None  # general chains: tool origin in the last frame


def inertia_about_origin(joint) -> list[list[float]]:
    """Parallel-axis theorem: I_o = I_c + m (|c|² 1 − c cᵀ)."""
    c = joint.com
    cc = sum(v * v for v in c)
    return [[joint.inertia[r][k] + joint.mass * ((cc if r == k else 0.0) - c[r] * c[k])
             for k in range(3)] for r in range(3)]


def make_symbols(desc: RobotDescription) -> ModelSymbols:
    """Create the symbols of ``desc``; a θ entry exists only where its value is nonzero."""
    n = desc.dof
    q = sp.Matrix(sp.symbols(f"q1:{n + 1}", real=True))
    qd = sp.Matrix(sp.symbols(f"qd1:{n + 1}", real=True))
    qdd = sp.Matrix(sp.symbols(f"qdd1:{n + 1}", real=True))
    g = sp.Symbol("g", nonnegative=True)
    origins, tool_origin = (), None
    if desc.chain == "planar":
        lengths = sp.symbols(f"l1:{n + 1}", positive=True)
        kinematic = tuple(Parameter(lengths[i], length, f"length of link {i + 1} ({j.name})",
                                    f"l_{{{i + 1}}}")
                          for i, (j, length) in enumerate(zip(desc.joints, desc.link_lengths)))
    else:
        lengths = ()
        kinematic, origins, tool_origin = _origin_symbols(desc)
    theta: list[Parameter] = []
    links = []

    def param(name: str, latex: str, value: float, meaning: str, **assumptions) -> sp.Expr:
        if value == 0.0:
            return sp.S.Zero
        sym = sp.Symbol(name, real=True, **assumptions)
        theta.append(Parameter(sym, value, meaning, latex))
        return sym

    for i, joint in enumerate(desc.joints, start=1):
        mass = param(f"m{i}", f"m_{{{i}}}", joint.mass, f"mass of link {i}", positive=True)
        first = tuple(param(f"m{i}c{_AXES[a]}", f"(mc)_{{{i},{_AXES[a]}}}",
                            joint.mass * joint.com[a],
                            f"first moment m{i} c{i},{_AXES[a]}")
                      for a in range(3))
        origin = inertia_about_origin(joint)
        inertia = sp.zeros(3, 3)
        for r, k in _INERTIA_ENTRIES:
            entry = param(f"I{i}{_AXES[r]}{_AXES[k]}", f"I_{{{i},{_AXES[r]}{_AXES[k]}}}",
                          origin[r][k],
                          f"inertia of link {i} about its frame origin, {_AXES[r]}{_AXES[k]}")
            inertia[r, k] = inertia[k, r] = entry
        rotor = param(f"Ir{i}", f"I_{{r,{i}}}", joint.rotor_inertia,
                      f"reflected rotor inertia, joint {i}", nonnegative=True)
        friction = param(f"d{i}", f"d_{{{i}}}", joint.viscous_friction,
                         f"viscous friction, joint {i}", nonnegative=True)
        links.append(LinkParameters(mass, first, inertia, rotor, friction))
    return ModelSymbols(
        q=q, qd=qd, qdd=qdd, lengths=lengths, gravity=g, links=tuple(links),
        kinematic=kinematic,
        dynamic=(Parameter(g, desc.gravity, "gravitational acceleration", "g"),),
        theta=tuple(theta),
        origins=origins,
        tool_origin=tool_origin,
    )


def _origin_symbols(desc: RobotDescription) -> tuple[tuple, tuple, sp.Matrix]:
    """A symbol for every nonzero coordinate of a joint or tool origin (general chains)."""
    kinematic: list[Parameter] = []

    def vector(xyz, tag: str, latex: str, what: str) -> sp.Matrix:
        out = []
        for a, value in enumerate(xyz):
            if value == 0.0:
                out.append(sp.S.Zero)
                continue
            sym = sp.Symbol(f"p{tag}{_AXES[a]}", real=True)
            kinematic.append(Parameter(sym, value, f"{what}, {_AXES[a]}",
                                       f"p_{{{latex},{_AXES[a]}}}"))
            out.append(sym)
        return sp.Matrix(out)

    origins = tuple(vector(j.origin_xyz, str(i), str(i),
                           f"origin of joint frame {i} ({j.name}) in its parent frame")
                    for i, j in enumerate(desc.joints, start=1))
    tool = vector(desc.tool_xyz, "t", "t", "origin of the tool frame in the last joint frame")
    return tuple(kinematic), origins, tool
