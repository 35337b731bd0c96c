"""The firmware controller library: `<robot>_cso.h/.c`, a single-precision kernel, a C demo.

What a firmware build takes from ``generated/<robot>/`` (docs/DESIGN.md, artifact contract):

- ``<robot>_cso.h`` / ``<robot>_cso.c`` (templates ``firmware_cso.*.j2``): gains, state
  and reference structs, status codes, ``<robot>_cso_init`` /
  ``<robot>_cso_step`` around the CasADi ``cso_law_init`` / ``cso_step_kernel`` of law.py,
  and a quintic reference generator. Work arrays are sized here, at generation time,
  from CasADi's work sizes; no heap, no mutable globals.
- ``<robot>_controller_f32.c/.h``: the same two functions emitted for ``casadi_real =
  float`` with no double-precision arithmetic left in them (:func:`single_precision`),
  and ``<robot>_float_math.h``, the libm names CasADi prints mapped to their ``f``
  variants for that one translation unit.
- ``demo/<robot>_demo.c`` (only for the robot of the paper's experiment): the experiment
  of Section 4 in pure C, controller plus a plant that mirrors ``runtime/loop/plant.py``;
- ``target/`` (same robot): a bare-metal example for the emulated Cortex-M4F board (MPS2
  AN386): SysTick at the sample period runs the step on fake encoders read from that
  plant, a status other than OK goes to a safe state; startup code, linker script,
  semihosting, a CMake project and toolchain file.

Why a separate float kernel rather than ``-Dcasadi_real=float`` on the double one: CasADi
prints every constant as a double literal (``a=3.0499999999999999e-01;``) and calls
``sin``, ``exp``, ``fmax`` … on its operands, so a float build of the double source
promotes to double at every call and constant. Two generation-time measures remove both:

1. every constant of the SX graph is replaced by its nearest binary32 value before code
   generation, so each printed literal converts to float exactly (no
   ``-Wfloat-conversion`` finding, nothing left to do at run time); ops that CasADi
   prints with a literal inside an expression (``2.*x``, ``1./x``) or with a float used
   as a truth value (``!x``, ``c?x:0``) are rewritten into exact equivalents or refused;
2. the float kernel does not include ``<math.h>`` (CasADi's ``include_math`` option) but
   a generated header that declares ``sinf`` … and defines ``sin(x)`` as ``sinf(x)``:
   without the standard header those names are not reserved as macros in that
   translation unit (C99 7.1.3), and unlike ``<tgmath.h>`` this works with newlib.

Compute, print, write stay separate (docs/DESIGN.md): everything here returns text; emit.py
puts it into the artifact.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from derive.model import RobotModel
from derive.task import task_of

from ..thresholds import SINGULARITY_THRESHOLD
from .casadi_c import casadi_sources
from .functions import FunctionSpec
from .law import GAIN_DOCS, OBSERVER_START, gain_layout, law_specs
from .trig import (
    atan2_constants,
    atan2_double_constants,
    exp_constants,
    exp_double_constants,
    sincos_constants,
)

FLOAT_SUFFIX = "_f32"
REAL_SINGLE = "float"

# Experiment and gains of the paper (Section 4): the C demo runs the same experiment as
# runtime/experiment/definition.py and reads its numbers from the same files.
RUNTIME_DATA = Path(__file__).resolve().parents[1] / "runtime" / "experiment" / "data"
PAPER_EXPERIMENT = RUNTIME_DATA / "paper_experiment.toml"
FRICTION_SWEEPS = 12  # runtime/loop/plant.py: Plant(friction_sweeps=12)


class FirmwareError(ValueError):
    """A function cannot be emitted for the firmware library as asked."""


# --- single precision -------------------------------------------------------------------

_OP_NAMES = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}

# C99 <math.h> names that CasADi prints (directly or inside its casadi_* helpers) for
# the ops below; the float kernel maps each to its `f` variant.
LIBM_NAMES = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh",
              "asinh", "acosh", "atanh", "exp", "expm1", "log", "log1p", "pow", "sqrt",
              "hypot", "erf", "floor", "ceil", "fmod", "fabs", "copysign", "fmin", "fmax")
_LIBM_ARITY = {"atan2": 2, "pow": 2, "hypot": 2, "fmod": 2, "copysign": 2, "fmin": 2,
               "fmax": 2}
# Defined inline by <robot>_float_math.h rather than called (C99 F.9.9.2/3: a NaN
# argument gives the other one): an FPU without VMAXNM, the Cortex-M4F's, has no
# instruction for them and newlib's fmaxf/fminf are calls.
INLINE_SINGLE = ("fmax", "fmin")
# Names <robot>_float_math.h maps to its own functions when the kernels call them: those
# two; atan2 (a polynomial, ≈ 40 instructions against ≈ 110 for newlib's atan2f, which
# stays the fallback for zero, inf and NaN arguments); sin, cos and exp (the firmware's
# own routines, so that the kernels give the same bits on every IEEE-754 float machine:
# glibc's and newlib's sinf, cosf and expf differ in the last bit; libm remains exp's
# fallback beyond its range, sin and cos have none). cso_codegen/codegen/trig.py.
OWN_CALLS = ("atan2", "sin", "cos", "exp")
# The libm function each op ends up calling (directly or via casadi_fabs/fmin/fmax/…).
_OP_LIBM = {getattr(ca, f"OP_{op.upper()}"): op for op in (
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh",
    "acosh", "atanh", "exp", "expm1", "log", "log1p", "pow", "sqrt", "hypot", "erf",
    "floor", "ceil", "fmod", "fabs", "copysign", "fmin", "fmax")}
_OP_LIBM[ca.OP_CONSTPOW] = "pow"

# Ops whose printed C has no double literal inside an expression and no float used as
# a truth value: what the float kernel may contain after the rewrites below.
_FLOAT_CLEAN_OPS = frozenset(getattr(ca, f"OP_{n}") for n in (
    "INPUT", "OUTPUT", "CONST", "ADD", "SUB", "MUL", "DIV", "NEG", "SQ", "EXP", "LOG", "POW",
    "CONSTPOW", "SQRT", "SIN", "COS", "TAN", "ASIN", "ACOS", "ATAN", "LT", "LE", "EQ", "NE",
    "FLOOR", "CEIL", "FMOD", "FABS", "SIGN", "COPYSIGN", "ERF", "FMIN", "FMAX", "SINH",
    "COSH", "TANH", "ASINH", "ACOSH", "ATANH", "ATAN2", "LOG1P", "EXPM1", "HYPOT"))
# Results in {0, 1}: comparisons and logic.
_TRUTH_OPS = frozenset((ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND,
                        ca.OP_OR))
# Results that are finite whenever they are not NaN (|value| <= 1, or a finite constant).
_BOUNDED_OPS = frozenset((ca.OP_SIN, ca.OP_COS, ca.OP_TANH, ca.OP_SIGN, ca.OP_CONST)
                         ) | _TRUTH_OPS


def float32_constant(value: float) -> float:
    """The binary32 value nearest to ``value``; a nonzero constant never becomes 0.

    A constant below the smallest normal float (a 1e-300 guard against division by
    zero, say) becomes ±FLT_MIN, so such a guard keeps guarding.
    """
    if not math.isfinite(value):
        raise FirmwareError(f"constant {value!r}: the float kernel takes finite constants "
                            "only (INFINITY/NAN come from <math.h>, which it does not include)")
    with np.errstate(over="ignore"):
        single = float(np.float32(value))
    if math.isinf(single):
        raise FirmwareError(f"constant {value!r} overflows single precision")
    if single == 0.0 and value != 0.0:
        single = math.copysign(float(np.finfo(np.float32).tiny), value)
    return single


def single_precision(fn: ca.Function, name: str, constant=float32_constant) -> ca.Function:
    """``fn`` rebuilt as ``name`` with float32 constants and float-clean ops only.

    Walks the SX algorithm instruction by instruction and rebuilds every node, replacing
    constants by ``constant`` (:func:`float32_constant`; ``float`` keeps them, which the
    tests use to show the rewrites are exact) and these ops by exact equivalents:
    ``!c`` → ``c == 0``; ``c && d`` → ``(c != 0)·(d != 0)``; ``c || d`` →
    ``((c != 0) + (d != 0)) != 0``; ``c ? x : 0`` → ``c·x`` when c is a comparison
    (0 or 1) and x is bounded (sin, cos, tanh, sign, a constant, a comparison), where
    the product is exact; ``1./x`` → ``4/(4·x)`` and ``2.*x`` → ``(4·x)/2``, exact (scaling
    by powers of two) unless 4·x overflows, i.e. |x| > FLT_MAX/4, where 1/x is below the
    smallest normal float anyway. SX would turn ``1/x`` and ``x + x`` straight back into
    the ops that print literals. Anything else that would print badly raises FirmwareError.
    """
    ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = [ca.SX(fn.sparsity_out(i)) for i in range(fn.n_out())]
    work: dict[int, ca.SX] = {}
    made_by: dict[int, int] = {}
    zero = ca.SX(0.0)
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        arg = fn.instruction_input(k)
        res = fn.instruction_output(k)
        if op == ca.OP_INPUT:
            work[res[0]] = ins[arg[0]].nz[arg[1]]
        elif op == ca.OP_OUTPUT:
            outs[res[0]].nz[res[1]] = work[arg[0]]
            continue
        else:
            work[res[0]] = _float_node(fn, k, op, arg, work, made_by, constant, zero)
        made_by[res[0]] = op
    single = ca.Function(name, ins, outs, fn.name_in(), fn.name_out(), {"cse": True})
    _refuse_unclean_ops(fn.name(), single)
    return single


def _float_node(fn: ca.Function, k: int, op: int, arg: list[int], work: dict[int, ca.SX],
                made_by: dict[int, int], constant, zero: ca.SX) -> ca.SX:
    """The rebuilt node of instruction ``k`` of ``fn`` (an op other than input/output),
    from the rebuilt operands ``work``; the rewrites of :func:`single_precision`."""

    def truth(w: int) -> ca.SX:
        return work[w] if made_by[w] in _TRUTH_OPS else (work[w] != zero)

    if op == ca.OP_CONST:
        return ca.SX(constant(fn.instruction_constant(k)))
    if op == ca.OP_NOT:
        return work[arg[0]] == zero
    if op == ca.OP_AND:
        return truth(arg[0]) * truth(arg[1])
    if op == ca.OP_OR:
        return (truth(arg[0]) + truth(arg[1])) != zero
    if op == ca.OP_INV:
        four = ca.SX(constant(4.0))
        return ca.SX.binary(ca.OP_DIV, four, ca.SX.binary(ca.OP_MUL, four, work[arg[0]]))
    if op == ca.OP_TWICE:
        four = ca.SX(constant(4.0))
        return ca.SX.binary(ca.OP_DIV, ca.SX.binary(ca.OP_MUL, four, work[arg[0]]),
                            ca.SX(constant(2.0)))
    if op == ca.OP_IF_ELSE_ZERO:
        if made_by[arg[1]] not in _BOUNDED_OPS:
            raise FirmwareError(
                f"{fn.name()}: if_else of a value made by "
                f"{_OP_NAMES.get(made_by[arg[1]], made_by[arg[1]])} cannot be "
                "rewritten exactly for the float kernel (c ? x : 0 uses a float as a "
                "truth value)")
        return truth(arg[0]) * work[arg[1]]
    if len(arg) == 1:
        return ca.SX.unary(op, work[arg[0]])
    return ca.SX.binary(op, work[arg[0]], work[arg[1]])


def _refuse_unclean_ops(source: str, single: ca.Function) -> None:
    """FirmwareError if ``single`` (rebuilt from ``source``) has an op outside
    _FLOAT_CLEAN_OPS (one the rewrites do not cover, or that SX made again)."""
    bad = sorted({_OP_NAMES.get(op, str(op)) for op in
                  (single.instruction_id(k) for k in range(single.n_instructions()))
                  if op not in _FLOAT_CLEAN_OPS})
    if bad:
        raise FirmwareError(f"{source}: ops {', '.join(bad)} print double literals or "
                            "float truth values; no float kernel can be emitted")


# --- context for the templates -------------------------------------------------------------

# Where each port of cso_law_init / cso_step_kernel comes from or goes to, in the C
# wrapper (a gain block is passed as its struct member: nothing is packed).
def _step_inputs(gain_sizes: dict) -> dict:
    ports = {"q": "q", "sin_q": "sin_q", "cos_q": "cos_q", "decay": "&st->decay",
             "state": "st->x", "x_d": "ref->x_d", "xd_dot": "ref->xd_dot",
             "xd_ddot": "ref->xd_ddot", "T": "&g->sample_period"}
    ports.update({name: f"g->{name}" if size > 1 else f"&g->{name}"
                  for name, size in gain_sizes.items()})
    return ports


STEP_OUTPUTS = {"tau": "out->tau", "state_next": "next", "x": "out->x", "z": "out->z",
                "xhat_dot": "out->xhat_dot", "s": "out->s", "s1": "out->s1",
                "conditioning": "&out->conditioning", "finite_probe": "&probe"}
INIT_INPUTS = {"q": "q0", "x_d": "ref0->x_d", "xd_dot": "ref0->xd_dot", "gains": "packed",
               "observer_start": "&start_code"}
INIT_OUTPUTS = {"state": "fresh"}
# At init the step runs once on the fresh state for its conditioning only (t = 0).
PROBE_REPLACED = {"state": "fresh", "decay": "&decay", "x_d": "ref0->x_d",
                  "xd_dot": "ref0->xd_dot", "xd_ddot": "ref0->xd_ddot", "q": "q0"}
# Every output gets a place (the float kernel has no NULL tests, see without_null_tests).
PROBE_OUTPUTS = dict({k: v.replace("out->", "probe_out.") for k, v in STEP_OUTPUTS.items()},
                     state_next="probe_next", conditioning="&conditioning",
                     finite_probe="&probe_sum")


def trig_joints(kernel: ca.Function) -> list[int]:
    """Joints whose sin and cos the step kernel reads (revolute ones, in practice)."""
    outputs = list(kernel.name_out())
    sin_used, cos_used = (kernel.which_depends(port, outputs, 1, False)
                          for port in ("sin_q", "cos_q"))
    return [i for i, used in enumerate(zip(sin_used, cos_used)) if any(used)]


def _task_units(desc) -> list[str]:
    return list(task_of(desc.task).units(desc.joints))


def _work(fn: ca.Function) -> dict[str, int]:
    return {"arg": int(fn.sz_arg()), "res": int(fn.sz_res()), "iw": int(fn.sz_iw()),
            "w": int(fn.sz_w())}


def _wiring(spec: FunctionSpec, inputs: dict, outputs: dict, every_output=True) -> dict:
    """arg[i] / res[i] expressions of a kernel call, by port name ("0": not wanted).

    A port the wrapper does not know (law.py grew one) fails generation here, by name,
    instead of miscompiling; ``every_output=False`` lets a call ignore outputs.
    """
    for port in spec.inputs:
        if port.name not in inputs:
            raise FirmwareError(f"{spec.name}: the firmware wrapper has no source for "
                                f"input {port.name!r}")
    for port in spec.outputs:
        if every_output and port.name not in outputs:
            raise FirmwareError(f"{spec.name}: the firmware wrapper has no place for "
                                f"output {port.name!r}")
    return {"arg": [inputs[p.name] for p in spec.inputs],
            "res": [outputs.get(p.name, "0") for p in spec.outputs]}


def _kernel(fn: ca.Function, header: str) -> dict:
    return {"symbol": fn.name(), "header": header, "work": _work(fn)}


@dataclass(frozen=True)
class DemoExperiment:
    """The numbers of the paper's experiment the C demo needs (SI, angles in rad)."""

    source: str
    gains: dict
    duration: float
    sample_period: float
    observer_start: str
    pose: tuple[float, ...]
    joint_guess: tuple[float, ...]
    start: tuple[float, ...]
    goal: tuple[float, ...]
    t_final: float
    coulomb: bool
    substeps: int
    quantize: bool


def _diagonal(value, n: int) -> list[float]:
    return [float(v) for v in value] if isinstance(value, list) else [float(value)] * n


def paper_experiment(model: RobotModel, path: Path = PAPER_EXPERIMENT) -> DemoExperiment | None:
    """The experiment of ``path`` if it is about this robot, else None.

    The file and its gain file are validated by runtime/experiment/definition.py and
    runtime/experiment/gains.py (their tests); here they are only read. A missing file
    means no demo.
    """
    if not path.is_file():
        return None
    doc = tomllib.loads(path.read_text())
    main = doc["experiment"]
    if main["robot"] != model.description.name:
        return None
    n = model.description.dof
    unit = {"deg": math.pi / 180.0, "rad": 1.0}[main.get("angle_unit", "rad")]
    scale = [unit if u == "rad" else 1.0 for u in _task_units(model.description)]
    gains_doc = tomllib.loads((path.parent / main["gains"]).read_text())["gains"]
    gains = {e["name"]: _diagonal(gains_doc.get(e["name"], 0.0), n)[:e["size"]]
             for e in gain_layout(n)}
    plant = doc.get("plant", {})

    def pose(values):
        return tuple(float(v) * s for v, s in zip(values, scale))

    return DemoExperiment(
        source=f"{path.parent.name}/{path.name}", gains=gains,
        duration=float(main["duration"]), sample_period=float(main["sample_period"]),
        observer_start=main.get("observer_start", "desired"),
        pose=pose(doc["initial"]["pose"]),
        joint_guess=tuple(float(v) * unit for v in doc["initial"]["joint_guess"]),
        start=pose(doc["trajectory"]["start"]), goal=pose(doc["trajectory"]["goal"]),
        t_final=float(doc["trajectory"]["t_final"]),
        coulomb=bool(plant.get("coulomb", True)), substeps=int(plant.get("substeps", 1)),
        quantize=bool(plant.get("quantize", True)))


def _c_number(value: float) -> str:
    """A double literal that parses back to exactly ``value``."""
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def firmware_context(model: RobotModel, functions: dict[str, ca.Function],
                     single: dict[str, ca.Function] | None) -> dict:
    """Everything the firmware templates render, from the law's specs and functions."""
    desc = model.description
    name, n = desc.name, desc.dof
    specs = {s.name: s for s in law_specs(model)}
    state_port = specs["cso_law_init"].outputs[0]
    layout = gain_layout(n)
    units = _task_units(desc)
    kernels = {"double": {"init": _kernel(functions["cso_law_init"], f"{name}_controller.h"),
                          "step": _kernel(functions["cso_step_kernel"], f"{name}_controller.h")}}
    if single is not None:
        header = f"{name}_controller{FLOAT_SUFFIX}.h"
        kernels["single"] = {"init": _kernel(single["cso_law_init"], header),
                             "step": _kernel(single["cso_step_kernel"], header)}
    outputs = [p for p in specs["cso_law_step"].outputs if p.name != "state_next"]
    gain_size = sum(e["size"] for e in layout)
    step_inputs = _step_inputs({e["name"]: e["size"] for e in layout})
    probe_inputs = dict(step_inputs, **PROBE_REPLACED)
    kernel_spec = specs["cso_step_kernel"]
    evolving = next(p for p in kernel_spec.outputs if p.name == "state_next").size
    context = {
        "api": {"init": f"{name}_cso_init", "step": f"{name}_cso_step"},
        "dof": n,
        "task_units": units,
        "state_size": state_port.size,
        "state_blocks": [{"name": b, "offset": i * n, "size": n}
                         for i, b in enumerate(("xhat", "xhat_dot_o", "sigma", "s0"))],
        "state_unit": state_port.unit,
        "gains": [dict(e, doc=GAIN_DOCS[e["name"]][0],
                       unit=GAIN_DOCS[e["name"]][1].format(tu="tu")) for e in layout],
        "gain_size": gain_size,
        "evolving_size": evolving,
        "trig_joints": trig_joints(functions["cso_step_kernel"]),
        "trig": {p: sincos_constants(p) for p in ("double", "single")},
        "exp_single": exp_constants(),
        "exp_double_c": exp_double_constants(),
        "observer_start": {k: _c_number(v) for k, v in sorted(OBSERVER_START.items())},
        "outputs": outputs,
        "kernels": kernels,
        "single": single is not None,
        "wiring": {
            "step": _wiring(kernel_spec, step_inputs, STEP_OUTPUTS),
            "init": _wiring(specs["cso_law_init"], INIT_INPUTS, INIT_OUTPUTS),
            "probe": _wiring(kernel_spec, probe_inputs, PROBE_OUTPUTS),
        },
        "files": {"header": f"{name}_cso.h", "source": f"{name}_cso.c",
                  "kernel_double": f"{name}_controller.c",
                  "kernel_single": f"{name}_controller{FLOAT_SUFFIX}.c" if single else None,
                  "float_math": f"{name}_float_math.h" if single else None,
                  "double_math": f"{name}_double_math.h"},
    }
    return context


def demo_context(model: RobotModel, functions: dict[str, ca.Function],
                 experiment: DemoExperiment) -> dict:
    """What templates/firmware_demo.c.j2 needs: the experiment, the plant, the model calls."""
    desc = model.description
    joints = desc.joints
    gains = {k: [_c_number(v) for v in vals] for k, vals in experiment.gains.items()}
    text = {key: [_c_number(v) for v in getattr(experiment, key)]
            for key in ("pose", "joint_guess", "start", "goal")}
    text.update({key: _c_number(getattr(experiment, key))
                 for key in ("duration", "sample_period", "t_final")})
    text["min_conditioning"] = _c_number(SINGULARITY_THRESHOLD)  # the pre-flight's default
    return {
        "experiment": experiment,
        "text": text,
        "gain_values": gains,
        "plant": {
            "torque_per_volt": [_c_number(j.torque_per_volt) for j in joints],
            "voltage_limit": [_c_number(j.voltage_limit) for j in joints],
            "coulomb_friction": [_c_number(j.coulomb_friction if experiment.coulomb else 0.0)
                                 for j in joints],
            "encoder_resolution": [_c_number(j.encoder_resolution) for j in joints],
            "friction_sweeps": FRICTION_SWEEPS,
        },
        "model": {k: {"symbol": functions[k].name(), "work": _work(functions[k])}
                  for k in ("forward_dynamics", "inertia", "fk", "jacobian_inv")},
        "file": f"demo/{desc.name}_demo.c",
    }


# CasADi prints every read of an input as ``arg[i]? arg[i][j] : 0`` and every write of an
# output as ``if (res[i]!=0) res[i][j]=...``: a NULL pointer means "zeros" / "not wanted".
# <robot>_cso.c passes every pointer, so in the float kernel (called by nothing else)
# these tests are dead weight: one load and one branch per element, 92 of the 877
# Thumb-2 instructions of the a465_planar step.
_ARG_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_RES_WRITE = re.compile(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)")
_NULL_NOTE = ("/* cso_codegen (firmware.py): the NULL tests of arg[i] and res[i] are removed from\n"
              " * the kernels below; every pointer passed to them must be valid (the wrapper\n"
              " * <robot>_cso.c passes all of them). */\n")


def without_null_tests(c_source: str, outputs: bool = True) -> str:
    """``c_source`` with CasADi's NULL tests of ``arg[i]`` (and, with ``outputs``, of
    ``res[i]``) removed, and a note.

    Exact for non-NULL pointers (the same loads and stores, in the same order); refuses a
    source where any other use of a NULL ``arg``/``res`` is left (a printing change of
    CasADi's would show here, not as a crash).
    """
    text = _ARG_READ.sub(r"arg[\1][\2]", c_source)
    if outputs:
        text = _RES_WRITE.sub(r"\2", text)
    left = re.findall(r"(?:arg|res)\[\d+\]\s*(?:\?|!=\s*0|\))"
                      if outputs else r"arg\[\d+\]\s*(?:\?|!=\s*0|\))", text)
    if left:
        raise FirmwareError(f"float kernel: NULL tests of another form are left: {left[:3]}")
    head_end = text.index("*/") + 3
    return text[:head_end] + _NULL_NOTE + text[head_end:]


def step_kernel_without_null_tests(c_source: bytes, symbol: str) -> bytes:
    """The double controller unit with the NULL tests of the inputs removed from the body
    of the one function behind ``symbol`` (cso_step_kernel: <robot>_cso.c and
    cso_law_step call it with every input; cso_law_step leaves outputs it does not need
    NULL, so the tests of ``res[i]`` stay). cso_law_init keeps CasADi's conventions."""
    text = c_source.decode()
    # The body must be the one return statement (no crossing of a brace: a lazy search
    # across lines could reach the next exported function's call).
    called = re.search(rf"CASADI_SYMBOL_EXPORT int {re.escape(symbol)}\([^)]*\)\s*\{{\s*"
                       r"return (casadi_f\d+)\(arg, res, iw, w, mem\);\s*\}", text)
    if called is None:
        raise FirmwareError(f"{symbol}: no CasADi function found behind it")
    start = text.index(f"static int {called.group(1)}(")
    end = text.index("\n}\n", start) + 3
    body = without_null_tests("/* */" + text[start:end], outputs=False)
    body = body.replace(_NULL_NOTE, "")[len("/* */"):]
    note = (f"/* cso_codegen (firmware.py): the NULL tests of arg[i] are removed from the "
            f"kernel below\n * ({symbol}); every input pointer passed to it must be valid "
            "(<robot>_cso.c and cso_law_step\n * pass all of them). */\n")
    return (text[:start] + note + body + text[end:]).encode()


# The libm calls of the double <robot>_controller.c that <robot>_double_math.h replaces
# when <ROBOT>_CSO_OWN_MATH is defined (the firmware's double build): glibc's and newlib's
# atan2, sin, cos and exp differ in the last bit, so with libm the double firmware's tau
# was not the same on the Cortex-M7 as on x86-64 (the a465's Euler angles). The rest
# (sqrt, fabs, copysign, fmax) is exact in IEEE arithmetic. cso_codegen/codegen/trig.py.
OWN_DOUBLE = ("atan2", "sin", "cos", "exp")
_OWN_DOUBLE_CALL = re.compile(r"(?<![\w.])(" + "|".join(OWN_DOUBLE) + r")\(")


def own_math_routes(c_source: bytes, robot: str) -> tuple[bytes, list[str]]:
    """The double controller unit with its calls of :data:`OWN_DOUBLE` (outside comments)
    made through ``<ROBOT>_CONTROLLER_<NAME>`` macros, which are the routines of
    ``<robot>_double_math.h`` with ``<ROBOT>_CSO_OWN_MATH`` defined and libm's without (the
    Python runtime's library: the same code as CasADi printed); and the names routed."""
    text = c_source.decode()
    upper = robot.upper()
    used: set[str] = set()

    def route(match: re.Match) -> str:
        used.add(match.group(1))
        return f"{upper}_CONTROLLER_{match.group(1).upper()}("

    lines = [line if line.lstrip().startswith("/*") else _OWN_DOUBLE_CALL.sub(route, line)
             for line in text.split("\n")]
    names = [n for n in OWN_DOUBLE if n in used]
    include = "#include <math.h>\n"
    if include not in text:
        raise FirmwareError(f"{robot}_controller.c: no {include.strip()} to route libm after")
    block = [f"/* cso_codegen (firmware.py): the kernels' {', '.join(names)} are called through "
             "these macros:",
             f" * with {upper}_CSO_OWN_MATH defined (the firmware's double build), the routines "
             f"of {robot}_double_math.h",
             " * (no libm: the same bits on every IEEE-754 machine); without it (the Python "
             "runtime's",
             " * library), libm's, as CasADi printed them. */",
             f"#ifdef {upper}_CSO_OWN_MATH", f'#include "{robot}_double_math.h"',
             *(f"#define {upper}_CONTROLLER_{n.upper()} {robot}_{n}" for n in names),
             "#else", *(f"#define {upper}_CONTROLLER_{n.upper()} {n}" for n in names),
             "#endif", ""]
    text = "\n".join(lines).replace(include, include + "\n" + "\n".join(block), 1)
    return text.encode(), names


# What <robot>_cso.c itself calls in a float build: the libm fallback of exp(-k t) beyond
# its range (only when s(0) != 0). Its sin/cos, and the kernels', have none: beyond the
# polynomial's range the float sin_cos reduces the argument itself (Payne-Hanek, in
# integer arithmetic), so no float build links newlib's sinf/cosf, whose M7 multilib
# pulls in __aeabi_l2d.
WRAPPER_LIBM_SINGLE = ("expf", "fabsf")
NO_FALLBACK_SINGLE = ("cosf", "sinf")


def libm_calls(functions) -> list[str]:
    """The single-precision libm functions the float kernel calls (sinf, expf, …)."""
    names = {_OP_LIBM[op] for fn in functions.values()
             for op in (fn.instruction_id(k) for k in range(fn.n_instructions()))
             if op in _OP_LIBM and _OP_LIBM[op] not in INLINE_SINGLE}
    return sorted(f"{name}f" for name in names)


def single_precision_law(model: RobotModel, functions: dict[str, ca.Function]
                         ) -> tuple[dict[str, ca.Function] | None, str]:
    """The float cso_law_init/cso_step_kernel, or (None, reason) if the law cannot be float."""
    try:
        return {k: single_precision(functions[k], f"{functions[k].name()}{FLOAT_SUFFIX}")
                for k in ("cso_law_init", "cso_step_kernel")}, ""
    except FirmwareError as exc:
        return None, str(exc)


# The bare-metal example for the emulated Cortex-M4F board (MPS2 AN386), next to the demo:
# startup code, linker script, semihosting, a CMake toolchain file and project, the main.
TARGET_FILES = {"target_startup.c.j2": "target/startup.c",
                "target_semihosting.c.j2": "target/semihosting.c",
                "target_semihosting.h.j2": "target/semihosting.h",
                "target.ld.j2": "target/target.ld",
                "target_toolchain.cmake.j2": "target/arm-none-eabi.cmake",
                "target_CMakeLists.txt.j2": "target/CMakeLists.txt",
                "target_baremetal.c.j2": "target/{robot}_baremetal.c"}


def render_firmware(model: RobotModel, functions: dict[str, ca.Function], env,
                    base: dict) -> tuple[dict[str, bytes], dict]:
    """The firmware files of one robot as bytes, and the context emit.py renders with."""
    name = model.description.name
    single, reason = single_precision_law(model, functions)
    context = dict(base, **firmware_context(model, functions, single))
    context["single_reason"] = reason
    kernel_calls = libm_calls(single) if single is not None else []
    context["libm_single"] = (sorted((set(kernel_calls) - set(NO_FALLBACK_SINGLE))
                                     | set(WRAPPER_LIBM_SINGLE))
                              if single is not None else [])
    files: dict[str, bytes] = {}
    own = base.get("own_double", [])
    files[context["files"]["double_math"]] = env.get_template(
        "firmware_double_math.h.j2").render(
            **context, own=own, own_names=[f"{name}_{f}" for f in own],
            atan2_double_c=atan2_double_constants(), sincos_double=context["trig"]["double"],
            ).encode()
    if single is not None:
        math_header = context["files"]["float_math"]
        files[math_header] = env.get_template("firmware_float_math.h.j2").render(
            **context, libm=[(f, _LIBM_ARITY.get(f, 1)) for f in LIBM_NAMES
                             if f not in INLINE_SINGLE],
            own=INLINE_SINGLE + tuple(f for f in OWN_CALLS if f"{f}f" in kernel_calls),
            atan=atan2_constants(), sincos_single=context["trig"]["single"],
            exp=context["exp_single"]).encode()
        unit = f"{name}_controller{FLOAT_SUFFIX}"
        kernel = casadi_sources(unit, single, real=REAL_SINGLE, include_math=False,
                                includes=(math_header,))
        kernel[f"{unit}.c"] = without_null_tests(kernel[f"{unit}.c"].decode()).encode()
        files.update(kernel)
    for template, target in (("firmware_cso.h.j2", context["files"]["header"]),
                             ("firmware_cso.c.j2", context["files"]["source"])):
        files[target] = env.get_template(template).render(**context).encode()
    experiment = paper_experiment(model)
    context["demo"] = None
    if experiment is not None:
        demo = demo_context(model, functions, experiment)
        context["demo"] = demo
        files[demo["file"]] = env.get_template("firmware_demo.c.j2").render(
            **context, **demo).encode()
        if single is not None:
            for template, target in TARGET_FILES.items():
                files[target.format(robot=name)] = env.get_template(template).render(
                    **context, **demo).encode()
    return files, context


def manifest_section(context: dict) -> dict:
    """The manifest's ``firmware`` entry: API symbols, kernels, files."""
    return {
        "api": context["api"],
        "header": context["files"]["header"],
        "sources": {"double": [context["files"]["source"], context["files"]["kernel_double"]],
                    "single": ([context["files"]["source"], context["files"]["kernel_single"]]
                               if context["single"] else None)},
        "single_precision": context["single"] or context["single_reason"],
        "libm_single": context["libm_single"],
        # defined for the double kernel in a firmware build: atan2, sin, cos and exp from
        # <robot>_double_math.h, not libm (own_math_routes)
        "double_define": f"{context['robot'].upper()}_CSO_OWN_MATH",
        "double_math": context["files"]["double_math"],
        "kernels": {precision: {k: {"symbol": v["symbol"], "work": v["work"]}
                                for k, v in kernel.items()}
                    for precision, kernel in context["kernels"].items()},
        "demo": context["demo"]["file"] if context["demo"] else None,
        "baremetal": (f"target/{context['robot']}_baremetal.c"
                      if context["demo"] and context["single"] else None),
    }
