"""Batch inputs are checked against the manifest's shapes, by one rule in both backends
(issue 26, point 2: a compiled fk.batch of an (1,) array read past its 8-byte buffer)."""

from __future__ import annotations

import numpy as np
import pytest
from toolchain import needs_compiler

from cso_codegen.runtime.load.loader import InputShapeError, batch_rows, load_robot

BAD = [np.array([0.5]), np.zeros((4, 2)), np.zeros((4, 3, 1)), np.zeros((0, 3)),
       np.zeros((2, 4)), np.zeros(4), np.float64(0.5)]


@pytest.fixture(scope="module", params=["serialized", pytest.param("compiled",
                                                                   marks=needs_compiler)])
def robot(request):
    return load_robot("a465_planar", backend=request.param)


@pytest.mark.parametrize("arg", BAD, ids=[str(np.shape(a)) for a in BAD])
def test_a_wrong_shaped_batch_input_is_refused_by_name(robot, arg):
    with pytest.raises(InputShapeError, match=r"^fk\.batch: input q: must have shape "
                                              r"\(N, 3\) with N >= 1, or one state as \(3,\); "
                                              r"got "):
        robot.fk.batch(arg)


def test_good_shapes_agree_between_the_forms(robot):
    q = np.array([[0.1, 0.2, 0.3], [0.3, -0.2, 0.1]])
    many = robot.fk.batch(q)
    np.testing.assert_allclose(robot.fk.batch(q[0]), many[:1], rtol=0, atol=0)
    assert many.shape == (2, 3)
    # two inputs must agree on N
    with pytest.raises(InputShapeError, match="input qd has 1 states, the first input 2"):
        robot.coriolis.batch(q, q[:1])


def test_the_rule_for_matrix_and_scalar_ports():
    m = np.arange(6.0).reshape(2, 3)  # one 2x3 state
    np.testing.assert_array_equal(batch_rows("f", "A", 2, 3, m), [m.T.ravel()])
    np.testing.assert_array_equal(batch_rows("f", "A", 2, 3, m[None]), [m.T.ravel()])
    assert batch_rows("f", "t", 1, 1, np.arange(5.0)).shape == (5, 1)
    with pytest.raises(InputShapeError, match=r"input A: must have shape \(N, 6\) or "
                                              r"\(N, 2, 3\), N >= 1, or one state as \(6,\) or "
                                              r"\(2, 3\); got \(3, 2\)"):
        batch_rows("f", "A", 2, 3, m.T)
