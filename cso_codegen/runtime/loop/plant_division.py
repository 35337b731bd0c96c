"""The plant's divisions by one value shared: one reciprocal, then multiplications.

A division is the slowest arithmetic operation of the simulated plant: about 4–9 cycles
of throughput per vector on x86 against 0.5–1 for a multiplication, and it does not
pipeline. One plant sample of the paper's arm has 52 of them, by only 13 values (the
Coulomb step's pivots, the forward dynamics' factor diagonal at each RK4 stage).
`shared_reciprocals` rewrites an SX Function so that each value that divides two or more
times is inverted once, r = 1/d, and each a/d becomes a·r. A value that divides once
keeps its division, so the rewrite never adds an operation.

a·(1/d) is rounded twice, a/d once: the result can differ from a/d by one ulp. This is
the plant's arithmetic only; the controller (``cso_law_step``) is never rewritten, so
its numbers stay those of the generated C. Every engine of the loop (the Python loop,
the compiled closed loop, CasADi's virtual machine and the batch's lanes) runs the
rewritten graph, so they still agree to the last bit. A division by a power of two
becomes a multiplication by its reciprocal, which is exact: the same bits.

CasADi folds a·(1/d) back into a/d whenever it builds that product, also when a graph
that holds it is called on SX symbols. So the rewrite is built, and the rewritten
Function is called into a larger graph, with CasADi's on-the-fly simplification off
(`literal`); tests/test_plant_division.py counts the divisions of
every engine's final graph.
"""

from __future__ import annotations

import math
from collections import Counter
from contextlib import contextmanager

import casadi as ca

from ..load.rebuild import rebuild


@contextmanager
def literal():
    """CasADi's on-the-fly simplification of SX operations off for the block (a global
    of CasADi's, restored after)."""
    before = ca.GlobalOptions.getSimplificationOnTheFly()
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        yield
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(before)


def _power_of_two(value: float) -> bool:
    mantissa, _ = math.frexp(value)
    return value != 0 and math.isfinite(value) and abs(mantissa) == 0.5


def shared_reciprocals(fn: ca.Function) -> ca.Function:
    """``fn`` (SX) with every division by a value that divides two or more times replaced
    by a multiplication with that value's one reciprocal, and every division by a power
    of two by a multiplication (module docstring); every other instruction as it was."""
    if not fn.is_a("SXFunction"):
        raise TypeError(f"shared_reciprocals: {fn.name()} is not an SX Function")
    # Which instruction last wrote each work slot: a denominator is known by the
    # instruction that computed it (the graph is CSE'd, so one value, one instruction).
    writer: dict[int, int] = {}
    denominators: list[int] = []  # per division, in order: the denominator's instruction
    constants: dict[int, float] = {}
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op == ca.OP_OUTPUT:
            continue
        if op == ca.OP_CONST:
            constants[k] = float(fn.instruction_constant(k))
        if op == ca.OP_DIV:
            denominators.append(writer[fn.instruction_input(k)[1]])
        writer[fn.instruction_output(k)[0]] = k
    uses = Counter(d for d in denominators if d not in constants)
    plan = iter(denominators)  # rebuild asks once per operation, in the instructions' order
    reciprocal: dict[int, ca.SX] = {}

    def replace(op, operands):
        if op != ca.OP_DIV:
            return None
        source = next(plan)
        numerator, denominator = operands
        if source in constants:
            value = constants[source]
            return numerator * ca.SX(1.0 / value) if _power_of_two(value) else None
        if uses[source] < 2:
            return None
        if source not in reciprocal:
            reciprocal[source] = 1 / denominator
        return numerator * reciprocal[source]

    with literal():
        out = rebuild(fn, replace)
    if next(plan, None) is not None:
        raise AssertionError(f"shared_reciprocals: {fn.name()}: divisions out of step")
    return out


def division_count(fn: ca.Function) -> int:
    """The number of division instructions of an SX Function."""
    return sum(fn.instruction_id(k) == ca.OP_DIV for k in range(fn.n_instructions()))
