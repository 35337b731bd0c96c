"""An SX Function rebuilt instruction by instruction, some operations replaced.

Both rewrites of sin and cos use it: the model functions' sin qᵢ, cos qᵢ read from two
more inputs (codegen/functions.py ``with_trig_inputs``) and the plant's sin and cos in
plain arithmetic (runtime/loop/plant_trig.py ``own_trig``). Every operation the caller
does not replace is the same operation on the same operands, in the same order, so the
rest of the graph computes the same bits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca


def rebuild(fn: ca.Function, replace: Callable[[int, list], ca.SX | None],
            inputs: Sequence[ca.SX] | None = None, extra_inputs: Sequence[ca.SX] = (),
            extra_names: Sequence[str] = (), name: str | None = None) -> ca.Function:
    """``fn`` (an SX Function) with each operation for which ``replace(op, operands)``
    (the CasADi OP_ code and the operands' SX values) returns an SX value taking that
    value instead; None keeps the operation. ``inputs``: the symbols of fn's inputs
    (default: new ones of the same names and sparsity); ``extra_inputs`` (named
    ``extra_names``) follow them in the new Function, named ``name`` (default fn's)."""
    if inputs is None:
        inputs = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outputs = [ca.SX.zeros(fn.sparsity_out(i)) for i in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    for k in range(fn.n_instructions()):
        op, args, res = fn.instruction_id(k), fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_OUTPUT:
            outputs[res[0]].nz[res[1]] = work[args[0]]
            continue
        if op == ca.OP_INPUT:
            value = inputs[args[0]].nz[args[1]]
        elif op == ca.OP_CONST:
            value = ca.SX(fn.instruction_constant(k))
        else:
            operands = [work[a] for a in args]
            value = replace(op, operands)
            if value is None:
                if len(operands) == 1:
                    value = ca.SX.unary(op, operands[0])
                elif len(operands) == 2:
                    value = ca.SX.binary(op, operands[0], operands[1])
                else:
                    raise ValueError(f"{fn.name()}: operation {op} with {len(args)} "
                                     f"arguments")
        work[res[0]] = value
    return ca.Function(name or fn.name(), [*inputs, *extra_inputs], outputs,
                       [*fn.name_in(), *extra_names], fn.name_out(), {"cse": True})
