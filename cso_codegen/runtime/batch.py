"""Many closed-loop runs per call: a batch of runs iterated in compiled code, metrics reduced
in C, split across threads.

Each run is the loop of runtime/closed_loop.py (encoder, quintic x_d, the model-free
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
`compute_metrics` (experiment.py). The row is never stored. A sample with a non-finite
value stops its run: ``status`` 1 and the sample index, reported, never averaged in.
The batch entry point loops over the runs. Python threads split a batch, since ctypes
releases the GIL during the call, so two threads use two cores.
"""

from __future__ import annotations

import ctypes
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .artifacts import ArtifactError
from .closed_loop import ParameterLayout, controller_sample
from .compiled import CompiledCasadi, compiler
from .plant import sample_expressions, serialized_function

FRICTION_SWEEPS = 12  # as Plant's default


@dataclass(frozen=True)
class BatchLayout(ParameterLayout):
    """`ParameterLayout` plus the perturbed plant's blocks (k: position coordinates)."""

    k: int = 0

    @property
    def blocks(self) -> tuple[tuple[str, int], ...]:
        return super().blocks + (("payload", 1), ("viscous_delta", self.n),
                                 ("gravity", self.k))


def position_count(manifest: dict) -> int:
    """How many leading task coordinates are positions (unit m) in x = f(q)."""
    for entry in manifest["functions"]:
        if entry["name"] == "fk":
            units = [u.strip() for u in entry["outputs"][0]["unit"].strip("[]").split(",")]
            count = 0
            while count < len(units) and units[count] == "m":
                count += 1
            return count
    raise ArtifactError(f"{manifest.get('robot')}: the manifest has no fk function")


def perturbed_dynamics(robot, k: int, payload, viscous_delta, gravity,
                       with_payload: bool = True):
    """(forward_dynamics(q, q̇, τ), inertia(q)) of the plant with a point payload at the
    tool and extra viscous friction (module docstring); SX in, SX out. Without
    ``with_payload`` the payload terms are left out of the graph (the same numbers as
    m = 0, 20–30 % less work)."""
    n = robot.dof
    fd = serialized_function(robot, "forward_dynamics")
    inertia = serialized_function(robot, "inertia")
    jacobian = serialized_function(robot, "jacobian")
    jacobian_dot = serialized_function(robot, "jacobian_dot")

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
    fk = serialized_function(robot, "fk")
    k = position_count(robot.manifest)
    layout = BatchLayout(n, cso_law_step.numel_in(6), k)
    n_state = cso_law_step.numel_in(2)
    X = ca.SX.sym("X", 2 * n + n_state)
    t = ca.SX.sym("t")
    P = ca.SX.sym("P", layout.size)
    q, qd = X[:n], X[n:2 * n]
    p = layout.split(P)
    _, (x_d, _, _), (tau, state_next, _x, z, *_) = controller_sample(cso_law_step, X, t, p,
                                                                     n, quantize)
    forward_dynamics, inertia = perturbed_dynamics(robot, k, p["payload"],
                                                   p["viscous_delta"], p["gravity"], payload)
    x_next, _ = sample_expressions(forward_dynamics, inertia, ca.vertcat(q, qd), tau,
                                   p["plant"], dt, substeps, FRICTION_SWEEPS)
    row = ca.vertcat(fk(q) - x_d, tau, q, z)
    name = f"{robot.name}_batch_sample" + ("" if payload else "_no_payload")
    return ca.Function(name, [X, t, P],
                       [ca.vertcat(x_next, state_next), row], ["X", "t", "P"],
                       ["X_next", "row"], {"cse": True})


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


_BATCH_C = """\
/* {name}_batch: closed-loop runs with metrics reduced per run (runtime/batch.py). */
#include <math.h>
#include <string.h>

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
           int mem);

#define N {n}
#define NX {nx}
#define NP {np}
#define NS {ns}
#define NO {no}

/* runs runs of count samples at times t; X0: runs x NX, P: runs x NP, S: runs x NS
   (settings), out: runs x NO (reduced metrics, layout REDUCED of batch.py). */
void {name}_batch(long runs, long count, const casadi_real* t, const casadi_real* X0,
                  const casadi_real* P, const casadi_real* S, casadi_real* out)
{{
    casadi_real X[NX], X_next[NX], row[4 * N], u_prev[N];
    casadi_real w[{nw}];
    casadi_int iw[{niw}];
    const casadi_real* arg[{narg}];
    casadi_real* res[{nres}];
    long r, k;
    int i;
    for (r = 0; r < runs; ++r) {{
        const casadi_real* s = S + r * NS;
        const casadi_real settle = s[0];
        const casadi_real* band = s + 1;
        const casadi_real* lower = s + 1 + N;
        const casadi_real* upper = s + 1 + 2 * N;
        const casadi_real* limit = s + 1 + 3 * N;
        casadi_real* o = out + r * NO;
        casadi_real* max_e = o + 2;
        casadi_real* sum_sq = o + 2 + N;
        casadi_real* tv = o + 3 + 2 * N;
        casadi_real* u_min = o + 3 + 3 * N;
        casadi_real* u_max = o + 3 + 4 * N;
        casadi_real* max_z = o + 5 + 5 * N;
        memset(o, 0, sizeof(casadi_real) * NO);
        o[1] = -1.0;
        o[4 + 5 * N] = 1.0;
        for (i = 0; i < N; ++i) {{
            u_min[i] = INFINITY;
            u_max[i] = -INFINITY;
        }}
        memcpy(X, X0 + r * NX, sizeof X);
        for (k = 0; k < count; ++k) {{
            int status, inside = 1, finite = 1;
            arg[0] = X;
            arg[1] = t + k;
            arg[2] = P + r * NP;
            res[0] = X_next;
            res[1] = row;
            status = {name}(arg, res, iw, w, 0);
            if (status != 0) {{
                o[0] = 2.0;
                o[1] = (casadi_real)k;
                break;
            }}
            for (i = 0; i < 4 * N; ++i) finite = finite && isfinite(row[i]);
            for (i = 0; i < NX; ++i) finite = finite && isfinite(X_next[i]);
            if (!finite) {{
                o[0] = 1.0;
                o[1] = (casadi_real)k;
                break;
            }}
            for (i = 0; i < N; ++i) {{
                const casadi_real e = row[i], u = row[N + i], q = row[2 * N + i];
                const casadi_real z = row[3 * N + i];
                sum_sq[i] += e * e;
                if (!(fabs(e) < band[i])) inside = 0;
                if (t[k] >= settle) {{
                    if (fabs(e) > max_e[i]) max_e[i] = fabs(e);
                    if (fabs(z) > max_z[i]) max_z[i] = fabs(z);
                }}
                if (k > 0) tv[i] += fabs(u - u_prev[i]);
                u_prev[i] = u;
                if (u < u_min[i]) u_min[i] = u;
                if (u > u_max[i]) u_max[i] = u;
                if (fabs(u) > limit[i]) o[3 + 5 * N] += 1.0;
                if (!(q >= lower[i] && q <= upper[i])) o[4 + 5 * N] = 0.0;
            }}
            if (t[k] >= settle) o[5 + 6 * N] += 1.0;
            o[2 + 2 * N] += inside;
            memcpy(X, X_next, sizeof X);
        }}
    }}
}}
"""


class BatchLoop:
    """Closed-loop runs of one structure (robot, plant sample period, sub-steps,
    quantisation, payload terms or not), compiled once (cached by content), many per
    call."""

    def __init__(self, robot, dt: float, substeps: int = 1, quantize: bool = True,
                 payload: bool = True):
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
        source = _BATCH_C.format(name=name, n=n, nx=self.state_size, np=self.layout.size,
                                 ns=self.n_settings, no=self.n_out, nw=max(fn.sz_w(), 1),
                                 niw=max(fn.sz_iw(), 1), narg=fn.sz_arg(), nres=fn.sz_res())
        self.compiled = CompiledCasadi(fn, f"{robot.name}_batch", {f"{name}_batch.c": source})
        self._batch = getattr(self.compiled.library, f"{name}_batch")
        self._batch.argtypes = (ctypes.c_long, ctypes.c_long) + (ctypes.c_void_p,) * 5
        self._batch.restype = None

    def pack_settings(self, settle_time: float, band, lower, upper, voltage_limit):
        return np.concatenate([[settle_time], band, lower, upper, voltage_limit]).astype(float)

    def run(self, X0: np.ndarray, times: np.ndarray, P: np.ndarray, S: np.ndarray,
            threads: int = 1) -> np.ndarray:
        """Reduced metrics (runs, `n_out`) of runs X0[r], P[r], S[r] over ``times``."""
        X0, P, S = (np.ascontiguousarray(np.atleast_2d(a), dtype=float) for a in (X0, P, S))
        times = np.ascontiguousarray(times, dtype=float)
        runs = X0.shape[0]
        if (X0.shape != (runs, self.state_size) or P.shape != (runs, self.layout.size)
                or S.shape != (runs, self.n_settings)):
            raise ValueError(f"batch: X0 {X0.shape}, P {P.shape}, S {S.shape}; expected "
                             f"({runs}, {self.state_size}), ({runs}, {self.layout.size}), "
                             f"({runs}, {self.n_settings})")
        out = np.empty((runs, self.n_out))
        threads = max(1, min(int(threads), runs))
        bounds = np.linspace(0, runs, threads + 1).astype(int)

        def chunk(lo: int, hi: int) -> None:
            if hi > lo:
                self._batch(hi - lo, times.size, times.ctypes.data, X0[lo].ctypes.data,
                            P[lo].ctypes.data, S[lo].ctypes.data, out[lo].ctypes.data)

        if threads == 1:
            chunk(0, runs)
        else:
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(chunk, bounds[:-1], bounds[1:]))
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


def batch_loop(robot, dt: float, substeps: int = 1, quantize: bool = True,
               payload: bool = True) -> BatchLoop:
    """`BatchLoop`, built once per process for a structure (the library cached by content)."""
    key = (robot.artifacts.content, float(dt), int(substeps), bool(quantize), bool(payload))
    with _LOCK:
        if key not in _LOOPS:
            _LOOPS[key] = BatchLoop(robot, dt, substeps, quantize, payload)
        return _LOOPS[key]
