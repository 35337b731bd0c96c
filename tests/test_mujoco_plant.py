"""MuJoCo as a second plant (`runtime.mujoco_plant`): the same ODE, the same loop.

- Without Coulomb friction both plants integrate the same smooth dynamics under the same
  held input: MuJoCo's implicitfast converges to the native RK4 solution at first order
  in its time step (halving the step halves the difference).
- The motor torque is torque_per_volt · sat(u) on both; MuJoCo's reading is quantised to
  the same encoder counts.
- Stick-slip: with the exported (stiff) friction settings a joint held below f_c creeps
  at < 1e-5 rad/s; with MuJoCo's defaults at 1e-3 … 1e-1 rad/s (soft against exact).
- Closed loop: on a 3 s cut of the paper's experiment the paper's metrics agree within
  the band stated in `BAND`; MuJoCo's default friction settings fall outside it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from generated_robots import load_shipped

from cso_codegen import load_robot
from cso_codegen.runtime.experiment.definition import paper_experiment
from cso_codegen.runtime.loop.plant import Plant
from cso_codegen.runtime.loop.run import run_experiment

pytest.importorskip("mujoco", reason="the second plant needs MuJoCo (pip 'mujoco')")

from cso_codegen.runtime.loop.mujoco_plant import MujocoPlant, creep_speed, mid_range, run_on_mujoco

Q0 = np.radians([90.0, -90.0, 0.0])


def _inputs(k: int) -> np.ndarray:
    t = k * 1e-3
    return np.array([2.5 + np.sin(7 * t), 2.0 + 1.5 * np.cos(5 * t), 0.3 * np.sin(11 * t)])


def _open_loop(robot, timestep, samples=300, coulomb=False):
    native = Plant(robot, coulomb=coulomb, quantize=False)
    mj = MujocoPlant(robot, coulomb=coulomb, quantize=False, timestep=timestep)
    native.reset(Q0)
    mj.reset(Q0)
    for k in range(samples):
        native.step(_inputs(k))
        mj.step(_inputs(k))
    return native, mj


@pytest.fixture(scope="module")
def robot():
    return load_robot("a465_planar")


@pytest.mark.parametrize("name", ["a465_planar", "two_link_planar", "a465", "rrp_arm"])
def test_without_friction_mujoco_converges_to_the_native_plant_at_first_order(name):
    _, shipped = load_shipped(name)
    n = shipped.dof
    q0 = mid_range(shipped)
    errors = []
    for h in (1e-4, 5e-5):
        native = Plant(shipped, coulomb=False, quantize=False)
        mj = MujocoPlant(shipped, coulomb=False, quantize=False, timestep=h)
        native.reset(q0)
        mj.reset(q0)
        for k in range(300):
            u = 2.0 * np.sin((5.0 + np.arange(n)) * k * 1e-3 + np.arange(n))
            native.step(u)
            mj.step(u)
        errors.append(np.abs(native.q - mj.q).max())
    assert errors[0] < 5e-4, errors  # rad or m after 0.3 s of a driven, falling arm
    assert 1.9 < errors[0] / errors[1] < 2.1, errors


def test_motor_torque_and_encoder_reading(robot):
    native, mj = _open_loop(robot, None, samples=5, coulomb=True)
    u = np.array([12.0, -3.0, -11.0])  # two joints beyond the ±10 V amplifier
    native.step(u)
    mj.step(u)
    expected = mj.torque_per_volt * np.clip(u, -10.0, 10.0)
    np.testing.assert_array_equal(native.tau_joint, expected)
    np.testing.assert_allclose(mj.tau_joint, expected, rtol=1e-15)
    quantised = MujocoPlant(robot)
    counts = np.array([100000.0, -100000.0, 7.0])
    quantised.reset((counts + np.array([0.7, -0.7, 0.3])) * quantised.resolution)
    np.testing.assert_allclose(quantised.measure() / quantised.resolution,
                               counts + np.array([1.0, -1.0, 0.0]), rtol=0, atol=1e-6)


def test_stiff_friction_settings_stop_the_creep_of_stuck_joints(robot):
    stiff = creep_speed(robot)
    default = creep_speed(robot, solref="mujoco", solimp="mujoco")
    assert np.all(stiff < 1e-5), stiff
    assert np.all(default > 1e-3), default


# The band of the 3 s check (measured: max |e| after 2 s 0.175/0.555/0.192 native against
# 0.177/0.575/0.195 MuJoCo [mm, mm, deg]; RMS equal to 1 %; in band 82.4 % against 82.3 %):
BAND = {"max_after_settle": 0.10, "rms": 0.02, "in_band": 0.01, "variation": 0.10}


def _agree(a: dict, b: dict) -> dict:
    ta, tb = a["tracking_error"], b["tracking_error"]

    def rel(x, y):
        return float(np.max(np.abs(np.subtract(x, y)) / np.abs(x)))

    return {
        "max_after_settle": rel(ta["max_abs_after_settle"], tb["max_abs_after_settle"]),
        "rms": rel(ta["rms"], tb["rms"]),
        "in_band": abs(ta["share_all_inside_band"] - tb["share_all_inside_band"]),
        "variation": rel(a["input"]["total_variation_per_second"],
                         b["input"]["total_variation_per_second"]),
    }


def test_paper_metrics_agree_on_both_plants_within_the_stated_band(robot):
    experiment = dataclasses.replace(paper_experiment(), duration=3.0)
    gains = experiment.gains()
    native = run_experiment(experiment, robot=robot, gains=gains)
    mujoco = run_on_mujoco(experiment, native.variant, robot, gains)
    assert mujoco.variant.name == "observer_mujoco"
    agreement = _agree(native.metrics, mujoco.metrics)
    assert all(agreement[k] <= BAND[k] for k in BAND), agreement
    soft = run_experiment(experiment, robot=robot, gains=gains,
                          plant=MujocoPlant(robot, solref="mujoco", solimp="mujoco"))
    off = _agree(native.metrics, soft.metrics)
    assert off["max_after_settle"] > 3 * BAND["max_after_settle"], off


def test_a_missing_mjcf_is_a_clear_error(tmp_path, robot):
    import shutil

    from cso_codegen.runtime.load.artifacts import ArtifactError

    folder = tmp_path / "a465_planar"
    shutil.copytree(robot.artifacts.folder, folder)
    (folder / "a465_planar.mjcf.xml").unlink()
    stale = load_robot("a465_planar", backend="serialized", root=tmp_path)
    with pytest.raises(ArtifactError, match=r"no a465_planar.mjcf.xml .*python -m derive"):
        MujocoPlant(stale)
