"""The rewrite of CasADi's NULL tests in the double step kernel
(``step_kernel_without_null_tests``, called by emit.py): it must touch the one function
behind the symbol, or refuse."""

from __future__ import annotations

import pytest

from cso_codegen.codegen.firmware import FirmwareError, step_kernel_without_null_tests

SIG = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"
BODY = "  a0=arg[0]? arg[0][0] : 0;\n  if (res[0]!=0) res[0][0]=a0;\n  return 0;\n}\n"


def _unit(kernel_body: str) -> str:
    return (f"/* CasADi */\nstatic int casadi_f1{SIG} {{\n{BODY}\n"
            f"static int casadi_f2{SIG} {{\n{BODY}\n"
            f"CASADI_SYMBOL_EXPORT int k{SIG}{{\n{kernel_body}}}\n\n"
            f"CASADI_SYMBOL_EXPORT int other{SIG}{{\n"
            "  return casadi_f1(arg, res, iw, w, mem);\n}\n")


def test_only_the_kernels_function_loses_its_input_null_tests():
    """The kernel's inputs are always given; its outputs may be NULL (cso_law_step calls
    it without the probe), so their tests stay."""
    out = step_kernel_without_null_tests(
        _unit("  return casadi_f2(arg, res, iw, w, mem);\n").encode(), "k").decode()
    f1, f2 = out.split("static int casadi_f2")
    assert "arg[0]? arg[0][0] : 0" in f1 and "if (res[0]!=0)" in f1
    assert "a0=arg[0][0];\n  if (res[0]!=0) res[0][0]=a0;" in f2 and "? arg" not in f2


def test_a_symbol_with_another_body_is_refused_not_matched_to_the_next_function():
    with pytest.raises(FirmwareError):
        step_kernel_without_null_tests(
            _unit("  int r = casadi_f2(arg, res, iw, w, mem);\n  return r;\n").encode(), "k")


def test_a_missing_symbol_is_refused():
    with pytest.raises(FirmwareError, match="no CasADi function found behind it"):
        step_kernel_without_null_tests(
            _unit("  return casadi_f2(arg, res, iw, w, mem);\n").encode(), "absent")


def test_the_pointer_as_a_truth_value_is_refused_too():
    from cso_codegen.codegen.firmware import without_null_tests

    with pytest.raises(FirmwareError, match="NULL tests of another form"):
        without_null_tests("/* x */\n  if (res[0]) res[0][0] = w0;\n")
