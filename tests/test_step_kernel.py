"""cso_step_kernel (the firmware form of the law) against cso_law_step, for every robot.

The kernel takes sin q, cos q and exp(−k t) as inputs and the gains block by block; with
those filled in from q, t and the gain vector it must give cso_law_step's outputs. Its
finite probe, a sum of the results, must be non-finite whenever an input is (NaN and inf
propagate through the law's arithmetic), for every input of every robot.
"""

from __future__ import annotations

import numpy as np
import pytest

from cso_codegen.codegen.firmware import trig_joints
from cso_codegen.codegen.law import KERNEL_OUTPUTS, gain_layout

ROBOTS = ("a465_planar", "two_link_planar", "a465", "rrp_arm")


def _case(rng, n: int, eps: float) -> dict:
    gains = rng.uniform(0.05, 30.0, 5 * n + 3)
    gains[-1] = eps
    return {"q": rng.uniform(-1.5, 1.5, n) + 0.4, "t": rng.uniform(0.0, 20.0),
            "state": rng.normal(0.0, 0.2, 4 * n), "x_d": rng.normal(0.0, 0.3, n),
            "xd_dot": rng.normal(0.0, 0.1, n), "xd_ddot": rng.normal(0.0, 0.1, n),
            "gains": gains, "T": 1e-3}


def _kernel_args(case: dict, n: int, trig=None) -> list:
    q, gains = case["q"], case["gains"]
    sin_q, cos_q = trig if trig is not None else (np.sin(q), np.cos(q))
    decay = np.exp(-gains[gain_layout(n)[6]["offset"]] * case["t"])
    blocks = [gains[e["offset"]:e["offset"] + e["size"]] for e in gain_layout(n)]
    return [q, sin_q, cos_q, decay, case["state"], case["x_d"], case["xd_dot"],
            case["xd_ddot"], *blocks, case["T"]]


def _step(fns, case):
    step = fns["cso_law_step"]
    values = step.call([case[k] for k in ("q", "t", "state", "x_d", "xd_dot", "xd_ddot",
                                          "gains", "T")])
    return dict(zip(step.name_out(), (np.array(v).ravel() for v in values)))


@pytest.mark.parametrize("robot", ROBOTS)
def test_kernel_is_cso_law_step_with_trig_and_decay_filled_in(casadi_functions, robot, rng):
    fns = casadi_functions[robot]
    kernel, n = fns["cso_step_kernel"], fns["cso_law_step"].numel_in("q")
    assert tuple(kernel.name_out()) == KERNEL_OUTPUTS
    for eps in (0.0, 0.02):
        for _ in range(40):
            case = _case(rng, n, eps)
            want = _step(fns, case)
            got = dict(zip(kernel.name_out(), (np.array(v).ravel() for v in
                                               kernel.call(_kernel_args(case, n)))))
            want["state_next"] = want["state_next"][:3 * n]   # s0 is not an output
            for name, value in want.items():
                scale = 1.0 + np.abs(value).max()
                np.testing.assert_allclose(got[name], value, rtol=0, atol=1e-13 * scale,
                                           err_msg=f"{robot} {name}")


@pytest.mark.parametrize("robot", ROBOTS)
def test_finite_probe_is_finite_exactly_when_inputs_and_results_are(casadi_functions, robot,
                                                                    rng):
    fns = casadi_functions[robot]
    kernel, n = fns["cso_step_kernel"], fns["cso_law_step"].numel_in("q")
    probe_at = list(kernel.name_out()).index("finite_probe")
    case = _case(rng, n, 0.0)
    args = _kernel_args(case, n)
    assert np.isfinite(float(kernel.call(args)[probe_at]))
    checked = [i for i, name in enumerate(kernel.name_in())
               if name not in ("sin_q", "cos_q", "decay", "state")]
    for i in checked:
        for bad in (np.nan, np.inf, -np.inf):
            broken = [np.array(a, dtype=float, copy=True) for a in args]
            broken[i].flat[-1] = bad
            if kernel.name_in(i) == "q":   # the wrapper takes sin q and cos q from q
                with np.errstate(invalid="ignore"):
                    broken[1], broken[2] = np.sin(broken[0]), np.cos(broken[0])
            probe = float(kernel.call(broken)[probe_at])
            assert not np.isfinite(probe), (kernel.name_in(i), bad)


def test_the_sign_is_exact_at_eps_zero_and_a_boundary_layer_above():
    """(15) with sign(0) = 0 for ε = 0, bit for bit; s/(|s| + ε) for ε > 0."""
    import casadi as ca

    from cso_codegen.codegen.law import _sign

    s, eps = ca.SX.sym("s"), ca.SX.sym("eps")
    f = ca.Function("sign", [s, eps], [_sign(s, eps)])
    tiny = np.nextafter(0.0, 1.0)
    for v in (0.0, -0.0, tiny, -tiny, 1e-300, -3.5, 7e10):
        assert float(f(v, 0.0)) == np.sign(v), v
    for v in (0.0, 1e-4, -0.3, 2.0):
        assert float(f(v, 0.05)) == pytest.approx(v / (abs(v) + 0.05), rel=1e-15)
    assert np.isnan(float(f(np.nan, 0.0)))


@pytest.mark.parametrize("robot, joints", [("a465_planar", [0, 1, 2]), ("rrp_arm", [0, 1]),
                                           ("two_link_planar", [0, 1])])
def test_only_joints_whose_trig_enters_get_a_sin_cos(casadi_functions, robot, joints):
    """The prismatic joint of rrp_arm needs none; the wrapper fills in 0 and 1 for it."""
    assert trig_joints(casadi_functions[robot]["cso_step_kernel"]) == joints
