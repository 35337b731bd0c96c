"""sin and cos of the simulated robot in plain arithmetic: the project's own double routine
written as CasADi SX operations, so that every way of running the plant computes the same
bits without calling libm.

The plant's graphs (plant.py's sample, the batch's sample in batch.py) are built from the
robot's serialized model functions, whose sin and cos are CasADi SIN and COS nodes. In
CasADi's C those are libm calls; in the batch's vector lanes (runtime/load/lanes.py) they
are libm calls one lane at a time, since a vector sin would round differently. On the
paper's experiment they were 1,183 of the 2,044 instructions per run-sample of the AVX2
unit (1,285 in all with this, docs/BENCHMARKS.md). `own_trig` rewrites a Function with
every sin/cos pair of one argument replaced by `sincos`: additions, multiplications,
floor and selections, which CasADi's C, CasADi's virtual machine and the lanes all perform
as the same IEEE operations. So the three still agree to the last bit, lane by lane, and
on any libm.

`sincos` is the algorithm of the firmware's double routine (templates/_sincos.c.j2, whose
constants codegen/trig.py holds): k = ⌊x·2/π + ½⌋; r + y = x − k·π/2 with π/2 in three
parts (Cody–Waite: k·P1 and k·P2 exact for |k| < 2^18) and y the rounding error of r;
minimax polynomials in r² on |r| ≤ π/4 with first-order corrections for y; ±sin r, ±cos r
by k mod 4. Two things differ from the C, because an SX graph simplifies what C computes
literally: k is floor(x·2/π + ½), not the round-by-adding-1.5·2^52 trick (CasADi folds
(a + M) − M to a), so k can differ from the C's only where x·2/π is within an ulp of a
half-integer (|r| then still ≤ π/4 + 2^-50); and the quadrant is selected arithmetically, so
sin(−0) is +0. Accuracy (tests/test_plant_trig.py, 128,700 points against an 80-bit
reference and mpmath, the doubles nearest k·π/2 among them): sin 0.764, cos 0.738 ulp for
|x| ≤ 4e5 (`BOUND`; glibc 0.51 on the same points); beyond it the reduction is no longer
exact, and both values are NaN (a joint 64,000 turns from zero has diverged), so a run stops there
instead of going on with wrong numbers. inf and NaN give NaN.

The plant's pose f(q) (plant.py's `plant_pose`, the batch's error row) is the plant's too.
The controller's sin and cos are not rewritten: the closed loop runs the generated
``cso_law_step`` as it is (the firmware's arithmetic is the C's, not this).
"""

from __future__ import annotations

import math

import casadi as ca

from ..load.rebuild import rebuild

BOUND = 4.0e5  # |x| up to which `sincos` is exact in its reduction (codegen/trig.py)

# The double routine's constants as codegen/trig.py computes them (sincos_constants("double"),
# from the shipped fits in codegen/trig_fits.json), written out so that the run side does
# not import the code generator; tests/test_plant_trig.py compares them bit for bit.
SIN = tuple(float.fromhex(v) for v in (
    "-0x1.5555555555548p-3", "0x1.111111110f730p-7", "-0x1.a01a019be9214p-13",
    "0x1.71de35552ab4bp-19", "-0x1.ae5e4b82f57ecp-26", "0x1.5d8b552d24a13p-33"))
COS = tuple(float.fromhex(v) for v in (
    "0x1.555555555554bp-5", "-0x1.6c16c16c15015p-10", "0x1.a01a019c8f24fp-16",
    "-0x1.27e4f7f190c69p-22", "0x1.1ee9dbce6f7d1p-29", "-0x1.8fa68423a1578p-37"))
PIO2 = tuple(float.fromhex(v) for v in (
    "0x1.921fb54440000p+0", "0x1.68c234c4c0000p-39", "0x1.98a2e03707345p-77"))
TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")


def sincos(x):
    """(sin x, cos x) of an SX scalar (or a float: the same operations), module docstring."""
    floor = ca.floor if isinstance(x, ca.SX) else _float_floor
    p1, p2, p3 = PIO2
    k = floor(x * TWO_OVER_PI + 0.5)
    t1 = x - k * p1  # exact
    w = k * p2  # exact
    t2 = t1 - w
    v = k * p3 - ((t1 - t2) - w)  # (t1 - t2) - w: the rounding error of t2
    r = t2 - v
    y = (t2 - r) - v
    z = r * r
    zr = z * r
    hz = 0.5 * z
    h = 1.0 - hz
    ps = SIN[-1]
    for a in reversed(SIN[1:-1]):
        ps = ps * z + a
    pc = COS[-1]
    for a in reversed(COS[:-1]):
        pc = pc * z + a
    # sin(r + y) = r + zr (S0 + z ps) + y (1 − z/2); cos(r + y) = h + (h's rounding error)
    # + z² pc − r y
    sn = r - ((z * (0.5 * y - zr * ps) - y) - zr * SIN[0])
    cs = h + (((1.0 - h) - hz) + (z * z * pc - r * y))
    quadrant = k - 4.0 * floor(k * 0.25)  # k mod 4, exact
    # 0 for quadrants 0, 1; 1 for 2, 3 (a comparison: cheaper than a floor in the lanes)
    half = (2.0 <= quadrant) if isinstance(x, ca.SX) else float(2.0 <= quadrant)
    odd = quadrant - 2.0 * half  # 0 or 1
    sign = 1.0 - 2.0 * half
    swap_s = odd * cs + (1.0 - odd) * sn
    swap_c = (1.0 - odd) * cs - odd * sn
    if isinstance(x, ca.SX):
        # NaN where |x| > BOUND or x is not a number, else 0 (x + 0 is x but for -0)
        guard = ca.SX.binary(ca.OP_IF_ELSE_ZERO, ca.logic_not(ca.fabs(x) <= BOUND),
                             ca.SX(float("nan")))
        return swap_s * sign + guard, swap_c * sign + guard
    if not abs(x) <= BOUND:
        return float("nan"), float("nan")
    return swap_s * sign + 0.0, swap_c * sign + 0.0


def _float_floor(x: float) -> float:
    return float(math.floor(x)) if x == x and abs(x) != float("inf") else x


def own_trig(fn: ca.Function) -> ca.Function:
    """``fn`` with every SIN and COS replaced by `sincos` of the same argument (one
    `sincos` per argument, for both; runtime/load/rebuild.py keeps every other
    instruction as it is, in its order, so the rest computes the same bits). An MX
    Function (the serialized model functions call shared helpers) is expanded first, as
    calling it on SX would."""
    if fn.is_a("MXFunction"):
        fn = fn.expand()
    if not fn.is_a("SXFunction"):
        raise TypeError(f"own_trig: {fn.name()} is not an SX or MX Function")
    trig: dict[int, tuple] = {}  # element hash of an argument -> (argument, sin, cos)

    def replace(op, operands):
        if op not in (ca.OP_SIN, ca.OP_COS):
            return None
        arg = operands[0]
        key = arg.element_hash()
        if key not in trig:
            trig[key] = (arg, *sincos(arg))  # the argument kept alive with its values
        return trig[key][1 if op == ca.OP_SIN else 2]

    return rebuild(fn, replace)
