"""Many closed-loop runs per call: a batch of runs iterated in compiled code, metrics reduced
in C, split across threads.

Each run is the loop of runtime/loop/closed_loop.py (encoder, quintic x_d, the model-free
``cso_law_step``, the plant sample) with its own state X0 and parameter vector P. P
carries the gains, T, the plant's [tpv; u_max; f_c], the encoder resolution and the
trajectory, as in `ParameterLayout`. Three blocks are added for a perturbed plant:

- ``payload``: a point mass m at the tool point, with no rotational inertia. With
  p = the position coordinates of x = f(q) and J_p their rows of the analytical Jacobian,
  the payload adds −m J_pᵀ (J_p q̈ + J̇_p q̇ − g) to the joint torque; g is the gravity
  vector in those coordinates. So the plant's acceleration is
      q̈ = a₀ + Δ,   (H + m J_pᵀ J_p) Δ = −m J_pᵀ (J_p a₀ + J̇_p q̇ − g),
  where a₀ is the robot's own forward dynamics. The Coulomb stick-slip solve uses
  H + m J_pᵀ J_p. For m = 0, Δ = 0 and H + 0 = H exactly, so the nominal run keeps its
  bits. Pinocchio referees it in tests/test_batch.py: a body on the tool frame, `aba`;
- ``viscous_delta`` δ (n): the viscous friction becomes D + diag δ. The plant's own
  forward dynamics gets τ − δ∘q̇;
- ``gravity`` (k numbers): the gravity vector g above.

The controller never sees any of this. It is the same model-free law.

The per-sample row [e = f(q) − x_d; u; q; z] is reduced in C into the metrics of
`compute_metrics` (experiment.py), for all lanes at once in vector operations (per lane
the operations, selections and counts of one run alone). The row is never stored. A
sample with a non-finite value stops its run: ``status`` 1 and the sample index,
reported, never averaged in.

The sample function runs as the vector C of runtime/load/lanes.py: runs go 2, 4 or 8 at a
time, one per lane, each lane bit for bit CasADi's scalar C (so a run's numbers do not
depend on its neighbours, the lane count or the unit). Three units are compiled into
the library, generic (2 lanes), AVX2 (4) and AVX-512 (8); the entry point runs the widest
the CPU has. Where the vector C cannot be written (`LaneError`), the loop calls CasADi's
scalar C one run at a time. Python threads split a batch into groups of `GROUP` runs,
taken in turn, since ctypes releases the GIL during the call, so two threads use two
cores.
"""

from __future__ import annotations

import ctypes
import threading
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..experiment.task import position_count
from ..load.artifacts import ArtifactError
from ..load.compiled import CompiledCasadi, compiler, notice
from ..load.lanes import LaneError, lanes_function, prelude
from .closed_loop import ParameterLayout, controller_sample
from .plant import (
    friction_polish,
    plant_function,
    sample_expressions,
    serialized_function,
    stiff_viscous,
)
from .plant_division import literal, shared_reciprocals

FRICTION_SWEEPS = 12  # as Plant's default
GROUP = 8  # runs a thread takes at a time (a multiple of the lanes of every unit)


@dataclass(frozen=True)
class BatchLayout(ParameterLayout):
    """`ParameterLayout` plus the perturbed plant's blocks (k: position coordinates)."""

    k: int = 0

    @property
    def blocks(self) -> tuple[tuple[str, int], ...]:
        return super().blocks + (("payload", 1), ("viscous_delta", self.n),
                                 ("gravity", self.k))


def perturbed_dynamics(robot, k: int, payload, viscous_delta, gravity,
                       with_payload: bool = True):
    """(forward_dynamics(q, q̇, τ), inertia(q)) of the plant with a point payload at the
    tool and extra viscous friction (module docstring); SX in, SX out. Without
    ``with_payload`` the payload terms are left out of the graph (the same numbers as
    m = 0, 20–30 % less work)."""
    n = robot.dof
    fd = plant_function(robot, "forward_dynamics")
    inertia = plant_function(robot, "inertia")
    jacobian = plant_function(robot, "jacobian")
    jacobian_dot = plant_function(robot, "jacobian_dot")

    def tool_terms(q, v):
        Jp = jacobian(q)[:k, :]
        return Jp, jacobian_dot(q, v)[:k, :] @ v

    def forward_dynamics(q, v, tau):
        a0 = fd(q, v, tau - viscous_delta * v)
        if k == 0 or not with_payload:
            return a0
        Jp, Jdv = tool_terms(q, v)
        lhs = inertia(q) + payload * (Jp.T @ Jp)
        rhs = -payload * (Jp.T @ (Jp @ a0 + Jdv - gravity))
        return a0 + ca.solve(lhs, rhs)

    def effective_inertia(q):
        if k == 0 or not with_payload:
            return inertia(q)
        Jp = jacobian(q)[:k, :]
        return inertia(q) + payload * (Jp.T @ Jp)

    assert n == fd.numel_in(0)
    return forward_dynamics, effective_inertia


def batch_sample_function(robot, dt: float, substeps: int, quantize: bool,
                          payload: bool = True) -> ca.Function:
    """(X = [q; q̇; state], t, P) -> (X⁺, [f(q) − x_d; u; q; z]) of one sample; without
    ``payload`` the P block ``payload`` is ignored (a run with m = 0 gives the same bits
    either way)."""
    n = robot.dof
    cso_law_step = serialized_function(robot, "cso_law_step")
    fk = plant_function(robot, "fk")  # the pose, as plant_pose computes it
    k = position_count(robot.manifest)
    plant_step = _plant_step(robot, dt, substeps, k, payload)
    layout = BatchLayout(n, cso_law_step.numel_in(6), k)
    n_state = cso_law_step.numel_in(2)
    X = ca.SX.sym("X", 2 * n + n_state)
    t = ca.SX.sym("t")
    P = ca.SX.sym("P", layout.size)
    q, qd = X[:n], X[n:2 * n]
    p = layout.split(P)
    _, (x_d, _, _), (tau, state_next, _x, z, *_) = controller_sample(cso_law_step, X, t, p,
                                                                     n, quantize)
    row = ca.vertcat(fk(q) - x_d, tau, q, z)
    name = f"{robot.name}_batch_sample" + ("" if payload else "_no_payload")
    with literal():  # the plant's a·(1/d) kept (plant_division.py)
        x_next = plant_step(ca.vertcat(q, qd), tau, p["plant"], p["payload"],
                            p["viscous_delta"], p["gravity"])
        return ca.Function(name, [X, t, P], [ca.vertcat(x_next, state_next), row],
                           ["X", "t", "P"], ["X_next", "row"], {"cse": True})


def _plant_step(robot, dt: float, substeps: int, k: int, payload: bool) -> ca.Function:
    """The perturbed plant's sample (x, τ, [tpv; u_max; f_c], payload, δ, g) -> x⁺ as
    one SX Function, its shared divisions made multiplications (plant_division.py), as
    plant.py's sample graph; the controller is outside it."""
    n = robot.dof
    x, tau = ca.SX.sym("x", 2 * n), ca.SX.sym("tau", n)
    plant, mass = ca.SX.sym("plant", 3 * n), ca.SX.sym("payload")
    delta, gravity = ca.SX.sym("viscous_delta", n), ca.SX.sym("gravity", k)
    forward_dynamics, inertia = perturbed_dynamics(robot, k, mass, delta, gravity, payload)
    viscous = stiff_viscous(robot, dt / substeps)  # None: the branch cannot fire
    x_next, _ = sample_expressions(forward_dynamics, inertia, x, tau, plant, dt, substeps,
                                   FRICTION_SWEEPS,
                                   None if viscous is None else viscous + delta,
                                   friction_polish(robot, FRICTION_SWEEPS))
    return shared_reciprocals(ca.Function(
        f"{robot.name}_batch_plant", [x, tau, plant, mass, delta, gravity], [x_next],
        {"cse": True}))


# Per run, the numbers the C reduction writes (n: per axis or joint).
REDUCED = (("status", 1), ("failed_at", 1), ("max_error_after", "n"), ("sum_sq_error", "n"),
           ("inside_count", 1), ("tv_sum", "n"), ("u_min", "n"), ("u_max", "n"),
           ("saturation_count", 1), ("inside_limits", 1), ("max_z_after", "n"),
           ("after_count", 1))
# Per run, the metric settings: settle time, band, joint limits, amplifier limit.
SETTINGS = (("settle_time", 1), ("band", "n"), ("lower", "n"), ("upper", "n"),
            ("voltage_limit", "n"))


def _offsets(spec, n: int) -> dict[str, tuple[int, int]]:
    out, offset = {}, 0
    for name, size in spec:
        size = n if size == "n" else size
        out[name] = (offset, size)
        offset += size
    return out


# The sample function for LANES runs per call when the vector C cannot be had (an
# operation runtime/load/lanes.py does not know): CasADi's scalar C, one call per lane.
_SCALAR_LANES_C = """\
int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
           int mem);

static int all_finite(const casadi_real* v, int count)
{{
    int i, finite = 1;
    for (i = 0; i < count; ++i) finite &= isfinite(v[i]) != 0;
    return finite;
}}

/* One lane: a vector of one double is laid out as the double. Bit 0: an output is not
   finite; bit LANES: the sample function failed. */
LANES_FN int sample_lanes(const vd* const* arg, vd* const* res, lanes_trig* trig)
{{
    const casadi_real* a[3];
    casadi_real* r[2];
    casadi_real w[{nw}];
    casadi_int iw[{niw}];
    (void)trig;
    a[0] = (const casadi_real*)arg[0];
    a[1] = (const casadi_real*)arg[1];
    a[2] = (const casadi_real*)arg[2];
    r[0] = (casadi_real*)res[0];
    r[1] = (casadi_real*)res[1];
    if ({name}(a, r, iw, w, 0) != 0) return 1 << LANES;
    return !(all_finite(r[0], NX) & all_finite(r[1], NROW));
}}
"""

_UNIT_C = """\
/* {name}_batch_{variant}: closed-loop runs, LANES at a time, metrics reduced per run
   (runtime/loop/batch.py). */
#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif
#ifdef __clang__
#pragma STDC FP_CONTRACT OFF
#endif
{guard}
#define N {n}
#define NX {nx}
#define NP {np}
#define NS {ns}
#define NO {no}
#define NROW (4 * N)

{prelude}
{sample}
/* The reduction of LANES runs at once, lane l run l: its settings (layout SETTINGS) and
   its numbers (layout REDUCED) as vectors, updated with whole-vector operations (the
   same IEEE operations, selections and counts per lane as one run alone); a run's numbers
   go to its row of `out` when it stops or when its group ends. */
typedef struct {{
    vd settle, band[N], lower[N], upper[N], limit[N];
    vd max_e[N], sum_sq[N], tv[N], u_min[N], u_max[N], max_z[N], u_prev[N];
    vd inside, saturated, within, after;
}} runs_t;

LANES_FN void runs_start(runs_t* a, const casadi_real* const* s)
{{
    int i, l;
    for (l = 0; l < LANES; ++l) {{
        a->settle[l] = s[l][0];
        for (i = 0; i < N; ++i) {{
            a->band[i][l] = s[l][1 + i];
            a->lower[i][l] = s[l][1 + N + i];
            a->upper[i][l] = s[l][1 + 2 * N + i];
            a->limit[i][l] = s[l][1 + 3 * N + i];
        }}
    }}
    for (i = 0; i < N; ++i) {{
        a->max_e[i] = a->sum_sq[i] = a->tv[i] = a->max_z[i] = a->u_prev[i] = LANES_ZERO;
        a->u_min[i] = LANES_ZERO + INFINITY;
        a->u_max[i] = LANES_ZERO - INFINITY;
    }}
    a->inside = a->saturated = a->after = LANES_ZERO;
    a->within = LANES_ONE;
}}

/* row = [f(q) - x_d; u; q; z] of sample k at time t */
LANES_FN inline void runs_reduce(runs_t* a, const vd* row, vd t, long k)
{{
    const vm after = (vm)(t >= a->settle);
    vm inside = ~(vm)LANES_ZERO, outside = (vm)LANES_ZERO;
    vd saturated = LANES_ZERO;
    int i;
    for (i = 0; i < N; ++i) {{
        const vd e = (vd)((vm)row[i] & LANES_MAGNITUDE), u = row[N + i], q = row[2 * N + i];
        const vd z = (vd)((vm)row[3 * N + i] & LANES_MAGNITUDE);
        a->sum_sq[i] += row[i] * row[i];
        inside &= (vm)(e < a->band[i]);
        a->max_e[i] = LANES_SELECT(after & (vm)(e > a->max_e[i]), e, a->max_e[i]);
        a->max_z[i] = LANES_SELECT(after & (vm)(z > a->max_z[i]), z, a->max_z[i]);
        if (k > 0) a->tv[i] += (vd)((vm)(u - a->u_prev[i]) & LANES_MAGNITUDE);
        a->u_prev[i] = u;
        a->u_min[i] = LANES_SELECT(u < a->u_min[i], u, a->u_min[i]);
        a->u_max[i] = LANES_SELECT(u > a->u_max[i], u, a->u_max[i]);
        saturated += LANES_BOOL((vd)((vm)u & LANES_MAGNITUDE) > a->limit[i]);
        outside |= ~((vm)(q >= a->lower[i]) & (vm)(q <= a->upper[i]));
    }}
    a->saturated += saturated;  /* whole numbers: the sum of the per-joint counts exactly */
    a->within = (vd)(~outside & (vm)a->within);
    a->after += LANES_BOOL(after);
    a->inside += LANES_BOOL(inside);
}}

/* lane l's numbers into o (NO numbers), its status and the sample it stopped at */
LANES_FN void runs_write(const runs_t* a, int l, casadi_real status, casadi_real at,
                         casadi_real* o)
{{
    int i;
    o[0] = status;
    o[1] = at;
    for (i = 0; i < N; ++i) {{
        o[2 + i] = a->max_e[i][l];
        o[2 + N + i] = a->sum_sq[i][l];
        o[3 + 2 * N + i] = a->tv[i][l];
        o[3 + 3 * N + i] = a->u_min[i][l];
        o[3 + 4 * N + i] = a->u_max[i][l];
        o[5 + 5 * N + i] = a->max_z[i][l];
    }}
    o[2 + 2 * N] = a->inside[l];
    o[3 + 5 * N] = a->saturated[l];
    o[4 + 5 * N] = a->within[l];
    o[5 + 6 * N] = a->after[l];
}}

/* runs runs of count samples at times t; X0: runs x NX, P: runs x NP, S: runs x NS
   (settings), out: runs x NO (reduced metrics). Runs go LANES at a time, one per lane of
   the vectors X, P and row. A lane whose run has stopped (or that has no run) takes a
   copy of a live lane's X and P, and its numbers are not used. */
LANES_FN void batch(long runs, long count, const casadi_real* t, const casadi_real* X0,
                    const casadi_real* P, const casadi_real* S, casadi_real* out)
{{
    vd X[2][NX], Pv[NP], row[NROW], tv = LANES_ZERO;
    const vd* arg[3];
    vd* res[2];
    runs_t acc;
    lanes_trig trig;
    long g, k;
    int j, l;
    lanes_trig_init(&trig);
    arg[1] = &tv;
    arg[2] = Pv;
    res[1] = row;
    for (g = 0; g < runs; g += LANES) {{
        int live[LANES], alive = 0;
        const casadi_real* settings[LANES];
        for (l = 0; l < LANES; ++l) {{
            const long r = g + l < runs ? g + l : g;
            live[l] = g + l < runs;
            alive += live[l];
            settings[l] = S + r * NS;
            for (j = 0; j < NX; ++j) X[0][j][l] = X0[r * NX + j];
            for (j = 0; j < NP; ++j) Pv[j][l] = P[r * NP + j];
        }}
        runs_start(&acc, settings);
        for (k = 0; k < count && alive; ++k) {{
            const int cur = (int)(k & 1);
            int flags;
            for (l = 0; l < LANES; ++l) tv[l] = t[k];
            arg[0] = X[cur];
            res[0] = X[cur ^ 1];
            flags = sample_lanes(arg, res, &trig);
            if (flags) {{
                for (l = 0; l < LANES; ++l) {{
                    if (!live[l] || !(flags & (1 << LANES | 1 << l))) continue;
                    runs_write(&acc, l, flags & 1 << LANES ? 2.0 : 1.0, (casadi_real)k,
                               out + (g + l) * NO);
                    live[l] = 0;
                    --alive;
                }}
            }}
            runs_reduce(&acc, row, tv, k);  /* stopped lanes: numbers never written */
            if (flags && alive) {{  /* stopped lanes follow a live one from here */
                int source = 0;
                while (!live[source]) ++source;
                for (l = 0; l < LANES; ++l) {{
                    if (live[l]) continue;
                    for (j = 0; j < NX; ++j) X[cur ^ 1][j][l] = X[cur ^ 1][j][source];
                    for (j = 0; j < NP; ++j) Pv[j][l] = Pv[j][source];
                }}
            }}
        }}
        for (l = 0; l < LANES; ++l)
            if (live[l]) runs_write(&acc, l, 0.0, -1.0, out + (g + l) * NO);
#ifdef CSO_BATCH_TRACE  /* tests only: every lane's last state X[k & 1] of the group */
        CSO_BATCH_TRACE(g, (const vd*)X[k & 1], live);
#endif
    }}
}}
{entry}
"""

_SIGNATURE = ("(long runs, long count, const double* t, const double* X0, const double* P, "
              "const double* S, double* out)")
_ARGUMENTS = "(runs, count, t, X0, P, S, out)"
_UNUSED = "    (void)runs; (void)count; (void)t; (void)X0; (void)P; (void)S; (void)out;\n"

# The entry of a unit compiled for a CPU feature: 1 when the runs were done, 0 (nothing
# done) where the CPU lacks the feature or the unit is not compiled (not x86-64 with GCC
# or Clang).
_FEATURE_ENTRY_C = f"""
int {{name}}_batch_{{variant}}{_SIGNATURE}
{{{{
    if (!__builtin_cpu_supports("{{feature}}")) return 0;
    batch{_ARGUMENTS};
    return 1;
}}}}
#else
int {{name}}_batch_{{variant}}{_SIGNATURE}
{{{{
{_UNUSED}    return 0;
}}}}
#endif
"""
_STUB_C = f"""
int {{name}}_batch_{{variant}}{_SIGNATURE}
{{{{
{_UNUSED}    return 0;
}}}}
"""
# Lanes per unit: the generic unit (SSE2 on x86-64, or any other CPU) has two doubles to
# a vector register, AVX2 four, AVX-512 eight. The feature units have the target
# attribute of their feature: wider registers and three-operand instructions, no FMA
# (and FP_CONTRACT off), so the same IEEE operations as the generic unit.
FEATURE_UNITS = (("avx512", "avx512f", 8), ("avx2", "avx2", 4))  # variant, feature, lanes
GENERIC_LANES = 2
_GUARD = ("#if defined(__x86_64__) && defined(__GNUC__)\n"
          '#define LANES_FN static __attribute__((unused, target("{feature}")))\n{extra}')
# Per feature unit: C before the prelude. AVX2: the "any lane not 0" of a mask in one
# vptest instead of four extractions and three ORs (runtime/load/lanes.py LANES_ANY), and
# floor in one vroundpd (toward -inf, no inexact exception: libm's floor, every double).
# GCC also schedules the AVX2 unit before register allocation (-fschedule-insns): that
# interleaves the sample's independent chains (the joints, the lanes), at the price of
# spills: 1,142 -> 1,285 instructions per run-sample, 139 -> 150 runs per CPU-second on
# the paper's experiment (bench --lanes, one run); the same operations, so the same bits.
# The generic unit is slower with it (78 -> 76), so it is left out there.
_SCHEDULE = ('#if !defined(__clang__)\n#pragma GCC optimize("schedule-insns")\n#endif\n')
_FEATURE_EXTRA = {"avx2": (_SCHEDULE +
                           "typedef long long lanes_v4di __attribute__((vector_size(32)));\n"
                           "#define LANES_ANY(m) (!__builtin_ia32_ptestz256((lanes_v4di)(m), "
                           "(lanes_v4di)(m)))\n"
                           "#define LANES_FLOOR(x) __builtin_ia32_roundpd256((x), 0x9)\n")}


def _generic_entry(name: str) -> str:
    """The generic unit's entries: its own, and the dispatcher (the widest unit the CPU
    runs, else this one)."""
    declarations = "".join(f"int {name}_batch_{v}{_SIGNATURE};\n" for v, _, _ in FEATURE_UNITS)
    tries = " && ".join(f"!{name}_batch_{v}{_ARGUMENTS}" for v, _, _ in FEATURE_UNITS)
    return (f"\n{declarations}\nint {name}_batch_generic{_SIGNATURE}\n{{\n"
            f"    batch{_ARGUMENTS};\n    return 1;\n}}\n\n"
            f"void {name}_batch{_SIGNATURE}\n{{\n    if ({tries}) batch{_ARGUMENTS};\n}}\n")


def batch_sources(fn, sizes: dict, vectorize: bool = True) -> tuple[dict[str, str], bool]:
    """The C units of the batch loop around ``fn`` (the sample function), by file name,
    and whether they use the vector C of runtime/load/lanes.py (else `LaneError` or not
    ``vectorize``: CasADi's scalar C, one run at a time, and no feature units)."""
    name = fn.name()

    def unit(variant: str, lanes: int, sample: str, guard: str, entry: str) -> str:
        return _UNIT_C.format(name=name, variant=variant, guard=guard, prelude=prelude(lanes),
                              sample=sample, entry=entry, **sizes)

    generic_guard = "#define LANES_FN static __attribute__((unused))\n"
    if vectorize:
        try:
            units = {f"{name}_batch.c": unit(
                "generic", GENERIC_LANES, lanes_function(fn, "sample_lanes", GENERIC_LANES),
                generic_guard, _generic_entry(name))}
            for variant, feature, lanes in FEATURE_UNITS:
                units[f"{name}_batch_{variant}.c"] = unit(
                    variant, lanes, lanes_function(fn, "sample_lanes", lanes),
                    _GUARD.format(feature=feature, extra=_FEATURE_EXTRA.get(variant, "")),
                    _FEATURE_ENTRY_C.format(name=name, variant=variant, feature=feature))
            return units, True
        except LaneError as exc:
            notice(f"batch loop: {exc}; calling CasADi's scalar C instead")
    scalar = _SCALAR_LANES_C.format(name=name, nw=max(fn.sz_w(), 1), niw=max(fn.sz_iw(), 1))
    stubs = "".join(_STUB_C.format(name=name, variant=v) for v, _, _ in FEATURE_UNITS)
    return {f"{name}_batch.c": unit("generic", 1, scalar, generic_guard,
                                    stubs + _generic_entry(name))}, False


class BatchLoop:
    """Closed-loop runs of one structure (robot, plant sample period, sub-steps,
    quantisation, payload terms or not), compiled once (cached by content), many per
    call."""

    def __init__(self, robot, dt: float, substeps: int = 1, quantize: bool = True,
                 payload: bool = True, vectorize: bool = True):
        if compiler() is None:
            raise ArtifactError("the batch closed loop needs a C compiler (set $CC)")
        self.robot = robot
        self.n = n = robot.dof
        self.dt, self.substeps, self.quantize = float(dt), int(substeps), bool(quantize)
        self.payload = bool(payload)
        self.sample = fn = batch_sample_function(robot, self.dt, self.substeps, self.quantize,
                                                 self.payload)
        self.layout = BatchLayout(n, serialized_function(robot, "cso_law_step").numel_in(6),
                                  position_count(robot.manifest))
        self.state_size = fn.numel_in(0)
        self.reduced = _offsets(REDUCED, n)
        self.settings = _offsets(SETTINGS, n)
        self.n_out = sum(size for _, size in self.reduced.values())
        self.n_settings = sum(size for _, size in self.settings.values())
        name = fn.name()
        sources, self.vectorized = batch_sources(
            fn, dict(n=n, nx=self.state_size, np=self.layout.size, ns=self.n_settings,
                     no=self.n_out), vectorize)
        self.compiled = CompiledCasadi(fn, f"{robot.name}_batch", sources)
        self._entries = {}
        for variant in ("auto", "generic") + tuple(v for v, _, _ in FEATURE_UNITS):
            entry = getattr(self.compiled.library,
                            f"{name}_batch" + ("" if variant == "auto" else f"_{variant}"))
            entry.argtypes = (ctypes.c_long, ctypes.c_long) + (ctypes.c_void_p,) * 5
            entry.restype = None if variant == "auto" else ctypes.c_int
            self._entries[variant] = entry
        # the unit "auto" runs: a feature unit reports, on no runs, whether it can run
        self.unit = "scalar" if not self.vectorized else next(
            (v for v, _, _ in FEATURE_UNITS
             if self._entries[v](0, 0, None, None, None, None, None)), "generic")

    def pack_settings(self, settle_time: float, band, lower, upper, voltage_limit):
        """The metric settings S of one run: settle time, error band, joint limits, u_max."""
        return np.concatenate([[settle_time], band, lower, upper, voltage_limit]).astype(float)

    def run(self, X0: np.ndarray, times: np.ndarray, P: np.ndarray, S: np.ndarray,
            threads: int = 1, variant: str = "auto") -> np.ndarray:
        """Reduced metrics (runs, `n_out`) of runs X0[r], P[r], S[r] over ``times``.

        ``threads`` take groups of `GROUP` runs in turn until none is left (runs cost
        different times: a run whose joints stick a lot finds more sin/cos in its memory).
        ``variant``: "auto" (the widest unit the CPU runs: `unit`), or one unit,
        "generic", "avx2" or "avx512" (tests; an `ArtifactError` where it cannot run)."""
        X0, P, S = (np.ascontiguousarray(np.atleast_2d(a), dtype=float) for a in (X0, P, S))
        times = np.ascontiguousarray(times, dtype=float)
        runs = X0.shape[0]
        if (X0.shape != (runs, self.state_size) or P.shape != (runs, self.layout.size)
                or S.shape != (runs, self.n_settings)):
            raise ValueError(f"batch: X0 {X0.shape}, P {P.shape}, S {S.shape}; expected "
                             f"({runs}, {self.state_size}), ({runs}, {self.layout.size}), "
                             f"({runs}, {self.n_settings})")
        if variant not in self._entries:
            raise ValueError(f"batch variant must be one of {', '.join(self._entries)}, "
                             f"got {variant!r}")
        entry = self._entries[variant]
        out = np.empty((runs, self.n_out))
        if runs == 0:
            return out

        def chunk(lo: int, hi: int) -> None:
            done = entry(hi - lo, times.size, times.ctypes.data, X0[lo].ctypes.data,
                         P[lo].ctypes.data, S[lo].ctypes.data, out[lo].ctypes.data)
            if done == 0:
                raise ArtifactError(f"batch: no {variant} unit here (a CPU without it, not "
                                    f"x86-64 with GCC or Clang, or the scalar loop)")

        groups = range(0, runs, GROUP)
        threads = max(1, min(int(threads), len(groups)))
        if threads == 1:
            chunk(0, runs)
            return out
        turns = iter(groups)  # next() of a range iterator is atomic under the GIL

        def worker() -> None:
            for lo in turns:
                chunk(lo, min(lo + GROUP, runs))

        with ThreadPoolExecutor(threads) as pool:
            for future in [pool.submit(worker) for _ in range(threads)]:
                future.result()
        return out

    def unpack(self, row: np.ndarray, duration: float, count: int,
               angle_mask: np.ndarray) -> dict:
        """One run's reduced numbers as metrics, named as `compute_metrics` names them."""
        def part(name):
            lo, size = self.reduced[name]
            return row[lo:lo + size]

        status = int(part("status")[0])
        metrics: dict = {"ok": status == 0}
        if status != 0:
            at = int(part("failed_at")[0])
            metrics["reason"] = (f"non-finite value at sample {at} (t = {at * self.dt:g} s)"
                                 if status == 1 else
                                 f"sample function returned an error at sample {at}")
            return metrics
        after = int(part("after_count")[0])
        metrics.update({
            "units": {"task": ["rad" if a else "m" for a in angle_mask], "input": "V"},
            "tracking_error": {
                "rms": np.sqrt(part("sum_sq_error") / count).tolist(),
                "max_abs_after_settle": (part("max_error_after").tolist() if after
                                         else [None] * self.n),
                "share_all_inside_band": float(part("inside_count")[0] / count),
            },
            "observation_error": {"max_abs_after_settle": (part("max_z_after").tolist()
                                                           if after else [None] * self.n)},
            "input": {"min": part("u_min").tolist(), "max": part("u_max").tolist(),
                      "saturation_count": int(part("saturation_count")[0]),
                      "total_variation_per_second": (part("tv_sum") / duration).tolist()},
            "joints": {"inside_limits": bool(part("inside_limits")[0])},
        })
        return metrics


_LOOPS: dict[tuple, BatchLoop] = {}
_LOCK = threading.Lock()
#: (robot, sample period, payload terms) -> BatchLoops this process built (tests: a Dask
#: worker builds each structure once, however many tasks it serves)
BUILT: Counter = Counter()


def batch_loop(robot, dt: float, substeps: int = 1, quantize: bool = True,
               payload: bool = True, vectorize: bool = True) -> BatchLoop:
    """`BatchLoop`, built once per process for a structure (the library cached by content)."""
    key = (robot.artifacts.content, float(dt), int(substeps), bool(quantize), bool(payload),
           bool(vectorize))
    with _LOCK:
        if key not in _LOOPS:
            _LOOPS[key] = BatchLoop(robot, dt, substeps, quantize, payload, vectorize)
            BUILT[robot.name, float(dt), bool(payload)] += 1
        return _LOOPS[key]
