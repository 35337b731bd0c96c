"""The desired trajectory: a rest-to-rest quintic per coordinate, held after t_f."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cso_codegen.runtime.experiment.trajectory import QuinticTrajectory

PAPER = QuinticTrajectory((0.406, 0.305, 0.0), (0.45, 0.35, np.radians(45.0)), 15.0)


def test_endpoints_rest_to_rest():
    x0, v0, a0 = PAPER.sample(0.0)
    xf, vf, af = PAPER.sample(PAPER.t_final)
    np.testing.assert_array_equal(x0, PAPER.start)
    np.testing.assert_allclose(xf, PAPER.goal, rtol=0, atol=1e-15)
    for zero in (v0, a0, vf, af):
        np.testing.assert_array_equal(zero, np.zeros(3))


def test_held_before_start_and_after_t_final():
    x, v, a = PAPER.sample(np.array([-1.0, 15.0, 15.5, 16.0, 100.0]))
    np.testing.assert_array_equal(x[0], PAPER.start)
    np.testing.assert_allclose(x[1:], np.tile(PAPER.goal, (4, 1)), rtol=0, atol=1e-15)
    assert not v.any() and not a.any()


def test_midpoint_closed_form():
    """At τ = 1/2: x_d is halfway, ẋ_d = 15/8 Δ/t_f (the peak), ẍ_d = 0."""
    x, v, a = PAPER.sample(7.5)
    delta = np.subtract(PAPER.goal, PAPER.start)
    np.testing.assert_allclose(x, np.add(PAPER.start, delta / 2), rtol=1e-15)
    np.testing.assert_allclose(v, 15 / 8 * delta / 15.0, rtol=1e-14)
    np.testing.assert_allclose(a, 0.0, atol=1e-17)


def test_derivatives_against_central_differences():
    t = np.linspace(0.05, 14.95, 300)
    h = 1e-4
    x, v, a = PAPER.sample(t)
    xp, vp, _ = PAPER.sample(t + h)
    xm, vm, _ = PAPER.sample(t - h)
    # central differences: error h²/6 x⃛ ≈ 1e-9 of the peak derivative here
    np.testing.assert_allclose(v, (xp - xm) / (2 * h), rtol=0, atol=1e-10)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), rtol=0, atol=1e-10)


def test_scalar_and_vector_calls_agree():
    t = np.array([0.0, 3.3, 7.5, 14.9, 15.0, 20.0])
    x, v, a = PAPER.sample(t)
    assert x.shape == v.shape == a.shape == (6, 3)
    for i, ti in enumerate(t):
        xs, vs, as_ = PAPER.sample(float(ti))
        assert xs.shape == (3,)
        np.testing.assert_array_equal(xs, x[i])
        np.testing.assert_array_equal(vs, v[i])
        np.testing.assert_array_equal(as_, a[i])


coordinate = st.floats(-2.0, 2.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=6),
       st.floats(0.1, 100.0))
def test_monotone_between_the_ends(pairs, t_final):
    start, goal = zip(*pairs)
    traj = QuinticTrajectory(start, goal, t_final)
    t = np.linspace(0.0, t_final, 201)
    x, v, _ = traj.sample(t)
    delta = np.subtract(goal, start)
    # x_d moves monotonically from start to goal: v has the sign of Δ, never overshoots
    assert np.all(v * delta >= -1e-15)
    low, high = np.minimum(start, goal), np.maximum(start, goal)
    assert np.all(x >= low - 1e-12) and np.all(x <= high + 1e-12)
    np.testing.assert_allclose(np.max(np.abs(v), axis=0), 15 / 8 * np.abs(delta) / t_final,
                               rtol=1e-3, atol=1e-15)


@pytest.mark.parametrize("args, text", [
    (((0.0, 1.0), (1.0,), 1.0), "same length"),
    (((0.0,), (1.0,), 0.0), "t_final"),
    (((0.0,), (1.0,), -2.0), "t_final"),
    (((0.0,), (float("nan"),), 1.0), "finite"),
])
def test_rejects_bad_definitions(args, text):
    with pytest.raises(ValueError, match=text):
        QuinticTrajectory(*args)


def test_is_frozen():
    with pytest.raises(AttributeError):
        PAPER.t_final = 3.0
