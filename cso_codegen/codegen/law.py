"""The control-observer law (5)–(18) as two CasADi functions: `cso_law_init` and `cso_law_step`.

Model-free by construction: the graph is built from x = f(q) and J⁻¹(q) only (plus
references and gains). No H, C, g or D enters; the test suite regenerates with other
masses and friction and finds the controller's C byte-identical.

Discretisation (the paper's scheme is continuous; its experiment ran sampled): at
sample k, with measured q_k, every algebraic quantity of (5)–(18) is evaluated from the
state, τ_k is output, and the three integrators advance by forward Euler at period T:

    x̂_{k+1} = x̂_k + T x̂˙_k,   x̂˙_o,{k+1} = x̂˙_o,k + T x̂¨_o,k   (8),
    σ_{k+1} = σ_k + T (K_β s_1,k + sign(s_1,k))                   (16).

State layout (4n): [x̂, x̂˙_o, σ, s(0)]. Gain layout (5n + 3):
[K_p (n), Λ_x (n), Λ_z (n), K_β (n), K_γ (n), k_d, k, ε]; ε = 0 is the exact sign(·)
with sign(0) = 0, ε > 0 replaces it by s_1/(|s_1| + ε) (an option, never the default).

A third function, `cso_step_kernel`, is the same graph in the form the firmware step
calls (firmware.py): sin q, cos q and exp(−k t) are inputs (the C wrapper computes them,
one sin/cos pair per joint, and skips the exponential when s(0) = 0), the gains come as
one input per block (the wrapper passes its struct members, nothing is packed), only the
3n evolving state entries are output, and `finite_probe` is a balanced sum of the
results τ and the next state (and ε): non-finite exactly when one of them or an input is
(or when the sum overflows, which the wrapper tells apart). cso_law_step calls that
kernel on sin q, cos q and exp(−k t) of its own inputs (a thin MX wrapper), so the two
agree by construction and the C holds the graph once.
"""

from __future__ import annotations

import casadi as ca

from derive.model import RobotModel

from .bridge import SxConverter
from .functions import FunctionSpec, Port, task_kinematics, task_units

OBSERVER_START = {"measured": 0.0, "desired": 1.0}
GAIN_BLOCKS = ("Kp", "Lambda_x", "Lambda_z", "K_beta", "K_gamma")
GAIN_SCALARS = ("k_d", "k", "sign_eps")
# Output order of cso_step_kernel: CasADi evaluates outputs in order, which sets how long
# intermediate values stay live (register spills). The cheap per-coordinate outputs first,
# the QR's (tau, then conditioning) after them and the probe, which only sums values
# already there, last. Measured (Thumb-2 instructions of the float kernel at -Os, a local
# search over the orders): a465 1,327 with the probe first, 1,136 so (stack spills 462 ->
# 260 loads and stores), a465_planar 396 -> 331; the x86-64 double kernel (gcc -O2) 2,019
# -> 1,895 (a465) and 514 -> 477 (a465_planar).
KERNEL_OUTPUTS = ("x", "z", "xhat_dot", "state_next", "s1", "s", "tau", "conditioning",
                  "finite_probe")
# Meaning and unit of each gain ({tu}: the task units, m or rad per coordinate; input
# units: the plant's, V on the A465), for the kernel's ports and the firmware header.
GAIN_DOCS = {
    "Kp": ("K_p, eq. (18): tau = -K_p J^-1(q) s_o (diagonal)", "input units per rad/s"),
    "Lambda_x": ("Lambda_x, eqs. (8), (10), (11) (diagonal)", "1/s"),
    "Lambda_z": ("Lambda_z, eqs. (6)-(8) (diagonal)", "1/s"),
    "K_beta": ("K_beta, eqs. (14), (16): sigma_dot = K_beta s_1 + sign(s_1) (diagonal)",
               "sigma_dot per {tu}/s; the paper gives sigma no unit"),
    "K_gamma": ("K_gamma, eq. (10): xr_dot = ... - K_gamma sigma (diagonal)",
                "{tu}/s per unit of sigma"),
    "k_d": ("k_d, observer gain, eqs. (7), (8)", "1/s"),
    "k": ("k, decay rate of s_d = s(0) exp(-k t), eq. (13)", "1/s"),
    "sign_eps": ("0: exact sign() with sign(0) = 0 (the paper); > 0: s_1/(|s_1| + sign_eps)",
                 "{tu}/s"),
}


def gain_layout(n: int) -> list[dict]:
    """Names, offsets and sizes of the gain vector (written into the manifest)."""
    layout, offset = [], 0
    for name in GAIN_BLOCKS:
        layout.append({"name": name, "offset": offset, "size": n})
        offset += n
    for name in GAIN_SCALARS:
        layout.append({"name": name, "offset": offset, "size": 1})
        offset += 1
    return layout


def _split_gains(gains: ca.SX, n: int) -> dict[str, ca.SX]:
    return {e["name"]: gains[e["offset"]:e["offset"] + e["size"]] for e in gain_layout(n)}


def law_specs(model: RobotModel) -> tuple[FunctionSpec, ...]:
    n = model.description.dof
    tu = task_units(model.description)
    n_gains = 5 * n + 3

    def v(name, meaning, unit="", rows=n):
        return Port(name, rows, 1, unit or tu, meaning)

    state = Port("state", 4 * n, 1, f"{tu}, {tu}/s, (K_gamma sigma in {tu}/s), {tu}/s",
                 "controller state [xhat, xhat_dot_o, sigma, s0]")
    gains = Port("gains", n_gains, 1, "see gain layout",
                 "[Kp, Lambda_x, Lambda_z, K_beta, K_gamma (n each), k_d, k, sign_eps]")
    refs = (v("x_d", "desired pose"), v("xd_dot", "desired velocity", f"{tu}/s"),
            v("xd_ddot", "desired acceleration", f"{tu}/s^2"))
    step_outputs = (
        Port("tau", n, 1, "input units", "control input tau = -Kp J^-1 s_o, eq. (18)"),
        Port("state_next", 4 * n, 1, state.unit, "state at the next sample"),
        v("x", "x = f(q)"), v("z", "observation error x - xhat, eq. (5)"),
        v("xhat_dot", "observer velocity, eq. (7)", f"{tu}/s"),
        v("s", "sliding surface, eq. (11)", f"{tu}/s"),
        v("s1", "s - s_d, eq. (12)", f"{tu}/s"),
        Port("conditioning", 1, 1, "1", "n / (|J|_F |J^-1|_F)"))
    kernel_ports = {p.name: p for p in step_outputs}
    kernel_ports["state_next"] = Port(
        "state_next", 3 * n, 1, state.unit,
        "[xhat, xhat_dot_o, sigma] at the next sample (s0 does not change)")
    kernel_ports["finite_probe"] = Port(
        "finite_probe", 1, 1, "mixed",
        "sum of tau, next state and sign_eps: finite iff every input and result is")
    gain_ports = tuple(Port(e["name"], e["size"], 1, GAIN_DOCS[e["name"]][1].format(tu=tu),
                            GAIN_DOCS[e["name"]][0]) for e in gain_layout(n))
    return (
        FunctionSpec(
            "cso_law_init", "initial controller state (paper, Sec. 3: xhat_dot(0) = 0)",
            (Port("q", n, 1, "rad", "first measured joint positions"), *refs[:2], gains,
             Port("observer_start", 1, 1, "1", "0: xhat(0) = x(0), 1: xhat(0) = x_d(0)")),
            (state,)),
        FunctionSpec(
            "cso_law_step", "one sample of the control-observer law, eqs. (5)-(18)",
            (Port("q", n, 1, "rad", "measured joint positions"),
             Port("t", 1, 1, "s", "time since start"), state, *refs, gains,
             Port("T", 1, 1, "s", "sample period")),
            step_outputs),
        FunctionSpec(
            "cso_step_kernel", "cso_law_step in the form the firmware step calls (module doc)",
            (Port("q", n, 1, "rad", "measured joint positions"),
             Port("sin_q", n, 1, "1", "sin(q)"), Port("cos_q", n, 1, "1", "cos(q)"),
             Port("decay", 1, 1, "1", "exp(-k t), eq. (13) (any finite value if s(0) = 0)"),
             state, *refs, *gain_ports, Port("T", 1, 1, "s", "sample period")),
            tuple(kernel_ports[name] for name in KERNEL_OUTPUTS)),
    )


def _sign(s: ca.SX, eps: ca.SX) -> ca.SX:
    """sign(s) (15) with sign(0) = 0 for ε = 0; the boundary layer s/(|s| + ε) for ε > 0.

    One formula for both: s/|s| is exactly ±1 in IEEE arithmetic, and the denominator
    |s| + ε is replaced by 1 where it is 0 (s = 0, ε = 0), so sign(0) = 0 with no branch,
    no transcendental and no division by zero. For ε > 0 it is the smooth sign of sliding
    mode practice (Slotine & Li, Applied Nonlinear Control, 1991, Sec. 7.3), slope 1/ε at 0.
    """
    den = ca.fabs(s) + eps
    return s / (den + (den <= 0))


def balanced_sum(terms: list[ca.SX]) -> ca.SX:
    """Σ terms as a balanced tree: log2(n) dependent additions instead of n."""
    if len(terms) == 1:
        return terms[0]
    half = len(terms) // 2
    return balanced_sum(terms[:half]) + balanced_sum(terms[half:])


def _elements(*vectors: ca.SX) -> list[ca.SX]:
    return [v[i] for v in vectors for i in range(v.numel())]


def _init_state(x: ca.SX, x_d: ca.SX, xd_dot: ca.SX, G: dict[str, ca.SX],
                start: ca.SX) -> ca.SX:
    """[x̂(0), x̂˙_o(0), σ(0), s(0)]: x̂˙_o(0) = −Λ_z z(0) − k_d z(0) ⇒ x̂˙(0) = 0; σ(0) = 0."""
    n = x.numel()
    xhat0 = (1 - start) * x + start * x_d
    z0 = x - xhat0
    xhat_dot_o0 = -(G["Lambda_z"] * z0) - G["k_d"] * z0
    s0 = -xd_dot + G["Lambda_x"] * (xhat0 - x_d)
    return ca.vertcat(xhat0, xhat_dot_o0, ca.DM.zeros(n), s0)


def _step_values(x: ca.SX, tk, state: ca.SX, refs: tuple[ca.SX, ca.SX, ca.SX],
                 G: dict[str, ca.SX], decay: ca.SX, T: ca.SX) -> dict[str, ca.SX]:
    """One sample of (5)–(18) with s_d = s(0)·decay; ``evolving`` is [x̂, x̂˙_o, σ] at k+1."""
    n = x.numel()
    Lx, Lz, Kb, Kg, Kp = G["Lambda_x"], G["Lambda_z"], G["K_beta"], G["K_gamma"], G["Kp"]
    kd, k, eps = G["k_d"], G["k"], G["sign_eps"]
    x_d, xd_dot, xd_ddot = refs
    xhat, xhat_dot_o, sigma, s_init = (state[i * n:(i + 1) * n] for i in range(4))
    z = x - xhat                                            # (5)
    Lz_z = Lz * z
    xhat_dot = xhat_dot_o + Lz_z + kd * z                   # (7)
    x_bar = xhat - x_d
    x_bar_dot = xhat_dot - xd_dot
    s = x_bar_dot + Lx * x_bar                              # (11)
    s_d = s_init * decay                                    # (13), decay = exp(−k t)
    s1 = s - s_d                                            # (12)
    sigma_dot = Kb * s1 + _sign(s1, eps)                    # (16)
    s_o = s1 - Lz_z + Kg * sigma                            # (17) = ẋ_o (6) − ẋ_r (10)
    tau = -(Kp * tk.solve(s_o))                             # (18), J⁻¹ s_o
    xhat_ddot_o = xd_ddot - Lx * x_bar_dot - k * s_d + kd * Lz_z  # (8)
    evolving = ca.vertcat(xhat + T * xhat_dot, xhat_dot_o + T * xhat_ddot_o,
                          sigma + T * sigma_dot)
    return {"tau": tau, "state_next": ca.vertcat(evolving, s_init), "x": x, "z": z,
            "xhat_dot": xhat_dot, "s": s, "s1": s1, "conditioning": tk.conditioning,
            "evolving": evolving}


STEP_OUTPUT_NAMES = ("tau", "state_next", "x", "z", "xhat_dot", "s", "s1", "conditioning")


def _kernel_function(name: str, inputs: list[ca.SX], gains: ca.SX, n: int,
                     values: dict[str, ca.SX], eps: ca.SX) -> ca.Function:
    """cso_step_kernel: the step graph with the gains as one input per block, the 3n
    evolving state entries, and the finite probe (module doc)."""
    # Every input but ε reaches τ or the next state through +, −, ×, ÷ or sin/cos, which
    # turn a NaN or ±inf into a non-finite result (∞·0 included); ε only divides, so it
    # is added itself (tests/test_step_kernel.py drives each input non-finite).
    probe = balanced_sum(_elements(values["tau"], values["evolving"], eps))
    named = dict(values, state_next=values["evolving"], finite_probe=probe)
    gain_inputs = [ca.SX.sym(e["name"], e["size"]) for e in gain_layout(n)]
    q, sin_q, cos_q, decay, state, x_d, xd_dot, xd_ddot, T = inputs
    return ca.Function(
        name, [q, sin_q, cos_q, decay, state, x_d, xd_dot, xd_ddot, *gain_inputs, T],
        ca.substitute([named[key] for key in KERNEL_OUTPUTS], [gains],
                      [ca.vertcat(*gain_inputs)]),
        ["q", "sin_q", "cos_q", "decay", "state", "x_d", "xd_dot", "xd_ddot",
         *(e["name"] for e in gain_layout(n)), "T"],
        list(KERNEL_OUTPUTS), {"cse": True})


def build_law(model: RobotModel, prefix: str) -> dict[str, ca.Function]:
    """`<prefix>_cso_law_init`, `_cso_law_step` and `_cso_step_kernel` from f(q), J⁻¹(q)."""
    n = model.description.dof
    q = ca.SX.sym("q", n)
    sin_q, cos_q, decay = ca.SX.sym("sin_q", n), ca.SX.sym("cos_q", n), ca.SX.sym("decay")
    bindings = {s.symbol: s.value for s in model.symbols.kinematic}
    bindings.update({model.symbols.q[i]: q[i] for i in range(n)})
    conv = SxConverter(bindings, trig_basis=model.symbols.q, trig_values=(sin_q, cos_q))
    tk = task_kinematics(model.kinematics, conv, model.symbolic_derivatives)

    gains = ca.SX.sym("gains", 5 * n + 3)
    G = _split_gains(gains, n)
    x_d, xd_dot, xd_ddot = (ca.SX.sym(s, n) for s in ("x_d", "xd_dot", "xd_ddot"))
    trig = ca.vertcat(sin_q, cos_q)
    trig_of_q = ca.vertcat(ca.sin(q), ca.cos(q))

    start = ca.SX.sym("observer_start")
    init = ca.Function(
        f"{prefix}_cso_law_init", [q, x_d, xd_dot, gains, start],
        [ca.substitute(_init_state(tk.x, x_d, xd_dot, G, start), trig, trig_of_q)],
        ["q", "x_d", "xd_dot", "gains", "observer_start"], ["state"], {"cse": True})

    T = ca.SX.sym("T")
    state = ca.SX.sym("state", 4 * n)
    values = _step_values(tk.x, tk, state, (x_d, xd_dot, xd_ddot), G, decay, T)
    kernel = _kernel_function(f"{prefix}_cso_step_kernel",
                              [q, sin_q, cos_q, decay, state, x_d, xd_dot, xd_ddot, T],
                              gains, n, values, G["sign_eps"])
    step = _step_function(f"{prefix}_cso_law_step", kernel, n)
    return {"cso_law_init": init, "cso_law_step": step, "cso_step_kernel": kernel}


def _step_function(name: str, kernel: ca.Function, n: int) -> ca.Function:
    """cso_law_step: the kernel called on sin q, cos q and exp(−k t) (13) of its inputs,
    the gain vector split into the kernel's blocks and s(0) passed on, so the C holds the
    step's graph once (the same operations as the kernel, so the same numbers)."""
    q, t, T = ca.MX.sym("q", n), ca.MX.sym("t"), ca.MX.sym("T")
    state, gains = ca.MX.sym("state", 4 * n), ca.MX.sym("gains", 5 * n + 3)
    refs = [ca.MX.sym(s, n) for s in ("x_d", "xd_dot", "xd_ddot")]
    layout = {e["name"]: e for e in gain_layout(n)}
    blocks = [gains[e["offset"]:e["offset"] + e["size"]] for e in gain_layout(n)]
    decay = ca.exp(-gains[layout["k"]["offset"]] * t)
    out = dict(zip(KERNEL_OUTPUTS, kernel(q, ca.sin(q), ca.cos(q), decay, state, *refs,
                                          *blocks, T), strict=True))
    out["state_next"] = ca.vertcat(out["state_next"], state[3 * n:])
    return ca.Function(name, [q, t, state, *refs, gains, T],
                       [out[key] for key in STEP_OUTPUT_NAMES],
                       ["q", "t", "state", "x_d", "xd_dot", "xd_ddot", "gains", "T"],
                       list(STEP_OUTPUT_NAMES), {"cse": True})
