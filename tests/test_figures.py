"""Figures in the task's own names, a readable error band, a visible error in animations."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from cso_codegen.runtime.show import plots
from cso_codegen.runtime.show.animate import auto_magnification


def _result(names, units):
    t = np.linspace(0.0, 4.0, 401)
    n = len(names)
    error = np.outer(np.exp(-3 * t), 0.02 * np.ones(n)) + 2e-4 * np.sin(7 * t)[:, None]
    series = {"t": t, "x": error + 0.3, "x_d": np.full((len(t), n), 0.3),
              "tracking_error": error, "z": 0.5 * error, "u": np.zeros((len(t), n))}
    band = [1e-3 if u == "m" else math.radians(0.5) for u in units]
    metrics = {"task_names": names, "units": {"task": units}, "band": band}
    return SimpleNamespace(series=series, metrics=metrics,
                           variant=SimpleNamespace(label="observer"))


def test_panels_carry_the_manifest_names(tmp_path, monkeypatch):
    """rrp_arm's third coordinate is pz, not φ: every panel is named by the manifest."""
    seen = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.append(fig) or path)
    result = _result(["px", "py", "pz"], ["m", "m", "m"])
    plots.fig3_tracking(result, tmp_path / "a.png")
    plots.fig4_errors(result, tmp_path / "b.png")
    titles = [ax.get_title(loc="left") for fig in seen for ax in fig.axes]
    assert any("p_z" in t for t in titles) and not any(r"\phi" in t for t in titles)
    assert "(c) $p_z$" in titles and r"(e) $\Delta p_z$" in titles


def test_six_axis_names_not_x1_to_x6():
    names = ["px", "py", "pz", "roll", "pitch", "q:panda_joint3"]
    tex = [plots.coordinate_tex(n) for n in names]
    assert tex == ["p_x", "p_y", "p_z", r"\mathrm{roll}", r"\mathrm{pitch}",
                   r"q_\mathrm{panda\_joint3}"]
    assert plots._names(_result(names, ["m"] * 3 + ["rad"] * 3), 6) == tex
    assert plots._names(SimpleNamespace(metrics={}), 2) == ["x_1", "x_2"]


def test_error_axes_are_linear_inside_twice_the_band(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: seen.append(fig) or path)
    result = _result(["px", "phi"], ["m", "rad"])
    plots.fig4_errors(result, tmp_path / "b.png")
    axes = seen[0].axes
    assert [ax.get_yscale() for ax in axes] == ["symlog"] * 4
    assert axes[0].yaxis.get_transform().linthresh == pytest.approx(2.0)  # 2 × 1 mm
    assert axes[2].yaxis.get_transform().linthresh == pytest.approx(1.0)  # 2 × 0.5°
    ticks = axes[0].get_yticks()
    assert {-1.0, 0.0, 1.0, 10.0} <= set(np.round(ticks, 9))  # the band and 20 mm's decade


def _path(error: float, span: float = 0.044, n: int = 2001):
    t = np.linspace(0.0, 16.0, n)
    desired = np.stack([0.406 + span * t / 16, 0.305 + span * t / 16], axis=1)
    actual = desired + error * np.stack([np.sin(3 * t), np.cos(3 * t)], axis=1)
    actual[t < 1.0] += 0.02  # the start-up transient is not what sets M
    return t, actual, desired


def test_auto_magnification_shows_a_millimetre():
    t, actual, desired = _path(0.8e-3)
    # zoom half-width 0.55·44 mm + 5 mm = 29.2 mm; a tenth of it over 0.8 mm is 3.65 → 2
    assert auto_magnification(t, actual, desired, True, 0.7) == 2.0
    t, actual, desired = _path(0.1e-3)
    assert auto_magnification(t, actual, desired, True, 0.7) == 20.0   # 29.2 → 20
    t, actual, desired = _path(1e-9)
    assert auto_magnification(t, actual, desired, True, 0.7) == 1000.0  # the cap
    t, actual, desired = _path(0.0)
    assert auto_magnification(t, actual, desired, True, 0.7) == 1.0
    t, actual, desired = _path(0.1)  # an error larger than the zoom: never below 1
    assert auto_magnification(t, actual, desired, True, 0.7) == 1.0
    t, actual, desired = _path(1e-3)
    # 3D: 2 % of a 0.9 m reach over 1 mm is 18 → 10
    assert auto_magnification(t, actual, desired, False, 0.9) == 10.0
