"""The six-axis A465: its generated model and the control-observer loop on a spatial path.

The loop is the paper's scheme, unchanged, on all six axes: the generated ``cso_law_step``
(model-free: x = f(q) with ZYZ angles and J⁻¹(q) only) drives the simulated arm of
``runtime.plant`` (links, rotors, viscous and Coulomb friction, amplifiers, quantised
encoders) along a reachable Cartesian trajectory that the pre-flight check accepted
first, and the tracking error must converge.
"""

from __future__ import annotations

import ctypes
import math
import shutil

import numpy as np
import pytest
from generated_robots import load_shipped

from cso_codegen.runtime.experiment.gains import Gains
from cso_codegen.runtime.experiment.preflight import check_trajectory, solve_ik
from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory
from cso_codegen.runtime.loop.control_observer import ControlObserver
from cso_codegen.runtime.loop.plant import Plant

WORK_POSE = np.radians([10, 20, -30, 20, -50, 30])  # wrist bent, tool axis tilted
T = 1e-3
GAINS = Gains(Kp=12.0, Lambda_x=20.0, Lambda_z=20.0, K_beta=10.0, K_gamma=0.08, k_d=30.0,
              k=0.01)


@pytest.fixture(scope="module")
def a465():
    return load_shipped("a465")


def random_poses(rng, count):
    """Configurations with the wrist bent (|q5| > 0.3: away from q5 = 0)."""
    q = rng.uniform(-1.5, 1.5, size=(count, 6))
    q[:, 4] = rng.choice([-1.0, 1.0], count) * rng.uniform(0.3, 1.5, count)
    return q


def test_model_properties(a465):
    _, robot = a465
    rng = np.random.default_rng(11)
    theta = np.array([p["value"] for p in robot.manifest["parameters"]["theta"]])
    D = np.diag([j["viscous_friction"] for j in robot.manifest["plant"]["joints"]])
    for q in random_poses(rng, 50):
        qd, qdd = rng.normal(size=6), rng.normal(size=6)
        H = robot.inertia(q)
        assert np.linalg.eigvalsh(H).min() > 0
        tau = robot.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(tau, H @ qdd + robot.coriolis(q, qd) @ qd + D @ qd
                                   + robot.gravity(q), atol=1e-12)
        np.testing.assert_allclose(robot.regressor(q, qd, qdd) @ theta, tau, atol=1e-11)
        np.testing.assert_allclose(robot.forward_dynamics(q, qd, tau), qdd, atol=1e-9)


def test_task_space_model(a465):
    """(B.13)–(B.15) and Property 2 of H_r, C_r (Ḣ_r by central differences along q̇)."""
    _, robot = a465
    rng = np.random.default_rng(12)
    D = np.diag([j["viscous_friction"] for j in robot.manifest["plant"]["joints"]])
    h = 1e-6
    for q in random_poses(rng, 30):
        if float(robot.conditioning(q)[0]) < 0.05:
            continue
        qd = rng.normal(size=6)
        Ji = robot.jacobian_inv(q)
        Hr = robot.task_inertia(q)
        np.testing.assert_allclose(Hr, Ji.T @ robot.inertia(q) @ Ji, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(robot.task_friction(q), Ji.T @ D @ Ji, rtol=1e-10,
                                   atol=1e-10)
        np.testing.assert_allclose(robot.task_gravity(q), Ji.T @ robot.gravity(q), rtol=1e-10,
                                   atol=1e-10)
        Hr_dot = (robot.task_inertia(q + h * qd) - robot.task_inertia(q - h * qd)) / (2 * h)
        N = Hr_dot - 2 * robot.task_coriolis(q, qd)
        assert np.abs(N + N.T).max() < 1e-5 * max(1.0, np.abs(Hr_dot).max())


@pytest.mark.parametrize("name", ["a465", "rrp_arm"])
@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_generated_c_is_strict_c99_and_matches_the_serialization(name, cc, monkeypatch):
    """The C of the general chains (MX wrappers calling shared SX kernels) under -Werror,
    equal to CasADi's own evaluation of the serialized functions."""
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} is not installed")
    from cso_codegen import load_robot
    from cso_codegen.runtime.load.compiled import shared_library
    from cso_codegen.runtime.load.loader import CompiledFunction, _Ports

    monkeypatch.setenv("CC", cc)
    desc, robot = load_shipped(name)
    lib = ctypes.CDLL(str(shared_library(robot.artifacts,
                                         ("-Wall", "-Wextra", "-Wpedantic", "-Werror"))))
    serialized = load_robot(name, backend="serialized", root=robot.artifacts.folder.parent)
    rng = np.random.default_rng(13)
    n = desc.dof
    q = random_poses(rng, 1)[0] if n == 6 else np.array([0.3, 0.4, 0.1])
    args = {"q": q, "qd": rng.normal(size=n), "qdd": rng.normal(size=n),
            "tau": rng.normal(size=n)}
    for entry in robot.manifest["functions"]:
        if entry["name"].startswith("cso_"):
            continue
        compiled = CompiledFunction(lib, _Ports(entry))
        inputs = [args[p["name"]] for p in entry["inputs"]]
        got, want = compiled(*inputs), serialized.functions[entry["name"]](*inputs)
        for g, w in zip(got if isinstance(got, tuple) else (got,),
                        want if isinstance(want, tuple) else (want,)):
            np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12, err_msg=entry["name"])


def test_control_observer_tracks_a_spatial_trajectory(a465):
    _, robot = a465
    x_a = robot.fk(WORK_POSE)
    goal = x_a + np.array([0.05, 0.06, -0.05, math.radians(15), math.radians(10),
                           math.radians(-15)])
    trajectory = QuinticTrajectory(tuple(x_a), tuple(goal), 3.0)
    t = np.linspace(0.0, 3.0, 151)
    report = check_trajectory(robot, (t, trajectory.sample(t)[0]), 0.05, q_guess=WORK_POSE)
    assert report.ok, report.message

    # the arm starts 2 mm and 0.57 deg off x_d(0), as in the paper's experiment
    offset = np.array([0.002, -0.002, 0.002, 0.01, -0.01, 0.01])
    q0, residual = solve_ik(robot, x_a + offset, WORK_POSE)
    assert residual < 1e-10
    plant = Plant(robot, coulomb=True, substeps=2, dt=T, quantize=True, backend="vm")
    controller = ControlObserver(robot, GAINS, T, observer_start="desired")
    plant.reset(q0)
    controller.reset(plant.measure(), trajectory.sample(0.0))
    samples = 5000
    error = np.empty((samples + 1, 6))
    u_max = np.zeros(6)
    for k in range(samples + 1):
        reference = trajectory.sample(k * T)
        u = controller.step(k * T, plant.measure(), reference)
        assert controller.conditioning > 0.05
        error[k] = robot.fk(plant.q) - reference[0]
        u_max = np.maximum(u_max, np.abs(u))
        if k < samples:
            plant.step(u)
    position_mm = 1e3 * np.abs(error[:, :3]).max(axis=1)
    angle_deg = np.degrees(np.abs(error[:, 3:]).max(axis=1))
    late = slice(int(4.0 / T), None)  # the last second: x_d holds its goal since t = 3 s
    assert position_mm[0] == pytest.approx(2.0) and angle_deg[0] == pytest.approx(0.573, 1e-2)
    assert position_mm[int(1.0 / T):].max() < 1.0, position_mm[int(1.0 / T):].max()
    assert position_mm[late].max() < 0.5 and angle_deg[late].max() < 0.5, (
        position_mm[late].max(), angle_deg[late].max())
    stats = (f"last second: position max {position_mm[late].max():.3f} mean "
             f"{position_mm[late].mean():.3f} mm, angle max {angle_deg[late].max():.3f} "
             f"mean {angle_deg[late].mean():.3f} deg")
    assert position_mm[late].mean() < 0.1 * position_mm[0], stats
    assert angle_deg[late].mean() < 0.5 * angle_deg[0], stats
    assert (u_max < robot.manifest["plant"]["joints"][0]["voltage_limit"]).all()
