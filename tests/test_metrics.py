"""The experiment's metrics (printed table, metrics.json) on series with known answers.

Every expected value below is worked out by hand from the series written here, not
computed by the code under test.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from cso_codegen.runtime.experiment.definition import paper_experiment
from cso_codegen.runtime.loop.run import compute_metrics

MM = 1e-3


def _series():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    tracking = np.array([[3.0, 0.0], [-4.0, 2.0], [0.0, 2.0], [0.5, -2.0], [-0.5, 2.0]]) * MM
    z = np.array([[1.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [-1.0, 3.0], [0.0, -4.0]]) * 0.1 * MM
    u = np.array([[0.0, 1.0], [2.0, 1.0], [1.0, -1.0], [1.0, -1.0], [-3.0, 0.0]])
    return {"t": t, "tracking_error": tracking, "z": z, "u": u,
            "saturated": np.array([[False, True], [False, False], [False, True],
                                   [False, False], [False, False]]),
            "q": np.array([[0.1, 0.2]] * 5), "qd": np.array([[0.5, -1.5]] + [[0.0, 0.0]] * 4),
            "conditioning": np.array([0.4, 0.3, 0.25, 0.35, 0.5])}


@pytest.fixture(scope="module")
def metrics():
    experiment = replace(paper_experiment(), settle_time=2.0, position_band=2.5 * MM)
    plant = SimpleNamespace(lower=np.array([-1.0, -1.0]), upper=np.array([1.0, 1.0]))
    return compute_metrics(_series(), experiment, plant, np.array([False, False]))


def test_rms_is_the_root_mean_square(metrics):
    # axis 1: (9 + 16 + 0 + 0.25 + 0.25) / 5 = 5.1 mm²; axis 2: 4 · 4 / 5 = 3.2 mm²
    rms = metrics["tracking_error"]["rms"]
    assert rms == pytest.approx([np.sqrt(5.1) * MM, np.sqrt(3.2) * MM], rel=1e-12)
    # (the mean absolute value would be 1.6 mm and 1.6 mm)


def test_error_statistics_of_the_tracking_error(metrics):
    te = metrics["tracking_error"]
    assert te["max_abs"] == pytest.approx([4.0 * MM, 2.0 * MM], rel=1e-12)
    assert te["max_abs_after_settle"] == pytest.approx([0.5 * MM, 2.0 * MM], rel=1e-12)
    assert te["final"] == pytest.approx([-0.5 * MM, 2.0 * MM], rel=1e-12)
    # |e| < 2.5 mm: axis 1 at samples 2, 3, 4 (0, 0.5, 0.5 mm) -> 3/5; axis 2 always -> 1
    assert te["share_inside_band"] == pytest.approx([0.6, 1.0])
    assert te["share_all_inside_band"] == pytest.approx(0.6)


def test_observation_error_is_computed_from_z(metrics):
    oe = metrics["observation_error"]
    # z axis 1: 4 · 0.01 / 5 = 0.008 mm²; axis 2: (9 + 16) · 0.01 / 5 = 0.05 mm²
    assert oe["rms"] == pytest.approx([np.sqrt(0.008) * MM, np.sqrt(0.05) * MM], rel=1e-12)
    assert oe["max_abs"] == pytest.approx([0.1 * MM, 0.4 * MM], rel=1e-12)
    assert oe["max_abs_after_settle"] == pytest.approx([0.1 * MM, 0.4 * MM], rel=1e-12)
    assert oe["final"] == pytest.approx([0.0, -0.4 * MM], abs=1e-15)


def test_input_and_joint_measures(metrics):
    inp = metrics["input"]
    assert inp["min"] == [-3.0, -1.0] and inp["max"] == [2.0, 1.0]
    # Σ|Δu| over 4 s: joint 1: 2 + 1 + 0 + 4 = 7; joint 2: 0 + 2 + 0 + 1 = 3
    assert inp["total_variation_per_second"] == pytest.approx([7 / 4, 3 / 4])
    assert inp["saturation_count"] == 2 and inp["saturation_count_per_joint"] == [0, 2]
    joints = metrics["joints"]
    assert joints["inside_limits"] is True
    assert joints["max_speed"] == pytest.approx([0.5, 1.5])
    assert joints["min_conditioning"] == pytest.approx(0.25)
    assert metrics["band"] == pytest.approx([2.5 * MM, 2.5 * MM])
