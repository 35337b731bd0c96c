"""Task coordinates by name (derive.task): any task size, augmented tasks, own arms.

Two arms written as DH tables for these tests (tests/data): a five-axis arm tracking
[px, py, pz, roll, pitch], and the seven-axis Franka Panda (published modified-DH
geometry) with the augmented task [pose in RPY; q3] (extended Jacobian, 7 x 7); and two
published URDFs as they are (tests/data/urdf): the Panda with its gripper (fingers
locked), augmented the same way, and the five-axis SO-ARM100 (jaw locked) tracking
[px, py, pz, roll, pitch]. Each is derived and checked against Pinocchio built from the
same description (from the same URDF file, for the published ones): H, g, the tool
position, the analytical Jacobian's position rows against the geometric ones, its angle
rows against finite differences of Pinocchio's own roll-pitch-yaw of the frame rotation
(``pin.rpy.matrixToRpy``), and the unit row of the joint coordinate. The augmented
Jacobian's own singularity (where the pose rows lose rank on the joints other than q3,
although the arm's 6 x 7 Jacobian has full rank) must show in the conditioning and the
pre-flight's kinematic measure. Finally each published arm's default experiment (built
from the robot alone) runs in closed loop and converges.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cso_codegen.codegen.functions import build_functions
from derive import DescriptionError, derive_model, load_description
from derive.description import parse_description

pin = pytest.importorskip("pinocchio", reason="the referee needs Pinocchio (pip package 'pin')")
from pinocchio_reference import Reference  # noqa: E402

DATA = Path(__file__).parent / "data"
#: the DH arms written for these tests, and wrappers of published URDFs (tests/data/urdf)
ARMS = {"arm5": DATA / "arm5_dh.toml", "panda_dh": DATA / "panda_dh.toml",
        "panda_augmented": DATA / "urdf" / "panda_augmented.toml",
        "so100_pose": DATA / "urdf" / "so100_pose.toml",
        "ur5": DATA / "urdf" / "ur5_robot.urdf", "twodofs": DATA / "urdf" / "twodofs.toml"}
#: published arms whose default experiment must converge: 7, 5, 6 (bare URDF) and 2 axes
PUBLISHED = ("panda_augmented", "so100_pose", "ur5", "twodofs")


@pytest.fixture(scope="module", params=["arm5", "panda_augmented", "so100_pose"])
def arm(request):
    desc = load_description(ARMS[request.param])
    return desc, build_functions(derive_model(desc), desc.name), Reference.from_description(desc)


def _poses(desc, count, seed):
    rng = np.random.default_rng(seed)
    lower = np.array([j.lower for j in desc.joints])
    upper = np.array([j.upper for j in desc.joints])
    mid, span = (lower + upper) / 2, upper - lower
    return mid + (rng.random((count, desc.dof)) - 0.5) * 0.8 * span


def _value(fn, *args):
    return np.array(fn(*args), dtype=float)


def _pin_rpy(ref, q):
    return pin.rpy.matrixToRpy(ref.tool_placement(q).rotation)


def test_fk_and_jacobian_against_pinocchio(arm):
    desc, fns, ref = arm
    coords = desc.task.split(",")
    angles = [i for i, c in enumerate(coords) if c in ("roll", "pitch", "yaw")]
    checked = 0
    for q in _poses(desc, 40, 1):
        if float(fns["singularity"](q)[1]) < 0.2:
            continue  # T(φ)⁻¹ large: finite differences of the angles are inaccurate
        x, J = _value(fns["fk"], q).ravel(), _value(fns["jacobian"], q)
        rpy = _pin_rpy(ref, q)
        if np.abs(np.abs(rpy[[0, 2]]) - math.pi).min() < 0.2:
            continue  # near the branch cut of roll and yaw
        np.testing.assert_allclose(x[:3], ref.tool_placement(q).translation, atol=1e-9)
        np.testing.assert_allclose(J[:3], ref.tool_jacobian(q)[:3], atol=1e-9)
        names = ("roll", "pitch", "yaw")
        np.testing.assert_allclose(x[angles], [rpy[names.index(coords[i])] for i in angles],
                                   atol=1e-9)
        h = 1e-6
        fd = np.column_stack([(_pin_rpy(ref, q + h * e) - _pin_rpy(ref, q - h * e)) / (2 * h)
                              for e in np.eye(desc.dof)])
        np.testing.assert_allclose(J[angles], fd[[names.index(coords[i]) for i in angles]],
                                   atol=1e-6)
        for i, c in enumerate(coords):
            if c.startswith("q:"):
                k = [j.name for j in desc.joints].index(c[2:])
                assert x[i] == q[k] and np.array_equal(J[i], np.eye(desc.dof)[k])
        np.testing.assert_allclose(_value(fns["inertia"], q), ref.inertia(q), atol=1e-9)
        np.testing.assert_allclose(_value(fns["gravity"], q).ravel(), ref.gravity(q),
                                   atol=1e-9)
        checked += 1
    assert checked >= 15


def augmentation_singularities(desc, fns, ref, count=30):
    """Panda poses where det [J_g; e3ᵀ] (Pinocchio's J_g) vanishes on a line between
    two random poses, the arm's own 6 x 7 Jacobian has full rank and the RPY angles are
    regular: singularities of the augmentation only. Yields (q, direction)."""
    e3 = np.eye(7)[2]

    def det(q):
        return np.linalg.det(np.vstack([ref.tool_jacobian(q), e3]))

    for qa, qb in zip(_poses(desc, count, 2), _poses(desc, count, 3)):
        if det(qa) * det(qb) > 0:
            continue
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = (lo + hi) / 2
            if det(qa + mid * (qb - qa)) * det(qa) > 0:
                lo = mid
            else:
                hi = mid
        q = qa + lo * (qb - qa)
        arm_rank = np.linalg.svd(ref.tool_jacobian(q), compute_uv=False)[-1]
        if arm_rank > 0.05 and float(fns["singularity"](q)[1]) > 0.2:
            yield q, (qb - qa) / np.linalg.norm(qb - qa)


def test_augmented_jacobian_singularity_is_seen():
    """At a singularity of the augmentation only, the conditioning and the kinematic
    measure vanish."""
    desc = load_description(ARMS["panda_augmented"])
    fns = build_functions(derive_model(desc), desc.name)
    found = 0
    for q, _ in augmentation_singularities(desc, fns, Reference.from_description(desc)):
        assert float(fns["conditioning"](q)) < 1e-6
        assert float(fns["singularity"](q)[0]) < 1e-6
        found += 1
    assert found >= 2


def _robot_toml(task) -> dict:
    import tomllib

    data = tomllib.loads(ARMS["arm5"].read_text())
    data["robot"]["task"] = task
    return data


@pytest.mark.parametrize("task, message", [
    (["px", "py", "pz", "roll", "tilt"], r"robot\.task\[4\]: unknown task coordinate 'tilt'"),
    (["px", "py", "pz", "roll", "roll"], r"robot\.task\[4\]: duplicate task coordinate"),
    (["px", "py", "pz", "roll", "zyz_theta"],
     r"robot\.task: one orientation representation per task, got rpy and zyz angles"),
    (["px", "py", "pz", "roll"], r"joints: task 'px,py,pz,roll' has 4 coordinates: the square "
     r"analytical Jacobian needs 4 joints, got 5 \(choose 5 coordinates by name"),
    (["px", "py", "pz", "roll", "q:knee"], r"robot\.task: q:knee: no joint named 'knee'"),
    (["px", "py", "pz", "phi", "q:base"],
     r"robot\.task: a planar arm moves in the base x-y plane: its task coordinates are px, "
     r"py, phi and joint coordinates, got 'pz'"),
    ("spatial", r"robot\.task: must be one of planar, planar_position, spatial_position, "
     r"spatial_zyz, spatial_rpy or a list of coordinate names; got 'spatial'"),
    ([], r"robot\.task: must be a task kind or a non-empty list"),
])
def test_bad_tasks_are_refused_naming_the_field(task, message):
    with pytest.raises(DescriptionError, match=message):
        parse_description(_robot_toml(task), "arm5.toml")


def test_task_text_and_manifest_table():
    from derive.task import task_of

    desc = load_description(ARMS["panda_dh"])
    assert desc.task == "px,py,pz,roll,pitch,yaw,q:panda_joint3"
    task = task_of(desc.task)
    assert task.joints == ("panda_joint3",) and task.representation == "rpy"
    assert [c["unit"] for c in task.describe(desc.joints)] == ["m"] * 3 + ["rad"] * 4
    assert task.wrapping == (3, 5)  # roll and yaw; pitch and q3 never wrap
    assert task_of("planar").wrapping == ()


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    from cso_codegen.codegen.emit import write_tree
    from derive.__main__ import _Clock, generate

    out = tmp_path_factory.mktemp("arms")
    write_tree(out, generate([ARMS[name] for name in PUBLISHED], _Clock(quiet=True)))
    return out


@pytest.mark.parametrize("name", PUBLISHED)
def test_default_experiment_tracks_in_closed_loop(generated, name, monkeypatch, tmp_path):
    from cso_codegen import load_robot
    from cso_codegen.runtime.experiment.default_experiment import (
        gains_origin,
        write_default_experiment,
    )
    from cso_codegen.runtime.experiment.definition import load_experiment
    from cso_codegen.runtime.loop.plant import Plant
    from cso_codegen.runtime.loop.run import run_experiment

    monkeypatch.setenv("CSO_GENERATED_DIR", str(generated))
    robot = load_robot(name, backend="serialized", root=generated)
    path, gains_path = write_default_experiment(robot, tmp_path)
    tuned = gains_origin(gains_path).startswith("The shipped tuned gains")
    experiment = load_experiment(path)
    plant = Plant(robot, coulomb=True, dt=experiment.sample_period, backend="vm")
    result = run_experiment(experiment, robot=robot, plant=plant)
    m = result.metrics
    final = np.abs(m["tracking_error"]["final"])
    band = np.array(m["band"])
    assert np.all(final < band), (final, band)
    moved = np.abs(np.array(experiment.trajectory.goal) - experiment.trajectory.start)
    assert moved[:3].max() > 0.02  # the move is not trivial
    assert m["joints"]["inside_limits"] and m["joints"]["min_conditioning"] > 0.02
    # after 1 s: shipped tuned gains inside the band; a first guess within the first
    # guess's bar, 5 mm / 2° (docs/FIRST_GUESS.md), widened by twice the encoders'
    # resolution seen in x (|J| 2π/counts: the SO-ARM100's 4096 counts per turn)
    counts = np.array([j["encoder_counts"] for j in robot.manifest["plant"]["joints"]])
    resolution = np.abs(robot.jacobian(np.array(experiment.joint_guess))) @ (2 * np.pi / counts)
    late = np.abs(m["tracking_error"]["max_abs_after_settle"])
    bar = band if tuned else np.where(band > 1e-3, np.radians(2.0), 5e-3)
    assert np.all(late < bar + 2 * resolution), (late, bar, resolution)


def test_partial_orientation_singularity_measures():
    """arm5 with the approach axis vertical (pitch = −90°, q2 + q3 + q4 = 0): the RPY
    measure vanishes with the distance to it; for a subset of the RPY angles the
    kinematic measure is J_A's own conditioning, which stays clear here."""
    desc = load_description(ARMS["arm5"])
    fns = build_functions(derive_model(desc), desc.name)
    for eps in (1e-3, 1e-6):
        q = np.array([0.3, 0.5, 0.6, -1.1 + eps, 0.2])
        kinematic, representation = (float(v) for v in fns["singularity"](q))
        assert 0.5 * eps < representation < 2 * eps
        assert kinematic == pytest.approx(float(fns["conditioning"](q)), rel=1e-12)
        assert kinematic > 0.05


def test_preflight_refuses_a_move_through_the_augmented_singularity(generated):
    """x_d from f(q* − 0.2 d) to f(q* + 0.2 d) across a singularity q* of the augmented
    Jacobian: the pre-flight refuses it as a kinematic singularity, near q*."""
    from cso_codegen import load_robot
    from cso_codegen.runtime.experiment.preflight import check_trajectory
    from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory

    desc = load_description(ARMS["panda_augmented"])
    fns = build_functions(derive_model(desc), desc.name)
    q_star, d = next(augmentation_singularities(desc, fns, Reference.from_description(desc)))
    robot = load_robot("panda_augmented", backend="serialized", root=generated)
    qa = q_star - 0.2 * d
    trajectory = QuinticTrajectory(tuple(robot.fk(qa)), tuple(robot.fk(q_star + 0.2 * d)), 2.0)
    t = np.linspace(0.0, 2.0, 81)
    report = check_trajectory(robot, (t, trajectory.sample(t)[0]), 0.02, q_guess=qa,
                              branch_margin=0.0)
    assert any("kinematic singularity" in p for p in report.problems), report.problems[:3]
    assert report.kinematic.min() < 0.02


def _arm_angle(s, e, w):
    """ψ from unit vectors, written here independently of derive.kinematics.arm_angle."""
    u = (w - s) / np.linalg.norm(w - s)
    p = (e - s) - np.dot(e - s, u) * u
    r = np.array([0.0, 0.0, 1.0]) - u[2] * u
    return math.atan2(np.dot(u, np.cross(r, p)), np.dot(r, p))


def test_arm_angle_against_pinocchio_joint_placements():
    """Panda with [pose; arm_angle]: ψ and its Jacobian row against ψ of Pinocchio's
    joint placements (joints 2, 4, 6) and its finite differences."""
    import tomllib

    data = tomllib.loads(ARMS["panda_dh"].read_text())
    data["robot"]["task"] = ["px", "py", "pz", "roll", "pitch", "yaw", "arm_angle"]
    desc = parse_description(data, "panda_arm_angle.toml")
    fns = build_functions(derive_model(desc), desc.name)
    ref = Reference.from_description(desc)

    def psi(q):
        pin.forwardKinematics(ref.model, ref.data, q)
        return _arm_angle(*(ref.data.oMi[k].translation.copy() for k in (2, 4, 6)))

    checked = 0
    for q in _poses(desc, 20, 4):
        value = psi(q)
        if abs(abs(value) - math.pi) < 0.1:
            continue  # the branch cut at ±π
        x, J = _value(fns["fk"], q).ravel(), _value(fns["jacobian"], q)
        assert x[6] == pytest.approx(value, abs=1e-9)
        h = 1e-6
        fd = [(psi(q + h * e) - psi(q - h * e)) / (2 * h) for e in np.eye(7)]
        np.testing.assert_allclose(J[6], fd, atol=1e-6)
        checked += 1
    assert checked >= 15
    data["robot"]["task"] = ["px", "py", "pz", "roll", "arm_angle"]
    with pytest.raises(DescriptionError, match=r"robot\.task: arm_angle is defined for "
                       r"seven-joint arms .* got 5 joints"):
        parse_description(_robot_toml(data["robot"]["task"]), "arm5.toml")


def test_planar_chain_with_named_coordinates():
    """A planar chain (symbolic J⁻¹) with x = [py, phi, q:j1]: x is the named rows of
    [px, py, Σq] and q1, J its derivative, J⁻¹ its inverse."""
    actuator = {"rotor_inertia": 0.01, "viscous_friction": 0.1, "coulomb_friction": 0.0,
                "limits": [-170.0, 170.0], "velocity_limit": 180.0, "torque_per_volt": 1.0,
                "voltage_limit": 10.0, "encoder_counts": 4096}
    joints = [{"name": f"j{i}", "length": 0.3 - 0.05 * i, "mass": 1.0 - 0.2 * i,
               "com": [0.1, 0.0], "inertia_zz": 0.01, **actuator} for i in range(3)]
    robot = {"name": "arm", "title": "t", "chain": "planar", "task": ["py", "phi", "q:j1"],
             "angle_unit": "deg", "gravity": 9.81, "gravity_direction": [0, -1, 0]}
    desc = parse_description({"robot": robot, "joints": joints}, "planar.toml")
    fns = build_functions(derive_model(desc), desc.name)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 3)
        x = _value(fns["fk"], q).ravel()
        py = 0.3 * math.sin(q[0]) + 0.25 * math.sin(q[0] + q[1]) + 0.2 * math.sin(q.sum())
        np.testing.assert_allclose(x, [py, q.sum(), q[1]], atol=1e-12)
        J = _value(fns["jacobian"], q)
        h = 1e-6
        fd = np.column_stack([(_value(fns["fk"], q + h * e) - _value(fns["fk"], q - h * e))
                              .ravel() / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(J, fd, atol=1e-8)
        np.testing.assert_allclose(_value(fns["jacobian_inv"], q) @ J, np.eye(3), atol=1e-9)
