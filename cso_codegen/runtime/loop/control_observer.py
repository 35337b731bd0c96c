"""The control-observer of the paper, sample by sample, and the baseline it improves on.

`ControlObserver` is a thin stateful layer over the generated, model-free
``cso_law_init``/``cso_law_step`` (eqs. (5)–(18), forward Euler at the sample period ``dt``; see
``cso_codegen/codegen/law.py`` for the discretisation): it owns the controller state
[x̂, x̂˙_o, σ, s(0)] and keeps the last diagnostics (x, z, x̂˙, s, s_1, conditioning).

`BackwardDifferenceController` is the paper's motivation: the same law (10)–(18) fed by a
backward-difference velocity instead of the observer (x̂ = x, x̂˙ = (x_k − x_{k−1})/T,
z = 0), computed here in numpy from x = f(q) and J⁻¹(q) only.

Both take only measured joint positions q and the reference (x_d, ẋ_d, ẍ_d); neither sees
the dynamic model. Both can run "without s_d" (s(0) forced to 0, so s_d ≡ 0, eq. (13)).

`ControlObserver` guards like the C API: a non-finite q, reference, t or gain, a result
that is not finite, or a conditioning of J(q) below ``min_conditioning`` raises
`ControlObserverError` naming it, and leaves the state as it was.
"""

from __future__ import annotations

import math

import numpy as np

from ..experiment.gains import Gains, GainsError

MIN_CONDITIONING = 1e-6  # default: refuse J(q) singular to working precision


class ControlObserverError(ValueError):
    """A step or init refused: names the input or result that broke the rule."""


def _first_bad(where: str, named) -> None:
    """Raise naming the first non-finite entry of ``named`` ((name, array) pairs)."""
    for name, value in named:
        a = np.asarray(value, dtype=float).ravel()
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            i = int(bad[0])
            label = name if a.size == 1 else f"{name}[{i}]"
            raise ControlObserverError(f"{where}: {label} is {float(a[i])!r}; it must be "
                                       f"finite")


def initial_state(init, q0, reference_at_0, gain_vector: np.ndarray, start_code: float,
                  where: str = "ControlObserver.reset") -> np.ndarray:
    """The law's state at t = 0 from ``init`` (the generated ``cso_law_init``), the first
    measurement q0, (x_d(0), ẋ_d(0), …), the gains and the observer start's code; every
    input and the result checked finite."""
    x_d0, xd_dot0 = reference_at_0[0], reference_at_0[1]
    _first_bad(where, [("q0", q0), ("x_d(0)", x_d0), ("xd_dot(0)", xd_dot0),
                       ("gains", gain_vector)])
    state = np.asarray(init(q0, x_d0, xd_dot0, gain_vector, start_code), dtype=float).ravel()
    _first_bad(f"{where} (result)", [("state", state)])
    return state


def observer_start_code(robot, observer_start: str) -> float:
    """The generated law's code of an x̂(0) reading (`ControlObserver`), or ValueError."""
    codes = robot.manifest["controller"]["observer_start"]
    if observer_start not in codes:
        raise ValueError(f"observer_start must be one of {', '.join(sorted(codes))}, got "
                         f"{observer_start!r}")
    return float(codes[observer_start])


def gain_vector(robot, gains: Gains | np.ndarray) -> np.ndarray:
    """The gains as the generated law's vector (a copy), checked against its layout."""
    n = robot.dof
    layout = robot.manifest["controller"]["gain_layout"]
    if isinstance(gains, Gains):
        return gains.vector(n, layout)
    vec = np.asarray(gains, dtype=float).ravel()
    size = max(e["offset"] + e["size"] for e in layout)
    if vec.shape != (size,):
        raise GainsError(f"gain vector: has {vec.size} entries, the layout of {robot.name} "
                         f"needs {size} (5n + 3)")
    return vec.copy()


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"sample period dt must be a positive number of seconds, got {dt!r}")
    return dt


class ControlObserver:
    """Cartesian control-observer (5)–(18) on the generated ``cso_law_step``.

    ``observer_start`` is the reading of x̂(0) (docs/EQUATIONS.md, "Readings the paper leaves
    open"): ``"desired"`` starts the observer at x_d(0) (s(0) = 0, s_d ≡ 0, the initial
    error shows up as observation error), ``"measured"`` at x(0) (z(0) = 0,
    s(0) = Λ_x (x(0) − x_d(0))). Both start with x̂˙(0) = 0 and σ(0) = 0.
    ``with_sd=False`` forces s(0) = 0, i.e. the law without s_d.
    """

    def __init__(self, robot, gains: Gains | np.ndarray, dt: float = 1e-3,
                 observer_start: str = "desired", with_sd: bool = True,
                 min_conditioning: float = MIN_CONDITIONING):
        controller = robot.manifest["controller"]
        self._start_code = observer_start_code(robot, observer_start)
        self.robot = robot
        self.n = robot.dof
        self.gains = gains
        self.gain_vector = gain_vector(robot, gains)
        _first_bad("ControlObserver", [("gains", self.gain_vector)])
        self.dt = _check_dt(dt)
        if not (math.isfinite(min_conditioning) and 0.0 <= min_conditioning < 1.0):
            raise ValueError(f"min_conditioning must be in [0, 1), got {min_conditioning!r}")
        self.min_conditioning = float(min_conditioning)
        self.observer_start = observer_start
        self.with_sd = bool(with_sd)
        layout = controller["state_layout"]
        n = self.n
        self._blocks = {name: slice(i * n, (i + 1) * n) for i, name in enumerate(layout)}
        self._init = robot.cso_law_init
        self._step = robot.cso_law_step
        # Compiled backend: buffers of our own. The gains and T are written into them at
        # reset(); a step fills only q, t, the state and the reference, and reads one copy
        # of the outputs, which the diagnostics are views into.
        bind = getattr(self._step, "bind", None)
        self._binding = bind() if bind is not None else None
        # sums of the buffers for the finiteness guards, as one dot product with ones each
        # (a NaN or an infinity reaches the sum; half the cost of ndarray.sum here)
        self._ones_in = self._ones_out = None
        if self._binding is not None:
            self._ones_in = np.ones(self._binding.input.size)
            self._ones_out = np.ones(self._binding.output.size)
        self.state: np.ndarray | None = None
        self._clear_diagnostics()

    # cso_law_step's outputs, in order; the ones after tau and state are diagnostics.
    _OUTPUTS = ("tau", "state", "x", "z", "xhat_dot", "s", "s1", "conditioning")
    _DIAGNOSTICS = _OUTPUTS[2:7]

    def _clear_diagnostics(self) -> None:
        nan = np.full(self.n, np.nan)
        self._diagnostics = {name: nan.copy() for name in self._DIAGNOSTICS}
        self._diagnostics["conditioning"] = np.nan
        self._out = None

    def _diagnostic(self, name: str):
        if self._out is not None:  # compiled: a view into the last step's outputs
            piece = self._out[self._binding.output_slices[self._OUTPUTS.index(name)]]
            return float(piece[0]) if name == "conditioning" else piece
        return self._diagnostics[name]

    # The last step's diagnostics (NaN before the first step): x = f(q), z = x − x̂,
    # x̂˙, s, s_1 and the conditioning of J(q).
    x = property(lambda self: self._diagnostic("x"))
    z = property(lambda self: self._diagnostic("z"))
    xhat_dot = property(lambda self: self._diagnostic("xhat_dot"))
    s = property(lambda self: self._diagnostic("s"))
    s1 = property(lambda self: self._diagnostic("s1"))
    conditioning = property(lambda self: self._diagnostic("conditioning"))

    def reset(self, q0, reference_at_0) -> None:
        """Initial state from the first measurement q0 and (x_d(0), ẋ_d(0), …).

        The gains and the sample period in force are the ones at the last reset.
        """
        self.state = initial_state(self._init, q0, reference_at_0, self.gain_vector,
                                   self._start_code)
        if not self.with_sd:
            self.state[self._blocks["s0"]] = 0.0
        if self._binding is not None:
            inputs = self._binding.inputs
            inputs[6][...] = self.gain_vector
            inputs[7][...] = self.dt
        self._gains_at_reset = self.gain_vector.copy()
        self._clear_diagnostics()

    def step(self, t: float, q, reference) -> np.ndarray:
        """τ at sample time t from measured q and (x_d, ẋ_d, ẍ_d); advances the state."""
        if self.state is None:
            raise RuntimeError("ControlObserver.step before reset()")
        x_d, xd_dot, xd_ddot = reference
        binding = self._binding
        if binding is None:
            inputs = [np.asarray(a, dtype=float) for a in (q, x_d, xd_dot, xd_ddot)]
            if not math.isfinite(sum(float(a.sum()) for a in inputs) + t):
                self._refuse_inputs(t, q, x_d, xd_dot, xd_ddot)
            out = self._step(q, t, self.state, x_d, xd_dot, xd_ddot, self._gains_at_reset,
                             self.dt)
            flat = np.concatenate([np.ravel(o) for o in out])
            self._check_result(t, q, lambda: [np.ravel(o) for o in out],
                               float(out[7][0]), float(flat.sum()))
            tau, self.state = out[0], out[1]
            self._diagnostics.update(zip(self._DIAGNOSTICS, out[2:7]))
            self._diagnostics["conditioning"] = float(out[7][0])
            return tau
        q_in, t_in, state_in, xd_in, xdd_in, xddd_in = binding.inputs[:6]
        q_in[...] = q
        t_in[0] = t
        state_in[...] = self.state
        xd_in[...] = x_d
        xdd_in[...] = xd_dot
        xddd_in[...] = xd_ddot
        if not math.isfinite(self._ones_in.dot(binding.input)):
            self._refuse_inputs(t, q, x_d, xd_dot, xd_ddot)
        binding.call()
        out = binding.output.copy()  # one fresh array; results are views
        slices = binding.output_slices
        self._check_result(t, q, lambda: [out[sl] for sl in slices],
                           float(out[slices[7]][0]), self._ones_out.dot(out))
        self._out = out
        self.state = out[slices[1]]
        return out[slices[0]]

    def _refuse_inputs(self, t, q, x_d, xd_dot, xd_ddot) -> None:
        """Raise naming the non-finite input (a sum can overflow: then none is)."""
        _first_bad(f"ControlObserver.step at t = {t!r} s",
                   [("t", t), ("q", q), ("x_d", x_d), ("xd_dot", xd_dot),
                    ("xd_ddot", xd_ddot)])

    def _check_result(self, t, q, parts, conditioning: float, total: float) -> None:
        """Refuse a singular J or a non-finite result (``total``: the sum of all outputs);
        ``parts()`` gives the named outputs, only when one has to be named (the step's hot
        path never calls it)."""
        if not (conditioning >= self.min_conditioning and conditioning > 0.0):
            raise ControlObserverError(
                f"ControlObserver.step at t = {t:.6g} s: J(q) is singular or too close to "
                f"it (conditioning {conditioning:.4g}, below {self.min_conditioning:g}) at "
                f"q = {np.round(np.asarray(q, dtype=float), 6).tolist()} (Assumption 1)")
        if not math.isfinite(total):
            _first_bad(f"ControlObserver.step at t = {t:.6g} s (result, from finite inputs: "
                       f"a gain or the state out of range)", zip(self._OUTPUTS, parts()))

    def block(self, name: str) -> np.ndarray:
        """One block of the state to be used at the next sample: xhat, xhat_dot_o, sigma, s0."""
        return self.state[self._blocks[name]]


class BackwardDifferenceController:
    """The law (10)–(18) with x̂ = x, x̂˙ = (x_k − x_{k−1})/T and z = 0 (no observer).

    x̂˙ at the first sample is 0 (x_{−1} = x_0), matching the observer's x̂˙(0) = 0, and
    s(0) = −ẋ_d(0) + Λ_x (x(0) − x_d(0)); σ integrates (16) by forward Euler, like the
    generated law.
    """

    def __init__(self, robot, gains: Gains | np.ndarray, dt: float = 1e-3,
                 with_sd: bool = True):
        self.robot = robot
        self.n = n = robot.dof
        self.gains = gains
        self.gain_vector = vec = gain_vector(robot, gains)
        self.dt = _check_dt(dt)
        self.with_sd = bool(with_sd)
        blocks = {e["name"]: vec[e["offset"]:e["offset"] + e["size"]]
                  for e in robot.manifest["controller"]["gain_layout"]}
        self._Kp, self._Lx = blocks["Kp"], blocks["Lambda_x"]
        self._Kb, self._Kg = blocks["K_beta"], blocks["K_gamma"]
        self._k, self._eps = float(blocks["k"][0]), float(blocks["sign_eps"][0])
        self._fk = robot.fk
        self._jacobian_inv = robot.jacobian_inv
        self._conditioning = robot.conditioning
        self._x_prev = np.zeros(n)
        self.sigma = np.zeros(n)
        self.s0 = np.zeros(n)
        self._ready = False
        self.z = np.zeros(n)
        self.x = self.xhat_dot = self.s = self.s1 = np.full(n, np.nan)
        self.conditioning = np.nan

    def reset(self, q0, reference_at_0) -> None:
        """Initial state from the first measurement q0 and (x_d(0), ẋ_d(0), …): x_{-1} = f(q0),
        σ = 0, and s(0) from the measured start (the baseline has x̂ = x)."""
        x_d0, xd_dot0 = reference_at_0[0], reference_at_0[1]
        x0 = self._fk(q0)
        self._x_prev[:] = x0
        self.sigma[:] = 0.0
        if self.with_sd:
            self.s0[:] = -np.asarray(xd_dot0) + self._Lx * (x0 - np.asarray(x_d0))
        else:
            self.s0[:] = 0.0
        self._ready = True

    def _sign(self, s1: np.ndarray) -> np.ndarray:
        """sign(s_1) (15), or the boundary layer s_1/(|s_1| + ε) of cso_law_step for ε > 0."""
        return s1 / (np.abs(s1) + self._eps) if self._eps > 0 else np.sign(s1)

    def step(self, t: float, q, reference) -> np.ndarray:
        """τ at sample time t from measured q and (x_d, ẋ_d, ẍ_d), with ẋ from the backward
        difference (x_k − x_{k−1})/T; advances the state."""
        if not self._ready:
            raise RuntimeError("BackwardDifferenceController.step before reset()")
        x_d, xd_dot, _ = reference
        x = self._fk(q)
        xhat_dot = (x - self._x_prev) / self.dt          # backward difference, x̂ = x
        x_bar = x - x_d
        s = xhat_dot - xd_dot + self._Lx * x_bar         # (11)
        s_d = self.s0 * np.exp(-self._k * t)             # (13)
        s1 = s - s_d                                     # (12)
        xr_dot = xd_dot - self._Lx * x_bar + s_d - self._Kg * self.sigma  # (10)
        s_o = xhat_dot - xr_dot                          # (17) with z = 0: ẋ_o = x̂˙
        tau = -self._Kp * (self._jacobian_inv(q) @ s_o)  # (18)
        self.sigma += self.dt * (self._Kb * s1 + self._sign(s1))  # (16)
        self._x_prev[:] = x
        self.x, self.xhat_dot, self.s, self.s1 = x, xhat_dot, s, s1
        self.conditioning = float(self._conditioning(q)[0])
        return tau
