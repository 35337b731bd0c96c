"""The gains (validation, layout) and the controllers against a hand-written (5)–(18).

The reference below is written from docs/EQUATIONS.md alone: closed-form kinematics (21) with
the lengths of the manifest, numpy's inverse of the Jacobian, and the law sample by
sample with forward Euler for x̂, x̂˙_o and σ. It shares no code with the generated law.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cso_codegen.runtime.experiment.gains import (
    PAPER_GAINS,
    Gains,
    GainsError,
    load_gains,
    paper_gains,
)
from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory
from cso_codegen.runtime.loop.control_observer import BackwardDifferenceController, ControlObserver

T = 1e-3


# --------------------------------------------------------------------------- reference

def _lengths(robot):
    values = {p["symbol"]: p["value"] for p in robot.manifest["parameters"]["kinematic"]}
    return values["l1"], values["l2"], values["l3"]


def fk21(q, lengths):
    """Eq. (21)."""
    l1, l2, l3 = lengths
    c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
    s1, s12, s123 = np.sin(q[0]), np.sin(q[0] + q[1]), np.sin(q.sum())
    return np.array([l1 * c1 + l2 * c12 + l3 * c123, l1 * s1 + l2 * s12 + l3 * s123, q.sum()])


def jacobian21(q, lengths):
    l1, l2, l3 = lengths
    c1, c12, c123 = np.cos(q[0]), np.cos(q[0] + q[1]), np.cos(q.sum())
    s1, s12, s123 = np.sin(q[0]), np.sin(q[0] + q[1]), np.sin(q.sum())
    return np.array([
        [-l1 * s1 - l2 * s12 - l3 * s123, -l2 * s12 - l3 * s123, -l3 * s123],
        [l1 * c1 + l2 * c12 + l3 * c123, l2 * c12 + l3 * c123, l3 * c123],
        [1.0, 1.0, 1.0]])


def _sign(v, eps):
    return v / (np.abs(v) + eps) if eps > 0 else np.sign(v)


def reference_tau(x, xhat, xhat_dot, z, sigma, s0, t, ref, J_inv, g):
    """(9)–(18) from the observer quantities; returns τ, s, s_1, σ̇."""
    x_d, xd_dot, _ = ref
    s = xhat_dot - xd_dot + g["Lambda_x"] * (xhat - x_d)               # (11)
    s_d = s0 * np.exp(-g["k"] * t)                                       # (13)
    s1 = s - s_d                                                         # (12)
    xr_dot = xd_dot - g["Lambda_x"] * (xhat - x_d) + s_d - g["K_gamma"] * sigma  # (10)
    xo_dot = xhat_dot - g["Lambda_z"] * z                                # (6)
    tau = -g["Kp"] * (J_inv @ (xo_dot - xr_dot))                         # (17), (18)
    sigma_dot = g["K_beta"] * s1 + _sign(s1, g["sign_eps"])              # (16)
    return tau, s, s1, sigma_dot, s_d


class ReferenceObserver:
    def __init__(self, lengths, g, start, with_sd=True):
        self.lengths, self.g, self.start, self.with_sd = lengths, g, start, with_sd

    def reset(self, q0, ref0):
        g = self.g
        x0 = fk21(q0, self.lengths)
        self.xhat = x0.copy() if self.start == "measured" else ref0[0].copy()
        z0 = x0 - self.xhat
        self.xhat_dot_o = -g["Lambda_z"] * z0 - g["k_d"] * z0     # x̂˙(0) = 0
        self.sigma = np.zeros(3)
        s0 = -ref0[1] + g["Lambda_x"] * (self.xhat - ref0[0])       # (11) with x̂˙(0) = 0
        self.s0 = s0 if self.with_sd else np.zeros(3)

    def step(self, t, q, ref):
        g = self.g
        x = fk21(q, self.lengths)
        J_inv = np.linalg.inv(jacobian21(q, self.lengths))
        z = x - self.xhat                                            # (5)
        xhat_dot = self.xhat_dot_o + g["Lambda_z"] * z + g["k_d"] * z  # (7)
        tau, s, s1, sigma_dot, s_d = reference_tau(x, self.xhat, xhat_dot, z, self.sigma,
                                                   self.s0, t, ref, J_inv, g)
        xhat_ddot_o = (ref[2] - g["Lambda_x"] * (xhat_dot - ref[1]) - g["k"] * s_d
                       + g["k_d"] * g["Lambda_z"] * z)              # (8)
        self.xhat = self.xhat + T * xhat_dot
        self.xhat_dot_o = self.xhat_dot_o + T * xhat_ddot_o
        self.sigma = self.sigma + T * sigma_dot
        return tau, dict(x=x, z=z, xhat_dot=xhat_dot, s=s, s1=s1)


def _gain_dict(gains: Gains, n=3):
    out = {name: gains.diagonal(name, n)
           for name in ("Kp", "Lambda_x", "Lambda_z", "K_beta", "K_gamma")}
    out.update(k_d=gains.k_d, k=gains.k, sign_eps=gains.sign_eps)
    return out


def _joint_path(steps: int) -> np.ndarray:
    """A wandering joint path near the start pose (not a solution of anything)."""
    t = np.arange(steps) * T
    base = np.radians([90.0, -90.0, 0.0])
    return base + 0.02 * np.stack([np.sin(7 * t + 0.3), np.cos(5 * t), np.sin(11 * t)], 1) \
        + np.array([0.003, -0.006, -0.009])


TRAJ = QuinticTrajectory((0.406, 0.305, 0.0), (0.45, 0.35, np.radians(45.0)), 0.2)


# --------------------------------------------------------------------------- the law

@pytest.mark.parametrize("start, with_sd, eps", [
    ("desired", True, 0.0), ("measured", True, 0.0), ("measured", False, 0.0),
    ("desired", True, 0.05)])
def test_control_observer_matches_the_hand_written_law(robot, start, with_sd, eps):
    gains = replace(paper_gains(), sign_eps=eps)
    ctrl = ControlObserver(robot, gains, T, observer_start=start, with_sd=with_sd)
    ref_ctrl = ReferenceObserver(_lengths(robot), _gain_dict(gains), start, with_sd)
    path = _joint_path(60)
    times = np.arange(len(path)) * T
    refs = TRAJ.sample(times)
    ctrl.reset(path[0], (refs[0][0], refs[1][0], refs[2][0]))
    ref_ctrl.reset(path[0], (refs[0][0], refs[1][0], refs[2][0]))
    for k, q in enumerate(path):
        ref = (refs[0][k], refs[1][k], refs[2][k])
        tau = ctrl.step(times[k], q, ref)
        tau_ref, diag = ref_ctrl.step(times[k], q, ref)
        scale = 1 + np.abs(tau_ref).max()
        np.testing.assert_allclose(tau, tau_ref, rtol=0, atol=1e-9 * scale, err_msg=f"k={k}")
        for name, value in diag.items():
            np.testing.assert_allclose(getattr(ctrl, name), value, rtol=0, atol=1e-9,
                                       err_msg=f"{name} at k={k}")
        np.testing.assert_allclose(ctrl.block("xhat"), ref_ctrl.xhat, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ctrl.block("sigma"), ref_ctrl.sigma, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ctrl.block("xhat_dot_o"), ref_ctrl.xhat_dot_o, rtol=0,
                                   atol=1e-9)


def test_initialisation_readings(robot):
    gains = paper_gains()
    q0 = _joint_path(1)[0]
    x0 = fk21(q0, _lengths(robot))
    x_d0 = np.array([0.406, 0.305, 0.0])
    for start, xhat0 in (("desired", x_d0), ("measured", x0)):
        ctrl = ControlObserver(robot, gains, T, observer_start=start)
        ctrl.reset(q0, (x_d0, np.zeros(3), np.zeros(3)))
        np.testing.assert_allclose(ctrl.block("xhat"), xhat0, atol=1e-14)
        np.testing.assert_array_equal(ctrl.block("sigma"), np.zeros(3))
        ctrl.step(0.0, q0, (x_d0, np.zeros(3), np.zeros(3)))
        np.testing.assert_allclose(ctrl.xhat_dot, 0.0, atol=1e-13)  # x̂˙(0) = 0
        expected_s0 = np.zeros(3) if start == "desired" else gains.diagonal(
            "Lambda_x", 3) * (x0 - x_d0)
        np.testing.assert_allclose(ctrl.block("s0"), expected_s0, atol=1e-13)
    ctrl = ControlObserver(robot, gains, T, observer_start="measured", with_sd=False)
    ctrl.reset(q0, (x_d0, np.zeros(3), np.zeros(3)))
    np.testing.assert_array_equal(ctrl.block("s0"), np.zeros(3))


@pytest.mark.parametrize("with_sd", [True, False])
def test_backward_difference_baseline_matches_the_hand_written_law(robot, with_sd):
    gains = paper_gains()
    g = _gain_dict(gains)
    lengths = _lengths(robot)
    ctrl = BackwardDifferenceController(robot, gains, T, with_sd=with_sd)
    path = _joint_path(40)
    times = np.arange(len(path)) * T
    refs = TRAJ.sample(times)
    ctrl.reset(path[0], (refs[0][0], refs[1][0], refs[2][0]))
    x_prev = fk21(path[0], lengths)
    sigma = np.zeros(3)
    s0 = (-refs[1][0] + g["Lambda_x"] * (x_prev - refs[0][0])) if with_sd else np.zeros(3)
    for k, q in enumerate(path):
        ref = (refs[0][k], refs[1][k], refs[2][k])
        x = fk21(q, lengths)
        xhat_dot = (x - x_prev) / T
        J_inv = np.linalg.inv(jacobian21(q, lengths))
        tau_ref, s, s1, sigma_dot, _ = reference_tau(x, x, xhat_dot, np.zeros(3), sigma, s0,
                                                     times[k], ref, J_inv, g)
        tau = ctrl.step(times[k], q, ref)
        np.testing.assert_allclose(tau, tau_ref, rtol=1e-9, atol=1e-9, err_msg=f"k={k}")
        np.testing.assert_allclose(ctrl.xhat_dot, xhat_dot, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ctrl.s1, s1, rtol=1e-9, atol=1e-9)
        sigma = sigma + T * sigma_dot
        x_prev = x


def test_at_rest_on_target_the_law_does_nothing(robot):
    """q fixed with x = x_d, ẋ_d = 0: z = 0, s = 0, sign(0) = 0 ⇒ τ = 0 forever."""
    gains = paper_gains()
    q = np.radians([90.0, -90.0, 0.0])
    x = robot.fk(q)
    ref = (x, np.zeros(3), np.zeros(3))
    for ctrl in (ControlObserver(robot, gains, T, "measured"),
                 BackwardDifferenceController(robot, gains, T)):
        ctrl.reset(q, ref)
        for k in range(50):
            np.testing.assert_allclose(ctrl.step(k * T, q, ref), 0.0, atol=1e-13)


def test_controller_arguments_are_checked(robot):
    with pytest.raises(ValueError, match="observer_start"):
        ControlObserver(robot, paper_gains(), T, observer_start="zero")
    with pytest.raises(ValueError, match="dt"):
        ControlObserver(robot, paper_gains(), dt=0.0)
    with pytest.raises(GainsError, match="5n"):
        ControlObserver(robot, np.ones(7), T)
    with pytest.raises(RuntimeError, match="reset"):
        ControlObserver(robot, paper_gains(), T).step(0.0, np.zeros(3), (np.zeros(3),) * 3)


# --------------------------------------------------------------------------- gains

def test_paper_gains_in_the_manifest_layout(robot):
    gains = load_gains(PAPER_GAINS)
    vec = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    expected = np.array([8, 8, 8, 19, 30, 24, 19, 30, 24, 8, 14, 10, 0.08, 0.08, 0.08,
                         30, 0.01, 0.0])
    np.testing.assert_array_equal(vec, expected)
    assert gains == paper_gains()


def test_swapped_reading_is_documented_in_the_shipped_file():
    text = PAPER_GAINS.read_text()
    assert "K_beta = 0.08" in text and "K_gamma = [8.0, 14.0, 10.0]" in text


GOOD = """[gains]
Kp = 8.0
Lambda_x = [19.0, 30.0, 24.0]
Lambda_z = [19.0, 30.0, 24.0]
K_beta = [8.0, 14.0, 10.0]
K_gamma = 0.08
k_d = 30.0
k = 0.01
"""


def _edit(text: str, key: str, value: str | None) -> str:
    lines = [line for line in text.splitlines() if not line.startswith(f"{key} =")]
    if value is not None:
        lines.append(f"{key} = {value}")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("key, value, field, rule", [
    ("Kp", "0.0", "gains.Kp", "> 0"),
    ("K_beta", "[8.0, -14.0, 10.0]", "gains.K_beta[1]", "> 0"),
    ("Lambda_z", "[19.0, nan, 24.0]", "gains.Lambda_z[1]", "finite"),
    ("k_d", "inf", "gains.k_d", "finite"),
    ("k", "-0.01", "gains.k", "> 0"),
    ("sign_eps", "-1e-3", "gains.sign_eps", ">= 0"),
    ("K_gamma", "true", "gains.K_gamma", "number"),
    ("Kp", '"eight"', "gains.Kp", "number"),
    ("Lambda_x", "[19.0, 30.0]", "gains", "same length"),
    ("K_beta", "[]", "gains.K_beta", "at least one"),
    ("k_p", "8.0", "gains.k_p", "unknown gain"),
    ("k", None, "gains.k", "missing"),
])
def test_bad_gain_files_are_rejected_with_file_field_and_rule(tmp_path, key, value, field,
                                                              rule):
    path = tmp_path / "bad_gains.toml"
    path.write_text(_edit(GOOD, key, value))
    with pytest.raises(GainsError) as err:
        load_gains(path)
    message = str(err.value)
    assert str(path) in message and field in message and rule in message, message


def test_wrong_length_for_the_robot_names_the_field(tmp_path, robot):
    path = tmp_path / "two.toml"
    text = GOOD.replace("[19.0, 30.0, 24.0]", "[19.0, 30.0]").replace(
        "[8.0, 14.0, 10.0]", "[8.0, 14.0]")
    path.write_text(text)
    gains = load_gains(path)  # consistent by itself: a two-coordinate gain set
    with pytest.raises(GainsError) as err:
        gains.vector(3, robot.manifest["controller"]["gain_layout"])
    message = str(err.value)
    assert str(path) in message and "gains.Lambda_x" in message and "3 task" in message


@pytest.mark.parametrize("text, rule", [
    ("Kp = 8.0\n", "unknown table or key"),
    ("[gain]\nKp = 8.0\n", "unknown table or key"),
    ("", "missing"),
    ("[gains\nKp = 8\n", "not valid TOML"),
])
def test_bad_gain_file_structure(tmp_path, text, rule):
    path = tmp_path / "structure.toml"
    path.write_text(text)
    with pytest.raises(GainsError, match=rule) as err:
        load_gains(path)
    assert str(path) in str(err.value)


def test_missing_gain_file(tmp_path):
    with pytest.raises(GainsError, match="cannot read"):
        load_gains(tmp_path / "nowhere.toml")


def test_gains_are_frozen_and_errors_are_value_errors():
    gains = paper_gains()
    with pytest.raises(AttributeError):
        gains.Kp = 1.0
    assert issubclass(GainsError, ValueError)
