"""The firmware's quintic reference (``<robot>_cso_quintic_init/_eval`` in the generated
``<robot>_cso.c``) against the Python one (`QuinticTrajectory.sample`): the same numbers
to the last bit, before, during and after the motion, for every robot.

The C copy is rendered from the firmware template; the Python `quintic` is the one
source of the polynomials, and this test is what keeps the two in step.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from generated_robots import load_shipped
from toolchain import needs_compiler

from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory

pytestmark = needs_compiler

ROBOTS = ("a465", "a465_planar", "rrp_arm", "two_link_planar")


def _c_quintic(robot, start, goal, t_final, times):
    """(x_d, ẋ_d, ẍ_d) per time from the compiled firmware functions."""
    n = robot.dof
    lib = robot.library
    init = getattr(lib, f"{robot.name}_cso_quintic_init")
    init.restype = ctypes.c_int
    evaluate = getattr(lib, f"{robot.name}_cso_quintic_eval")
    evaluate.restype = ctypes.c_int
    traj = (ctypes.c_double * (2 * n + 1))()  # {start[n], delta[n], t_final}
    status = init(traj, (ctypes.c_double * n)(*start), (ctypes.c_double * n)(*goal),
                  ctypes.c_double(t_final))
    assert status == 0
    out = []
    ref = (ctypes.c_double * (3 * n))()  # {x_d[n], xd_dot[n], xd_ddot[n]}
    for t in times:
        assert evaluate(traj, ctypes.c_double(t), ref) == 0  # _CSO_OK
        values = np.array(ref[:])
        out.append((values[:n], values[n:2 * n], values[2 * n:]))
    return out


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("t_final", [15.0, 0.2, 1.0 / 3.0, 2.7])
def test_firmware_quintic_is_the_python_quintic_to_the_last_bit(name, t_final):
    _, robot = load_shipped(name, backend="compiled")
    n = robot.dof
    rng = np.random.default_rng(n)
    start = rng.uniform(-1.0, 1.0, n)
    goal = start + rng.uniform(-0.5, 0.5, n)
    trajectory = QuinticTrajectory(tuple(start), tuple(goal), t_final)
    times = np.concatenate([[-0.1, 0.0], rng.uniform(0.0, t_final, 40),
                            [t_final / 2, t_final, 1.5 * t_final]])
    for t, (x_d, xd_dot, xd_ddot) in zip(times, _c_quintic(robot, start, goal, t_final,
                                                           times)):
        expected = trajectory.sample(t)
        np.testing.assert_array_equal(x_d, expected[0], err_msg=f"x_d at t = {t}")
        np.testing.assert_array_equal(xd_dot, expected[1], err_msg=f"xd_dot at t = {t}")
        np.testing.assert_array_equal(xd_ddot, expected[2], err_msg=f"xd_ddot at t = {t}")
