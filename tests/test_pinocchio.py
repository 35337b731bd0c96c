"""Pinocchio as referee: the generated model against an independent rigid-body library.

For every shipped robot (planar, DH, URDF), at random states, the generated functions
(loaded as the runtime loads them) must agree with Pinocchio run on a model built from
the description alone, or from the URDF file by Pinocchio's own parser
(`pinocchio_reference`): H against `crba`, C q̇ + g against RNEA at zero acceleration
(viscous friction D q̇ is ours only, so `inverse_dynamics` is not compared), g against
`computeGeneralizedGravity`, C entrywise against `computeCoriolisMatrix` (both are the
Christoffel-symbol C, so they must be equal, not only C q̇), Ḣ − 2C skew with Ḣ from
Pinocchio's RNEA derivatives, the tool frame against the frame placement (position, and
the rotation rebuilt from the orientation coordinates), and the analytical Jacobian
against the geometric one: J_geometric = blockdiag(I, T(φ)) J_A for spatial tasks, the
x, y linear and z angular rows for planar ones. A last test shows that a small error in
any parameter breaks the agreement.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest
from generated_robots import load_shipped

import derive
from cso_codegen import Robot
from derive import RobotDescription

pytest.importorskip("pinocchio", reason="the referee needs Pinocchio (pip package 'pin')")

from pinocchio_reference import (  # noqa: E402
    Reference,
    angular_rate_map,
    rotation_of,
    time_pinocchio_batch,
)

TOL = 1e-9
STATE_COUNT = 200
SEED = 20060601
ROBOTS = sorted(derive.shipped_descriptions())


@dataclass(frozen=True)
class Case:
    """One shipped robot: description, generated functions, referee, random states."""

    desc: RobotDescription
    robot: Robot
    ref: Reference
    q: np.ndarray
    qd: np.ndarray


def random_states(desc: RobotDescription, count: int, seed: int) -> tuple[np.ndarray, ...]:
    """Revolute angles over the whole circle, prismatic joints within their limits,
    velocities within the joints' limits."""
    rng = np.random.default_rng(seed)
    speed = np.array([joint.velocity_limit for joint in desc.joints])
    low = np.array([-math.pi if j.revolute else j.lower for j in desc.joints])
    high = np.array([math.pi if j.revolute else j.upper for j in desc.joints])
    q = rng.uniform(low, high, size=(count, desc.dof))
    qd = rng.uniform(-speed, speed, size=(count, desc.dof))
    return q, qd


@pytest.fixture(scope="module", params=ROBOTS)
def case(request) -> Case:
    desc, robot = load_shipped(request.param)
    q, qd = random_states(desc, STATE_COUNT, SEED)
    return Case(desc, robot, Reference.from_description(desc), q, qd)


def over_states(fn, *arrays: np.ndarray) -> np.ndarray:
    """Stack ``fn`` evaluated row by row over (N, n) arrays."""
    return np.stack([fn(*row) for row in zip(*arrays, strict=True)])


def assert_agree(ours: np.ndarray, theirs: np.ndarray, what: str) -> None:
    assert ours.shape == theirs.shape, f"{what}: shape {ours.shape} vs {theirs.shape}"
    np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=TOL, err_msg=what)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles to (-π, π]."""
    return np.angle(np.exp(1j * angle))


def test_inertia_matches_crba(case: Case) -> None:
    assert_agree(case.robot.inertia.batch(case.q), over_states(case.ref.inertia, case.q),
                 "H vs crba")


def test_coriolis_and_gravity_match_rnea(case: Case) -> None:
    ours = (np.einsum("nij,nj->ni", case.robot.coriolis.batch(case.q, case.qd), case.qd)
            + case.robot.gravity.batch(case.q))
    theirs = over_states(case.ref.coriolis_gravity, case.q, case.qd)
    assert_agree(ours, theirs, "C qd + g vs rnea(q, qd, 0)")


def test_coriolis_velocity_matches_rnea(case: Case) -> None:
    """The generated C(q, q̇) q̇ (formed without C) against RNEA(q, q̇, 0) − g."""
    ours = (case.robot.coriolis_velocity.batch(case.q, case.qd)
            + case.robot.gravity.batch(case.q))
    theirs = over_states(case.ref.coriolis_gravity, case.q, case.qd)
    assert_agree(ours, theirs, "C qd (coriolis_velocity) + g vs rnea(q, qd, 0)")


def test_gravity_matches_generalized_gravity(case: Case) -> None:
    assert_agree(case.robot.gravity.batch(case.q), over_states(case.ref.gravity, case.q),
                 "g vs computeGeneralizedGravity")


def test_coriolis_matrix_matches_entrywise(case: Case) -> None:
    assert_agree(case.robot.coriolis.batch(case.q, case.qd),
                 over_states(case.ref.coriolis, case.q, case.qd),
                 "C vs computeCoriolisMatrix")


def test_hdot_minus_2c_is_skew_symmetric(case: Case) -> None:
    """Property 2 with the exact Ḣ of Pinocchio's RNEA derivatives."""
    count = 100
    C = case.robot.coriolis.batch(case.q[:count], case.qd[:count])
    H_dot = over_states(case.ref.inertia_rate, case.q[:count], case.qd[:count])
    N = H_dot - 2.0 * C
    assert_agree(N + np.swapaxes(N, 1, 2), np.zeros_like(N), "(H_dot - 2C) + its transpose")
    assert np.abs(N).max() > 1e-3, "N vanishes: the check would be empty"


def test_tool_frame_matches_frame_placement(case: Case) -> None:
    ours = case.robot.fk.batch(case.q)
    placements = [case.ref.tool_placement(q) for q in case.q]
    position = np.stack([p.translation for p in placements])
    task = case.desc.task
    if task.startswith("planar"):
        assert_agree(ours[:, :2], position[:, :2], "tool point (px, py) vs oMf")
        np.testing.assert_allclose(position[:, 2], 0.0, rtol=0.0, atol=TOL,
                                   err_msg="tool point leaves the plane")
        if task == "planar":
            angle = np.array([math.atan2(p.rotation[1, 0], p.rotation[0, 0])
                              for p in placements])
            assert_agree(wrap(ours[:, 2] - angle), np.zeros(len(angle)),
                         "phi vs oMf rotation")
        return
    assert_agree(ours[:, :3], position, "tool point p vs oMf")
    if task in ("spatial_zyz", "spatial_rpy"):
        rep = task.split("_")[1]
        rebuilt = np.stack([rotation_of(rep, x[3:]) for x in ours])
        assert_agree(rebuilt, np.stack([p.rotation for p in placements]),
                     f"R({rep} angles of fk) vs oMf rotation")


def test_jacobian_matches_geometric_jacobian(case: Case) -> None:
    ours = case.robot.jacobian.batch(case.q)
    theirs = over_states(case.ref.tool_jacobian, case.q)
    task = case.desc.task
    if task.startswith("planar"):
        assert_agree(ours[:, :2, :], theirs[:, :2, :], "J (px, py rows) vs LOCAL_WORLD_ALIGNED v")
        if task == "planar":
            assert_agree(ours[:, 2, :], theirs[:, 5, :], "J (phi row) vs LOCAL_WORLD_ALIGNED w_z")
        return
    assert_agree(ours[:, :3, :], theirs[:, :3, :], "J (p rows) vs LOCAL_WORLD_ALIGNED v")
    if task in ("spatial_zyz", "spatial_rpy"):
        rep = task.split("_")[1]
        x = case.robot.fk.batch(case.q)
        # away from the representation singularity, where T(φ)⁻¹ is bounded
        keep = case.robot.singularity.batch(case.q)[1][:, 0] > 0.05
        assert keep.sum() >= 100
        omega = np.stack([angular_rate_map(rep, xi[3:]) @ Ji[3:]
                          for xi, Ji in zip(x[keep], ours[keep])])
        assert_agree(omega, theirs[keep, 3:, :], "T(phi) J_A (angle rows) vs w")


def _joint(desc: RobotDescription, index: int, **changes) -> RobotDescription:
    joints = list(desc.joints)
    joints[index] = dataclasses.replace(joints[index], **changes)
    return dataclasses.replace(desc, joints=tuple(joints))


def _tool(desc: RobotDescription, delta: float) -> RobotDescription:
    xyz = (desc.tool_xyz[0] + delta,) + tuple(desc.tool_xyz[1:])
    return dataclasses.replace(desc, tool_xyz=xyz)


def _h(ref: Reference, case: Case) -> np.ndarray:
    return over_states(ref.inertia, case.q) - case.robot.inertia.batch(case.q)


def _g(ref: Reference, case: Case) -> np.ndarray:
    return over_states(ref.gravity, case.q) - case.robot.gravity.batch(case.q)


def _tool_point(ref: Reference, case: Case) -> np.ndarray:
    rows = 2 if case.desc.task.startswith("planar") else 3
    position = np.stack([ref.tool_placement(q).translation[:rows] for q in case.q])
    return position - case.robot.fk.batch(case.q)[:, :rows]


# Joint 1 (the second joint) in every robot: its link loads gravity and the inertia
# (the A465 waist's COM lies on its vertical axis, so its mass would change nothing).
MUTATIONS = {
    "mass": (lambda d: _joint(d, 1, mass=d.joints[1].mass * 1.01), _h),
    "com": (lambda d: _joint(d, 1, com=(d.joints[1].com[0] + 1e-3,) + d.joints[1].com[1:]),
            _g),
    "inertia": (lambda d: _joint(d, 1, inertia=tuple(tuple(1.01 * v for v in row)
                                                     for row in d.joints[1].inertia)), _h),
    "rotor_inertia": (lambda d: _joint(d, 1, rotor_inertia=d.joints[1].rotor_inertia + 1e-3),
                      _h),
    "tool": (lambda d: _tool(d, 1e-3), _tool_point),
    "gravity": (lambda d: dataclasses.replace(d, gravity=d.gravity * 1.001), _g),
}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_referee_detects_a_wrong_parameter(case: Case, mutation: str) -> None:
    mutate, error = MUTATIONS[mutation]
    # a URDF robot is rebuilt from the (mutated) description, not from its file
    wrong = Reference.from_description(mutate(case.desc), from_urdf=False)
    assert np.abs(error(wrong, case)).max() > 1e3 * TOL, f"{mutation} change went unnoticed"


def test_description_and_urdf_builders_agree() -> None:
    """Pinocchio's URDF parser and our URDF import give the same model."""
    for name in ROBOTS:
        desc = derive.load_description(derive.shipped_descriptions()[name])
        if desc.chain != "urdf":
            continue
        from_file = Reference.from_description(desc)
        from_ours = Reference.from_description(desc, from_urdf=False)
        q, qd = random_states(desc, 50, SEED)
        for qi, qdi in zip(q, qd):
            assert_agree(from_ours.inertia(qi), from_file.inertia(qi), f"{name}: H")
            assert_agree(from_ours.coriolis_gravity(qi, qdi), from_file.coriolis_gravity(qi, qdi),
                         f"{name}: rnea")
            assert_agree(from_ours.tool_placement(qi).homogeneous,
                         from_file.tool_placement(qi).homogeneous, f"{name}: tool")


def test_time_pinocchio_batch_reports_each_quantity(case: Case) -> None:
    seconds = time_pinocchio_batch(case.desc, (case.q[:10], case.qd[:10]))
    assert sorted(seconds) == ["C", "C_qd", "H", "g"]
    assert all(math.isfinite(s) and s >= 0.0 for s in seconds.values())
