"""Pinocchio as referee: the generated model against an independent rigid-body library.

For every shipped robot, at random states, the generated functions (loaded from
``generated/`` as the runtime loads them) must agree with Pinocchio run on a model built
from the description alone (`pinocchio_reference`): H against `crba`, C q̇ + g against
RNEA at zero acceleration (viscous friction D q̇ is ours only, so `inverse_dynamics` is not
compared), g against `computeGeneralizedGravity`, C entrywise against
`computeCoriolisMatrix` (both are the Christoffel-symbol C, so they must be equal, not only
C q̇), the tool point against the frame placement, and the analytical Jacobian's rows
against the geometric Jacobian's x, y linear and z angular rows, which coincide for a
planar arm. A last test shows that a small error in any parameter breaks the agreement.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

import derive
from cso_codegen import Robot, load_robot
from derive import RobotDescription

pytest.importorskip("pinocchio", reason="the referee needs Pinocchio (pip package 'pin')")

from pinocchio_reference import Reference, time_pinocchio_batch  # noqa: E402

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
    """Angles over the whole circle, velocities within the joints' limits."""
    rng = np.random.default_rng(seed)
    speed = np.array([joint.velocity_limit for joint in desc.joints])
    q = rng.uniform(-math.pi, math.pi, size=(count, desc.dof))
    qd = rng.uniform(-speed, speed, size=(count, desc.dof))
    return q, qd


@pytest.fixture(scope="module", params=ROBOTS)
def case(request) -> Case:
    desc = derive.load_description(derive.shipped_descriptions()[request.param])
    q, qd = random_states(desc, STATE_COUNT, SEED)
    return Case(desc, load_robot(desc.name), Reference.from_description(desc), q, qd)


def over_states(fn: Callable[..., np.ndarray], *arrays: np.ndarray) -> np.ndarray:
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


def test_gravity_matches_generalized_gravity(case: Case) -> None:
    assert_agree(case.robot.gravity.batch(case.q), over_states(case.ref.gravity, case.q),
                 "g vs computeGeneralizedGravity")


def test_coriolis_matrix_matches_entrywise(case: Case) -> None:
    assert_agree(case.robot.coriolis.batch(case.q, case.qd),
                 over_states(case.ref.coriolis, case.q, case.qd),
                 "C vs computeCoriolisMatrix")


def test_tool_point_matches_frame_placement(case: Case) -> None:
    ours = case.robot.fk.batch(case.q)
    placements = [case.ref.tool_placement(q) for q in case.q]
    position = np.stack([p.translation for p in placements])
    assert_agree(ours[:, :2], position[:, :2], "tool point (px, py) vs oMf")
    np.testing.assert_allclose(position[:, 2], 0.0, rtol=0.0, atol=TOL,
                               err_msg="tool point leaves the plane")
    if case.desc.task == "planar":
        angle = np.array([math.atan2(p.rotation[1, 0], p.rotation[0, 0]) for p in placements])
        assert_agree(wrap(ours[:, 2] - angle), np.zeros(len(angle)), "phi vs oMf rotation")


def test_jacobian_matches_geometric_jacobian(case: Case) -> None:
    ours = case.robot.jacobian.batch(case.q)
    theirs = over_states(case.ref.tool_jacobian, case.q)
    assert_agree(ours[:, :2, :], theirs[:, :2, :], "J (px, py rows) vs LOCAL_WORLD_ALIGNED v")
    if case.desc.task == "planar":
        assert_agree(ours[:, 2, :], theirs[:, 5, :], "J (phi row) vs LOCAL_WORLD_ALIGNED w_z")


def _joint0(desc: RobotDescription, **changes) -> RobotDescription:
    joints = (dataclasses.replace(desc.joints[0], **changes),) + desc.joints[1:]
    return dataclasses.replace(desc, joints=joints)


def _last_length(desc: RobotDescription, delta: float) -> RobotDescription:
    last = dataclasses.replace(desc.joints[-1], length=desc.joints[-1].length + delta)
    return dataclasses.replace(desc, joints=desc.joints[:-1] + (last,))


def _h(ref: Reference, case: Case) -> np.ndarray:
    return over_states(ref.inertia, case.q) - case.robot.inertia.batch(case.q)


def _g(ref: Reference, case: Case) -> np.ndarray:
    return over_states(ref.gravity, case.q) - case.robot.gravity.batch(case.q)


def _tool(ref: Reference, case: Case) -> np.ndarray:
    position = np.stack([ref.tool_placement(q).translation[:2] for q in case.q])
    return position - case.robot.fk.batch(case.q)[:, :2]


MUTATIONS = {
    "mass": (lambda d: _joint0(d, mass=d.joints[0].mass * 1.01), _h),
    "com": (lambda d: _joint0(d, com=(d.joints[0].com[0] + 1e-3, 0.0, 0.0)), _g),
    "inertia": (lambda d: _joint0(d, inertia=tuple(tuple(1.01 * v for v in row)
                                                   for row in d.joints[0].inertia)), _h),
    "rotor_inertia": (lambda d: _joint0(d, rotor_inertia=d.joints[0].rotor_inertia + 1e-3),
                      _h),
    "length": (lambda d: _last_length(d, 1e-3), _tool),
    "gravity": (lambda d: dataclasses.replace(d, gravity=d.gravity * 1.001), _g),
}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_referee_detects_a_wrong_parameter(case: Case, mutation: str) -> None:
    mutate, error = MUTATIONS[mutation]
    wrong = Reference.from_description(mutate(case.desc))
    assert np.abs(error(wrong, case)).max() > 1e3 * TOL, f"{mutation} change went unnoticed"


def test_time_pinocchio_batch_reports_each_quantity(case: Case) -> None:
    seconds = time_pinocchio_batch(case.desc, (case.q[:10], case.qd[:10]))
    assert sorted(seconds) == ["C", "C_qd", "H", "g"]
    assert all(math.isfinite(s) and s >= 0.0 for s in seconds.values())
