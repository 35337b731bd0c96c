"""C of an SX Function evaluated for several runs at once, one run per lane of a vector.

CasADi's C evaluates one run's sample with scalar instructions. `lanes_function` writes
the same algorithm (the Function's own instruction list, in its order, on its work
slots) with GCC/Clang vector extensions: every slot is a ``vd`` of L doubles (L = 2, 4, 8),
lane l one run. Each lane performs exactly the IEEE operations CasADi's C performs, in
the same order, so each lane's numbers are bit for bit those of the scalar code:

- + − × ÷, negation, 2x, x², 1/x are IEEE operations, correctly rounded lane by lane;
- comparisons give 1.0 or 0.0 (CasADi's doubles) from the vector comparison's mask;
  a condition is "true" when it is not 0, as in C (NaN is true);
- ``c ? x : 0``, |x|, copysign and sign(x) are selections of bits;
- fmin and fmax select the smaller (larger) operand where the operands differ and are
  numbers, which is what every libm returns there, and call libm lane by lane where a
  lane has a NaN or equal operands (libms differ on fmin(-0, +0));
- floor is exact in vector operations (``lanes_floor``, in the default rounding), or an
  includer's instruction (``LANES_FLOOR``: vroundpd in the batch's AVX2 unit);
- everything else (exp, ceil, …) is the same libm call, once per lane;
- sin and cos go through a memory per site (each sin or cos of the graph, sin and cos of
  one slot being one site) and lane: the last x there and its (sin x, cos x)
  (``lanes_trig``), compared by bits. A pure function's values, so a lane that finds its
  x there gets what the calls give (glibc's sincos, which GCC makes of the two calls,
  equals sin and cos bit for bit); a lane that does not calls libm. In the closed loop
  many arguments recur at their site from one sample to the next: a joint that sticks
  keeps its q exactly, and the encoder reading q_m changes only when a count flips. (The
  plant's own sin and cos are not SIN/COS nodes at all: runtime/loop/plant_trig.py
  writes them as arithmetic, which the lanes do as vector operations.)

Inputs and outputs are vectors too (lane l of element j), so a sample reads and writes
whole registers. The function also returns, per lane, whether an output is not finite
(bit l: lane l), so the loop around it need not scan the outputs. An operation the
emitter does not know raises `LaneError`; runtime/loop/batch.py then calls CasADi's
scalar C instead.
"""

from __future__ import annotations

import re

import casadi as ca

NAMES = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}

# IEEE operations written as C operators on vectors: template of the operands
_OPERATORS = {"ADD": "{0} + {1}", "SUB": "{0} - {1}", "MUL": "{0} * {1}", "DIV": "{0} / {1}",
              "NEG": "-{0}", "TWICE": "2. * {0}", "SQ": "{0} * {0}", "INV": "1. / {0}"}
# bit selections (masks of all ones or all zeros per lane); `_body` writes the comparisons,
# the logic and IF_ELSE_ZERO on masks (`_MASKS`), with these semantics
_SELECTIONS = {
    "LT": "LANES_BOOL({0} < {1})", "LE": "LANES_BOOL({0} <= {1})",
    "EQ": "LANES_BOOL({0} == {1})", "NE": "LANES_BOOL({0} != {1})",
    "NOT": "LANES_BOOL({0} == LANES_ZERO)",
    "AND": "LANES_BOOL(LANES_TRUE({0}) & LANES_TRUE({1}))",
    "OR": "LANES_BOOL(LANES_TRUE({0}) | LANES_TRUE({1}))",
    "IF_ELSE_ZERO": "(vd)(LANES_TRUE({0}) & (vm){1})",  # c ? x : 0
    "FABS": "(vd)((vm){0} & LANES_MAGNITUDE)",
    "COPYSIGN": "(vd)(((vm){0} & LANES_MAGNITUDE) | ((vm){1} & ~LANES_MAGNITUDE))",
    # x < 0 ? -1 : x > 0 ? 1 : x
    "SIGN": "LANES_SELECT({0} < LANES_ZERO, LANES_MINUS_ONE, "
            "LANES_SELECT({0} > LANES_ZERO, LANES_ONE, {0}))",
    # the smaller (larger) operand where they differ and neither is NaN, which is what
    # every libm's fmin (fmax) returns; libm itself where a lane has NaN or equal operands
    # (±0 ties differ between libms)
    "FMIN": "lanes_fmin({0}, {1})", "FMAX": "lanes_fmax({0}, {1})",
    # floor: exact in vector operations (lanes_floor), or the includer's instruction
    "FLOOR": "LANES_FLOOR({0})",
}
# one libm call per lane, as CasADi's C calls it: function, number of operands
_CALLS = {"EXP": ("exp", 1), "LOG": ("log", 1), "SQRT": ("sqrt", 1), "CEIL": ("ceil", 1),
          "TAN": ("tan", 1), "TANH": ("tanh", 1), "ASIN": ("asin", 1),
          "ACOS": ("acos", 1), "ATAN": ("atan", 1), "ATAN2": ("atan2", 2),
          "POW": ("pow", 2), "CONSTPOW": ("pow", 2), "FMOD": ("fmod", 2)}

_PRELUDE = """\
#include <math.h>
#include <stdint.h>
#include <string.h>

#define LANES {lanes}
typedef double vd __attribute__((vector_size({size})));
typedef int64_t vm __attribute__((vector_size({size})));
#define LANES_ZERO ((vd){{{zero}}})
#define LANES_ONE ((vd){{{one}}})
#define LANES_MINUS_ONE ((vd){{{minus_one}}})
#define LANES_MAGNITUDE ((vm){{{magnitude}}})
/* 1.0 where the mask is set, else 0.0 */
#define LANES_BOOL(m) ((vd)((vm)(m) & (vm)LANES_ONE))
#define LANES_TRUE(a) ((vm)((a) != LANES_ZERO))
#define LANES_SELECT(m, x, y) ((vd)(((vm)(m) & (vm)(x)) | (~(vm)(m) & (vm)(y))))

/* (sin x, cos x) remembered per site (a sin or cos of the graph, `lanes_function`) and
   lane: the last x there and its sine and cosine. On the paper's experiment (16 runs, 4
   lanes) 30 % of the look-ups find their x there: a joint that sticks, an encoder
   reading that did not change; a table by the bits of x over every site and lane found
   2.8 % more, and cost a hash and a probe on each look-up. Sites beyond
   LANES_TRIG_SITES share memories (fewer hits, the same numbers). */
#define LANES_TRIG_SITES 256
typedef struct {{ vd x, s, c; }} lanes_trig_site;
typedef struct {{ lanes_trig_site site[LANES_TRIG_SITES]; }} lanes_trig;

LANES_FN void lanes_trig_init(lanes_trig* m)
{{
    int i;
    for (i = 0; i < LANES_TRIG_SITES; ++i) {{
        m->site[i].x = LANES_ZERO;  /* the bits of +0.0 */
        m->site[i].s = LANES_ZERO + sin(0.0);
        m->site[i].c = LANES_ZERO + cos(0.0);
    }}
}}

/* fmin and fmax: a selection where every lane's operands differ and are numbers, else
   libm lane by lane (LANES_LIBM_FMIN/FMAX: libm's, unless the includer names others) */
#ifndef LANES_LIBM_FMIN
#define LANES_LIBM_FMIN fmin
#endif
#ifndef LANES_LIBM_FMAX
#define LANES_LIBM_FMAX fmax
#endif
/* called through pointers the compiler cannot see through, so that the call is libm's:
   with calls written out, GCC and Clang both gave fmin(+0, -0) = +0 in some units of
   tests/test_lanes.py, where glibc's fmin gives -0 */
static double (*volatile const lanes_libm_fmin)(double, double) = LANES_LIBM_FMIN;
static double (*volatile const lanes_libm_fmax)(double, double) = LANES_LIBM_FMAX;
#define LANES_PLAIN(x, y) (!LANES_ANY((vm)((x) != (x)) | (vm)((y) != (y)) | (vm)((x) == (y))))
#ifndef LANES_ANY  /* any lane of a mask vector not 0 (an includer may name a faster test) */
#define LANES_ANY(m) ({any})
#endif
LANES_FN inline vd lanes_fmin(vd x, vd y)
{{
    if (LANES_PLAIN(x, y)) return LANES_SELECT(x < y, x, y);
    return (vd){{{fmin}}};
}}

LANES_FN inline vd lanes_fmax(vd x, vd y)
{{
    if (LANES_PLAIN(x, y)) return LANES_SELECT(x > y, x, y);
    return (vd){{{fmax}}};
}}

/* floor(x), exactly, in the default rounding (to nearest, ties to even): |x| < 2^52
   rounds to the integer r by adding and taking away 2^52; floor(x) is r or r - 1 for
   x >= 0, -(r or r + 1) for x < 0 (so floor(-0.0) = -0.0). Larger |x|, infinities and
   NaN are their own floor (x + 0.0: a signalling NaN quietened as libm's floor does).
   An includer may name a vector instruction instead (LANES_FLOOR). */
LANES_FN inline vd lanes_floor(vd x)
{{
    const vd big = LANES_ZERO + 4503599627370496.0, a = (vd)((vm)x & LANES_MAGNITUDE);
    const vd r = (a + big) - big;
    const vd up = r - LANES_BOOL(r > a), down = r + LANES_BOOL(r < a);
    const vd f = LANES_SELECT((vm)x < 0, -down, up);
    return LANES_SELECT(a < big, f, x + 0.0);
}}
#ifndef LANES_FLOOR
#define LANES_FLOOR lanes_floor
#endif

/* (sin x, cos x) of every lane at a site: libm's sin and cos (one sincos call) for the
   lanes whose x is not the site's last one, bit for bit (-0.0 is not +0.0) */
LANES_FN inline void lanes_sincos(lanes_trig* m, int site, vd x, vd* s, vd* c)
{{
    lanes_trig_site* p = &m->site[site & (LANES_TRIG_SITES - 1)];
    const vm differs = (vm)x ^ (vm)p->x;
    if (LANES_ANY(differs)) {{
        int l;
        for (l = 0; l < LANES; ++l) {{
            if (differs[l]) {{
                const double xl = x[l];
                p->s[l] = sin(xl);
                p->c[l] = cos(xl);
            }}
        }}
        p->x = x;
    }}
    *s = p->s;
    *c = p->c;
}}
"""


def prelude(lanes: int) -> str:
    """Types, constants and the sin/cos memory of `lanes_function`'s C, for ``lanes`` lanes
    (a power of two). Its functions are declared ``LANES_FN``, a macro the includer
    defines (``static __attribute__((unused))``, with a target attribute or not)."""
    if lanes not in (1, 2, 4, 8):
        raise LaneError(f"lanes must be 1, 2, 4 or 8 (a vector of doubles), got {lanes}")
    def fill(text: str) -> str:
        return ", ".join([text] * lanes)

    return _PRELUDE.format(lanes=lanes, size=8 * lanes, zero=fill("0.0"), one=fill("1.0"),
                           any=" | ".join(f"(m)[{lane}]" for lane in range(lanes)),
                           fmin=", ".join(f"lanes_libm_fmin(x[{lane}], y[{lane}])"
                                          for lane in range(lanes)),
                           fmax=", ".join(f"lanes_libm_fmax(x[{lane}], y[{lane}])"
                                          for lane in range(lanes)),
                           minus_one=fill("-1.0"), magnitude=fill("INT64_MAX"))


class LaneError(ValueError):
    """The Function is not one the lane emitter can write."""


def _operation(op: str, a: list[str], lanes: int, where: str) -> str:
    if op in _OPERATORS:
        return _OPERATORS[op].format(*a)
    if op in _SELECTIONS:
        return _SELECTIONS[op].format(*a)
    if op in _CALLS:
        name, count = _CALLS[op]
        calls = [f"{name}({', '.join(f'{x}[{lane}]' for x in a[:count])})"
                 for lane in range(lanes)]
        return f"(vd){{{', '.join(calls)}}}"
    raise LaneError(f"{where} is {op}, which the lane C does not write")


def _constant(value: float, lanes: int) -> str:
    text = repr(float(value)).replace("inf", "INFINITY").replace("nan", "NAN")
    return f"(vd){{{', '.join([text] * lanes)}}}"


def _check(fn: ca.Function) -> None:
    if not fn.is_a("SXFunction"):
        raise LaneError(f"{fn.name()}: not an SX Function")
    for kind, count, sparsity in (("input", fn.n_in(), fn.sparsity_in),
                                  ("output", fn.n_out(), fn.sparsity_out)):
        for i in range(count):
            if not sparsity(i).is_dense():
                raise LaneError(f"{fn.name()}: {kind} {i} is sparse")


# Comparisons and logic as masks (all ones or all zeros per lane, ``vm``): the 0.0/1.0
# the instruction gives is LANES_BOOL of the mask. A condition whose slot still holds
# such a value is tested through its mask: LANES_TRUE(LANES_BOOL(m)) is m, bit for bit.
_MASKS = {"LT": "(vm)({0} < {1})", "LE": "(vm)({0} <= {1})", "EQ": "(vm)({0} == {1})",
          "NE": "(vm)({0} != {1})"}


def _body(fn: ca.Function, lanes: int) -> tuple[list[str], set[str]]:
    """The statements and the variables they use (``t`` and sin/cos ``s``, ``c`` vectors of
    doubles, ``m`` masks).

    Every value gets a name of its own (the instruction's index; the Function reuses its
    work slots) and is computed just before its first use (`_order`): the same
    operations on the same operands, so the same bits, with shorter lives of the values
    between, so fewer of them spilled to memory."""
    statements, trig, sites, masks, current = [], {}, 0, {}, {}

    def ref(j: int) -> str:  # the name of the value slot j holds
        return current[j]

    def truth(j: int) -> str:  # the mask "slot j is not 0"
        return masks.get(j, f"LANES_TRUE({ref(j)})")

    def define(defined: tuple[str, ...], text: str, effect: bool = False) -> None:
        used = tuple(v for v in _NAME.findall(text) if v not in defined)
        statements.append((defined, used, text, effect))

    for k in range(fn.n_instructions()):
        op = NAMES[fn.instruction_id(k)]
        inputs, outputs = fn.instruction_input(k), fn.instruction_output(k)
        mask = None
        if op == "OUTPUT":
            (i, nz), w = outputs, ref(inputs[0])
            # x - x: 0 where x is finite, NaN where not; their sum is NaN where one is
            define((), f"  res[{i}][{nz}] = {w}; finite += {w} - {w};", effect=True)
            continue
        if op == "INPUT":
            i, nz = inputs
            value = f"arg[{i}][{nz}]"
        elif op == "CONST":
            value = _constant(fn.instruction_constant(k), lanes)
        elif op in ("SIN", "COS"):  # one look-up gives both, while the slot holds x
            if inputs[0] not in trig:
                trig[inputs[0]] = (f"s{k}", f"c{k}")
                define(trig[inputs[0]],
                       f"  lanes_sincos(trig, {sites}, {ref(inputs[0])}, &s{k}, &c{k});",
                       effect=True)
                sites += 1
            value = trig[inputs[0]][op == "COS"]
        elif op in _MASKS or op in ("AND", "OR", "NOT"):
            mask = f"m{k}"
            expression = (_MASKS[op].format(*[ref(j) for j in inputs]) if op in _MASKS
                          else f"~{truth(inputs[0])}" if op == "NOT"
                          else f"{truth(inputs[0])} {'&' if op == 'AND' else '|'} "
                               f"{truth(inputs[1])}")
            define((mask,), f"  {mask} = {expression};")
            value = f"LANES_BOOL({mask})"
        elif op == "IF_ELSE_ZERO":  # c ? x : 0
            value = f"(vd)({truth(inputs[0])} & (vm){ref(inputs[1])})"
        else:
            value = _operation(op, [ref(j) for j in inputs], lanes,
                               f"{fn.name()}: instruction {k}")
        define((f"t{k}",), f"  t{k} = {value};")
        current[outputs[0]] = f"t{k}"
        trig.pop(outputs[0], None)  # the slot holds another value from here on
        masks.pop(outputs[0], None)
        if mask is not None:
            masks[outputs[0]] = mask
    lines = _order(statements)
    return lines, {v for line in lines for v in _NAME.findall(line)}


_NAME = re.compile(r"\b[tscm][0-9]+\b")


def _order(statements) -> list[str]:
    """The statements' text: the effects (the outputs) in their order, each after the
    values it needs, each value after its own, the operand that needs more values first
    (a Sethi-Ullman order, which keeps fewer values alive at once)."""
    defined_by = {name: s for s in statements for name in s[0]}
    weight: dict[str, int] = {}

    def weight_of(name: str) -> int:  # values under it, shared ones counted per use (the
        # exact integers: capped, ties among the heaviest ordered worse, 2,049 against
        # 2,045 instructions per run-sample on AVX2)
        stack = [name]
        while stack:
            top = stack[-1]
            pending = [v for v in defined_by[top][1] if v not in weight]
            if pending:
                stack.extend(pending)
                continue
            stack.pop()
            weight[top] = 1 + sum(weight[v] for v in set(defined_by[top][1]))
        return weight[name]

    done: set[str] = set()
    out: list[str] = []

    def emit(statement) -> None:
        # iterative depth-first: a statement goes out after every value it uses
        stack = [(statement, False)]
        while stack:
            current, expanded = stack.pop()
            if current[0] and current[0][0] in done:
                continue
            if expanded:
                out.append(current[2])
                done.update(current[0])
                continue
            stack.append((current, True))
            needed = [v for v in dict.fromkeys(current[1]) if v not in done]
            for v in sorted(needed, key=weight_of):  # popped heaviest first
                stack.append((defined_by[v], False))

    for statement in statements:
        if statement[3]:
            emit(statement)
    return out


def lanes_function(fn: ca.Function, name: str, lanes: int) -> str:
    """C text (after `prelude` of ``lanes``) of

        LANES_FN int name(const vd* const* arg, vd* const* res, lanes_trig* trig)

    ``fn`` (an SX Function with dense inputs and outputs) for ``lanes`` argument sets at
    once, as vectors: element j of input i of lane l is arg[i][j][l], of output i
    res[i][j][l]. Returns bit l set when an output of lane l is not finite."""
    _check(fn)
    lines, names = _body(fn, lanes)
    declarations = []
    for kind, letters in (("vd", "cst"), ("vm", "m")):
        ordered = sorted((v for v in names if v[0] in letters), key=lambda v: (v[0], int(v[1:])))
        declarations += [f"  {kind} {', '.join(ordered[i:i + 10])};"
                         for i in range(0, len(ordered), 10)]
    return "\n".join([
        f"LANES_FN int {name}(const vd* const* arg, vd* const* res, lanes_trig* trig)", "{",
        "  vd finite = LANES_ZERO;", "  vm bad;", "  int l, flags = 0;", *declarations, *lines,
        "  bad = (vm)(finite != finite);",
        "  for (l = 0; l < LANES; ++l) flags |= (int)((uint64_t)bad[l] >> 63) << l;",
        "  return flags;", "}", ""])
