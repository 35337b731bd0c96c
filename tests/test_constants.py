"""Constants as published: right angles written with 10+ decimals snap to k·π/2
(derive.transforms), and the referee, Pinocchio reading the published numbers with its
own URDF parser, still agrees to 1e-9 with the model derived from the snapped ones."""

from __future__ import annotations

import math
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from derive.transforms import printed_decimals, quarter_turns

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"


@pytest.mark.parametrize(("literal", "turns"), [
    ("1.57079632679", 1), ("-1.57079632679", -1), ("3.14159265359", 2),
    ("4.71238898038", 3), ("1.5707963268", 1), ("1.5707963267948966", 1),
    ("0", 0), ("-0.0", 0),
])
def test_published_right_angles_snap(literal, turns):
    assert quarter_turns(float(literal)) == turns


@pytest.mark.parametrize("literal", [
    "1.570796327",  # nine decimals, 3.2e-10 off: kept as written
    "1.5707963", "1.57",
    "1.57079632678", "-1.5707963267997933", "0.649262481663582",
])
def test_other_literals_are_kept(literal):
    assert quarter_turns(float(literal)) is None


def test_printed_decimals_reads_the_shortest_repr():
    assert printed_decimals(1.57079632679) == 11
    assert printed_decimals(0.5) == 1
    assert printed_decimals(1e-05) == 5
    assert printed_decimals(2.5e-12) == 13
    assert printed_decimals(3.0) == 0


def test_snapped_rotations_are_exact():
    from derive.transforms import rpy_matrix

    R = rpy_matrix((1.57079632679, 0.0, 3.14159265359))
    assert all(v in (0.0, 1.0, -1.0) for row in R for v in row)
    assert math.cos(1.57079632679) != 0.0  # what the crumbs would have been


@pytest.mark.skipif(not UR5.is_file(), reason="example-robot-data is not installed")
def test_ur5_as_published_agrees_with_pinocchio_reading_the_urdf(tmp_path):
    """UR5 writes π/2 as 1.57079632679: the model uses exact right angles, Pinocchio the
    literal; H, C q̇ + g and g agree to 1e-9 (absolute, SI), the referee's tolerance."""
    pin = pytest.importorskip("pinocchio")
    import derive
    from cso_codegen import load_robot
    from cso_codegen.codegen.emit import write_tree
    from derive.__main__ import _Clock, generate

    desc = derive.load_description(UR5)
    write_tree(tmp_path, generate([UR5], _Clock(quiet=True)))
    robot = load_robot(desc.name, root=tmp_path)
    model = pin.buildModelFromUrdf(str(UR5))
    assert model.nq == desc.dof  # all revolute: q is the configuration as it is
    data = model.createData()
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(50):
        q, qd = rng.uniform(-math.pi, math.pi, 6), rng.uniform(-3, 3, 6)
        H = np.triu(pin.crba(model, data, q))
        H = H + np.triu(H, 1).T
        worst = max(worst, np.abs(robot.inertia(q) - H).max(),
                    np.abs(robot.nonlinear_effects(q, qd)
                           - pin.nonLinearEffects(model, data, q, qd)).max(),
                    np.abs(robot.gravity(q) - pin.computeGeneralizedGravity(model, data, q)).max())
    assert worst < 1e-9
    assert worst > 0.0  # the two robots do differ (by the snapped 4.9e-12 rad)
