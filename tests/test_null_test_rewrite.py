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


# --- hoist_null_tests: the model units' one test per pointer (casadi_c.py) ---------------

def _fn(n: int, body: str) -> str:
    return (f"static int casadi_f{n}{SIG} {{\n  (void)arg; (void)res; (void)iw; (void)w; "
            f"(void)mem;\n{body}  return 0;\n}}\n")


def test_reads_become_one_pointer_per_input_and_one_output_returns_early():
    from cso_codegen.codegen.casadi_c import hoist_null_tests

    src = "/* CasADi */\n" + _fn(0, "  a0=arg[1]? arg[1][4] : 0;\n  a1=arg[0]? arg[0][0] : 0;\n"
                                "  a0=(a0*a1);\n  if (res[0]!=0) res[0][2]=a0;\n")
    out = hoist_null_tests(src)
    assert "static const casadi_real cso_zero_input[5] = {0};" in out  # arg[1][4] is read
    assert ("const casadi_real* x0 = arg[0] ? arg[0] : cso_zero_input;\n"
            "  const casadi_real* x1 = arg[1] ? arg[1] : cso_zero_input;\n"
            "  casadi_real* r0 = res[0];\n  if (r0 == 0) return 0;\n") in out
    assert "a0=x1[4];\n  a1=x0[0];\n  a0=(a0*a1);\n  r0[2]=a0;\n" in out
    assert "?" not in out.split("cso_zero_input;", 2)[-1].split("\n", 1)[1]


def test_several_outputs_keep_their_write_tests_and_wrappers_are_untouched():
    from cso_codegen.codegen.casadi_c import hoist_null_tests

    two = _fn(0, "  a0=arg[0]? arg[0][0] : 0;\n  if (res[0]!=0) res[0][0]=a0;\n"
                 "  if (res[1]!=0) res[1][0]=a0;\n")
    wrapper = _fn(1, "  casadi_copy(arg[0], 6, w0);\n  if (res[0]) casadi_copy(w0, 6, res[0]);\n")
    out = hoist_null_tests("/* CasADi */\n" + two + wrapper)
    assert "if (res[0]!=0) res[0][0]=a0;\n  if (res[1]!=0) res[1][0]=a0;" in out
    assert "a0=x0[0];" in out and "r0" not in out
    assert wrapper in out


@pytest.mark.parametrize("body, why", [
    ("  a0=arg[0]? arg[0][0] : 0;\n  a1=x0;\n  if (res[0]!=0) res[0][0]=a0;\n",
     "named like the hoisted pointers"),
    ("  a0=arg[0]? arg[0][0] : 0;\n  if (res[0]!=0) res[0][0]=a0;\n  if (res[0]) a1=a0;\n",
     "another form"),
])
def test_a_print_it_was_not_written_for_is_refused(body, why):
    from cso_codegen.codegen.casadi_c import CasadiPrintError, hoist_null_tests

    with pytest.raises(CasadiPrintError, match=why):
        hoist_null_tests("/* CasADi */\n" + _fn(0, body))
