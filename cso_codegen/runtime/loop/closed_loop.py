"""The experiment's closed loop as one generated function, iterated in compiled code.

One sample k of the loop of `run_experiment` (experiment.py),

    q_m,k = Q(q_k)                         encoder: nearest count, ties to even (np.rint)
    x_d, ẋ_d, ẍ_d = quintic(t_k)           trajectory.py's arithmetic, operation for operation
    τ_k, c_{k+1}, x, z, … = cso_law_step(q_m,k, t_k, c_k, x_d, ẋ_d, ẍ_d, gains, T)
    [q; q̇]_{k+1}, torques = plant sample([q; q̇]_k, τ_k, p)       Plant.graph (plant.py)

is one CasADi SX Function of (X = [q; q̇; c], t, P) (c: the controller state). It is made
of the robot's serialized ``cso_law_step`` (generated/<robot>/functions.casadi: the
model-free law exactly as the C controller has it, fed with the measured q only) and the
plant's own sample graph, both inlined. CasADi's CodeGenerator writes it as C. A
20-line C loop (``<robot>_closed_loop_sample_run``) calls it once per sample. Both are
compiled into one library, once, cached by content (runtime/load/compiled.py). One ctypes
call then runs the whole experiment. The constant parameters P (gains, T, the plant's
p, the encoder resolution, the trajectory) are an input, so one build serves any gains,
trajectory, friction level or duration. The structure is compiled in: robot,
sub-steps, the plant's sample period, quantisation on or off.

Why a C loop and not ``Function.fold``/``mapaccum``: CasADi builds those as a tower of
nested 10-sample blocks. Every level copies the accumulator and the outputs of its
block, and the work vector holds 10 × 10 × … of them (15 MB for 16,001 samples). On
the paper's experiment that costs ~35 % over the loop's arithmetic. Without a
compiler, the "vm" backend folds the same sample function and CasADi's virtual
machine evaluates it.

Same numbers as the Python loop: every operation is one the Python loop's compiled
functions perform, in the same order, with the same compiler flags. So on one machine
the series agree to the last bit (tests/test_closed_loop.py). Q(q) is written with
floor and copysign and equals np.rint for every double, ties to even and the sign of
zero included.

Observer variants only (either x̂(0), with or without s_d). The backward-difference
baseline is numpy (control_observer.py) and stays on the Python loop.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..experiment.definition import Experiment, Variant
from ..experiment.gains import Gains
from ..experiment.trajectory import QuinticTrajectory, quintic
from ..load.artifacts import ArtifactError
from ..load.compiled import CompiledCasadi, compiler
from .plant import Plant, encoder_reading, serialized_function
from .plant_division import literal
from .run import ExperimentResult, experiment_result, run_defaults, setup_run

BACKENDS = ("auto", "compiled", "vm")
# The outputs of a sample, in order: n numbers each, except the scalar conditioning.
OUTPUTS = ("q", "qd", "q_measured", "u", "x_measured", "z", "xhat_dot", "s", "s1",
           "conditioning", "tau_joint", "tau_friction", "x_d", "xd_dot", "xd_ddot")

_LOOPS: dict[tuple, ClosedLoop] = {}


def quintic_reference(t, start, delta, t_final, t_final_sq):
    """(x_d, ẋ_d, ẍ_d) at t: `QuinticTrajectory.sample` in CasADi, the same `quintic`."""
    return quintic(ca.fmin(ca.fmax(t / t_final, 0.0), 1.0), start, delta, t_final,
                   t_final_sq)


@dataclass(frozen=True)
class ParameterLayout:
    """The constant input P of a sample: names and sizes of its blocks, in order."""

    n: int
    n_gains: int

    @property
    def blocks(self) -> tuple[tuple[str, int], ...]:
        n = self.n
        return (("gains", self.n_gains), ("T", 1), ("plant", 3 * n), ("resolution", n),
                ("start", n), ("delta", n), ("t_final", 1), ("t_final_sq", 1))

    @property
    def size(self) -> int:
        return sum(size for _, size in self.blocks)

    def split(self, P):
        """The blocks of a parameter vector P, by name (views, no copies)."""
        out, offset = {}, 0
        for name, size in self.blocks:
            out[name] = P[offset:offset + size]
            offset += size
        return out

    def pack(self, **values) -> np.ndarray:
        """The parameter vector of named blocks, each checked against its size."""
        parts = []
        for name, size in self.blocks:
            part = np.atleast_1d(np.asarray(values[name], dtype=float)).ravel()
            if part.size != size:
                raise ValueError(f"closed loop parameter {name}: {part.size} numbers, "
                                 f"expected {size}")
            parts.append(part)
        return np.concatenate(parts)


def controller_sample(cso_law_step: ca.Function, X, t, p: dict, n: int, quantize: bool):
    """The controller's half of one sample on symbols X = [q; q̇; state], t and the P
    blocks ``p``: (q_m, (x_d, ẋ_d, ẍ_d), the outputs of ``cso_law_step``)."""
    q, state = X[:n], X[2 * n:]
    q_measured = encoder_reading(q, p["resolution"]) if quantize else q
    references = quintic_reference(t, p["start"], p["delta"], p["t_final"], p["t_final_sq"])
    return q_measured, references, cso_law_step(q_measured, t, state, *references,
                                                p["gains"], p["T"])


def sample_function(robot, plant: Plant) -> ca.Function:
    """The SX Function of one sample: (X = [q; q̇; state], t, P) -> (X⁺, outputs)."""
    n = robot.dof
    cso_law_step = serialized_function(robot, "cso_law_step")
    graph = plant.graph
    layout = ParameterLayout(n, cso_law_step.numel_in(6))
    n_state = cso_law_step.numel_in(2)
    X = ca.SX.sym("X", 2 * n + n_state)
    t = ca.SX.sym("t")
    P = ca.SX.sym("P", layout.size)
    q, qd = X[:n], X[n:2 * n]
    p = layout.split(P)
    q_measured, (x_d, xd_dot, xd_ddot), law = controller_sample(cso_law_step, X, t, p, n,
                                                                plant.quantize)
    tau, state_next, x, z, xhat_dot, s, s1, conditioning = law
    with literal():  # the plant's a·(1/d) kept (plant_division.py)
        x_next, torques = graph(ca.vertcat(q, qd), tau, p["plant"])
        outputs = ca.vertcat(q, qd, q_measured, tau, x, z, xhat_dot, s, s1, conditioning,
                             torques, x_d, xd_dot, xd_ddot)
        return ca.Function(f"{robot.name}_closed_loop_sample", [X, t, P],
                           [ca.vertcat(x_next, state_next), outputs], ["X", "t", "P"],
                           ["X_next", "outputs"], {"cse": True})


# The loop around the generated sample function, compiled into the same library.
_LOOP_C = """\
/* {name}_run: the closed loop over `count` samples (cso_codegen/runtime/loop/closed_loop.py). */
#include <string.h>

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w,
           int mem);

/* X: state at t[0] in, at t[count] out; t: count sample times; P: parameters;
   outputs: count rows of {width}. Returns the first nonzero status of a sample, else 0. */
int {name}_run(long count, casadi_real* X, const casadi_real* t, const casadi_real* P,
               casadi_real* outputs)
{{
    casadi_real X_next[{nx}];
    casadi_real w[{nw}];
    casadi_int iw[{niw}];
    const casadi_real* arg[{narg}];
    casadi_real* res[{nres}];
    long k;
    for (k = 0; k < count; ++k) {{
        int status;
        arg[0] = X;
        arg[1] = t + k;
        arg[2] = P;
        res[0] = X_next;
        res[1] = outputs + k * {width};
        status = {name}(arg, res, iw, w, 0);
        if (status != 0) {{
            return status;
        }}
        memcpy(X, X_next, sizeof X_next);
    }}
    return 0;
}}
"""


class ClosedLoop:
    """The closed loop as a function of (X0, t_0 … t_{N−1}, P) for any N.

    ``backend``: "compiled" (the sample function as CasADi's C plus a C loop over the
    samples, compiled once and cached), "vm" (the sample function folded over the
    samples by CasADi and evaluated by its virtual machine: no compiler needed, same
    numbers, much slower) or "auto" (compiled when a C compiler is there).
    """

    def __init__(self, robot, plant: Plant, backend: str = "auto"):
        if backend not in BACKENDS:
            raise ValueError(f"closed loop backend must be one of {', '.join(BACKENDS)}, "
                             f"got {backend!r}")
        if backend == "auto":
            backend = "compiled" if compiler() is not None else "vm"
        self.backend = backend
        self.n = n = robot.dof
        self.sample = fn = sample_function(robot, plant)
        self.layout = ParameterLayout(n, serialized_function(robot, "cso_law_step").numel_in(6))
        self.state_size = fn.numel_in(0)
        self.width = fn.numel_out(1)
        self._run = None
        if backend == "compiled":
            name = fn.name()
            loop = _LOOP_C.format(name=name, width=self.width, nx=self.state_size,
                                  nw=max(fn.sz_w(), 1), niw=max(fn.sz_iw(), 1),
                                  narg=fn.sz_arg(), nres=fn.sz_res())
            self.compiled = CompiledCasadi(fn, f"{robot.name}_closed_loop",
                                           {f"{name}_run.c": loop})
            self._run = getattr(self.compiled.library, f"{name}_run")
            self._run.argtypes = (ctypes.c_long,) + (ctypes.c_void_p,) * 4
            self._run.restype = ctypes.c_int

    def __call__(self, X0: np.ndarray, times: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Outputs (len(times), width): one row per sample, columns as `OUTPUTS`."""
        times = np.ascontiguousarray(times, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        X = np.array(X0, dtype=float)
        if X.shape != (self.state_size,) or P.shape != (self.layout.size,):
            raise ValueError(f"closed loop: X0 needs {self.state_size} numbers and P "
                             f"{self.layout.size}, got {X.shape} and {P.shape}")
        count = times.size
        if self._run is None:
            return self._virtual_machine(X, times, P)
        out = np.empty((count, self.width))
        status = self._run(count, X.ctypes.data, times.ctypes.data, P.ctypes.data,
                           out.ctypes.data)
        if status != 0:
            raise ArtifactError(f"{self.sample.name()}_run returned {status}")
        return out

    def _virtual_machine(self, X: np.ndarray, times: np.ndarray, P: np.ndarray):
        # fold maps every input it does not accumulate: P rides in the accumulator.
        m = self.state_size
        Xa = ca.MX.sym("Xa", m + P.size)
        t = ca.MX.sym("t")
        X_next, outputs = self.sample(Xa[:m], t, Xa[m:])
        step = ca.Function("closed_loop_vm_step", [Xa, t],
                           [ca.vertcat(X_next, Xa[m:]), outputs])
        _, out = step.fold(times.size)(np.concatenate([X, P]), times.reshape(1, -1))
        return np.asarray(out).T.copy()


def closed_loop(robot, plant: Plant, backend: str = "auto") -> ClosedLoop:
    """`ClosedLoop`, built (and compiled) once per process for a structure."""
    key = (robot.artifacts.content, plant.graph.serialize(), plant.quantize, backend)
    if key not in _LOOPS:
        _LOOPS[key] = ClosedLoop(robot, plant, backend)
    return _LOOPS[key]


def _split_outputs(rows: np.ndarray, n: int) -> dict[str, np.ndarray]:
    series, offset = {}, 0
    for name in OUTPUTS:
        if name == "conditioning":
            series[name] = rows[:, offset].copy()
            offset += 1
        else:
            series[name] = rows[:, offset:offset + n].copy()
            offset += n
    return series


@dataclass(frozen=True)
class ClosedLoopRun:
    """Everything one run needs: the loop and its inputs; ``loop(X0, t, P)`` runs it."""

    experiment: Experiment
    variant: Variant
    robot: object
    plant: Plant
    loop: ClosedLoop
    X0: np.ndarray
    t: np.ndarray
    P: np.ndarray


def prepare_closed_loop(experiment: Experiment | None = None, variant: Variant | None = None,
                        *, robot=None, gains: Gains | None = None, plant: Plant | None = None,
                        backend: str = "auto") -> ClosedLoopRun:
    """Set a run up with `setup_run`, as `run_experiment` does (q(0) by Newton, plant at
    rest, controller reset on the first measurement), and build (or fetch) the loop."""
    experiment, variant = run_defaults(experiment, variant)
    if variant.controller != "observer":
        raise ValueError(f"variant {variant.name}: the compiled closed loop runs the "
                         f"observer only; run the {variant.controller} baseline with "
                         f"run_experiment")
    setup = setup_run(experiment, variant, robot=robot, gains=gains, plant=plant,
                      plant_backend="vm")
    robot, plant, controller = setup.robot, setup.plant, setup.controller
    trajectory: QuinticTrajectory = experiment.trajectory
    start = np.asarray(trajectory.start)
    loop = closed_loop(robot, plant, backend)
    P = loop.layout.pack(gains=controller.gain_vector, T=controller.dt,
                         plant=plant.parameters, resolution=plant.resolution, start=start,
                         delta=np.asarray(trajectory.goal) - start,
                         t_final=trajectory.t_final, t_final_sq=trajectory.t_final**2)
    return ClosedLoopRun(experiment, variant, robot, plant, loop,
                         X0=np.concatenate([plant.q, plant.qd, controller.state]),
                         t=np.arange(experiment.samples + 1) * experiment.sample_period,
                         P=P)


def run_closed_loop(experiment: Experiment | None = None, variant: Variant | None = None, *,
                    robot=None, gains: Gains | None = None, plant: Plant | None = None,
                    backend: str = "auto") -> ExperimentResult:
    """`run_experiment` with the whole loop in one compiled call: same series, same metrics.

    ``plant`` gives the plant settings (sub-steps, Coulomb, friction levels, quantisation);
    its own sample map is not used. Observer variants only.
    """
    run = prepare_closed_loop(experiment, variant, robot=robot, gains=gains, plant=plant,
                              backend=backend)
    series = _split_outputs(run.loop(run.X0, run.t, run.P), run.robot.dof)
    # The Python loop does not step the plant after the last sample: its torques stay.
    series["tau_joint"][-1] = series["tau_joint"][-2]
    series["tau_friction"][-1] = series["tau_friction"][-2]
    references = (series.pop("x_d"), series.pop("xd_dot"), series.pop("xd_ddot"))
    return experiment_result(run.experiment, run.variant, run.robot, run.plant, series, run.t,
                             references)
