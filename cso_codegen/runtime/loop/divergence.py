"""What a diverged run leaves to debug: the run up to its last finite sample, and what
blew up first.

A run diverges in one of two ways: the controller refuses a step (`ControlObserver`
raises on a non-finite input or result, or a singular J), or a recorded series goes
non-finite (the compiled loop runs on). Either way the samples before that point are
good data. `truncated_result` keeps them, with their metrics, so `simulate` writes
``metrics.json``, ``timeseries.npz`` and the figures of that part.

`first_blowup` names the part that left its physical range first: the plant (a joint's
velocity beyond ``VELOCITY_FACTOR`` × its velocity limit, or its position beyond
``POSITION_MARGIN`` rad or m outside its limits) or the controller (a commanded input
beyond ``INPUT_FACTOR`` × the voltage limit, or an observation error beyond
``OBSERVATION_LIMIT`` task units), whichever comes first, or the first non-finite
value. The growth that ends in a refusal starts there, well before it.
"""

from __future__ import annotations

import math

import numpy as np

from .run import RECORDED_SERIES, ExperimentResult, experiment_result

VELOCITY_FACTOR = 10.0
POSITION_MARGIN = 1.0
INPUT_FACTOR = 10.0
OBSERVATION_LIMIT = 1.0


def first_nonfinite(series: dict) -> tuple[int, str, int] | None:
    """(sample, series name, column) of the first non-finite value of any recorded array
    series, or None."""
    first = None
    for name, a in series.items():
        a = np.asarray(a)
        if a.dtype.kind != "f" or a.ndim == 0 or a.shape[0] == 0:
            continue
        bad = ~np.isfinite(a.reshape(a.shape[0], -1))
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            if first is None or k < first[0]:
                first = (k, name, int(np.flatnonzero(bad[k])[0]))
    return first


def truncated_result(result: ExperimentResult, count: int, robot, plant
                     ) -> ExperimentResult | None:
    """``result`` cut to its first ``count`` samples, its metrics computed again on them
    (None if fewer than two samples are left)."""
    if count < 2:
        return None
    raw = {name: np.asarray(result.series[name])[:count] for name in RECORDED_SERIES}
    raw["conditioning"] = np.asarray(result.series["conditioning"])[:count]
    references = tuple(np.asarray(result.series[k])[:count]
                       for k in ("x_d", "xd_dot", "xd_ddot"))
    return experiment_result(result.experiment, result.variant, robot, plant, raw,
                             np.asarray(result.series["t"])[:count], references)


def _checks(manifest: dict, voltage_limit) -> list[tuple[str, str, str, np.ndarray]]:
    """(series, part, quantity, bound per column) of every range check."""
    joints = manifest["plant"]["joints"]
    speed = np.array([float(j.get("velocity_limit", math.inf)) for j in joints])
    lower = np.array([float(j["lower"]) for j in joints])
    upper = np.array([float(j["upper"]) for j in joints])
    u_max = np.broadcast_to(np.asarray(voltage_limit, dtype=float), speed.shape)
    return [("qd", "plant", "joint velocity", VELOCITY_FACTOR * speed),
            ("q", "plant", "joint position", np.vstack([lower - POSITION_MARGIN,
                                                        upper + POSITION_MARGIN])),
            ("u", "controller", "commanded input", INPUT_FACTOR * u_max),
            ("z", "controller", "observation error", np.full(len(joints), OBSERVATION_LIMIT))]


def first_blowup(series: dict, manifest: dict, voltage_limit) -> dict | None:
    """The earliest sample where a quantity leaves its range or is not finite (module
    docstring): part, quantity, joint or coordinate (1-based and by name), value, bound,
    sample and time; None if nothing does."""
    names = [j["name"] for j in manifest["plant"]["joints"]]
    t = np.asarray(series["t"])
    found = []
    for key, part, quantity, bound in _checks(manifest, voltage_limit):
        a = np.asarray(series[key], dtype=float)
        if bound.ndim == 2:
            out = ~((a >= bound[0]) & (a <= bound[1]))
        else:
            out = ~(np.abs(a) <= bound)  # NaN counts as out
        rows = np.flatnonzero(out.any(axis=1))
        if rows.size:
            k = int(rows[0])
            i = int(np.flatnonzero(out[k])[0])
            limit = (f"[{bound[0][i]:.4g}, {bound[1][i]:.4g}]" if bound.ndim == 2
                     else f"{bound[i]:.4g}")
            found.append((k, part, quantity, i, float(a[k, i]), limit))
    if not found:
        return None
    k, part, quantity, i, value, limit = min(found, key=lambda f: f[0])
    where = (f"joint {i + 1} ({names[i]})" if quantity.startswith(("joint", "commanded"))
             else f"coordinate {i + 1}")
    return {"part": part, "quantity": quantity, "index": i + 1, "where": where,
            "value": value, "bound": limit, "sample": k, "t": float(t[k]),
            "text": f"{part}: {quantity} of {where} was {value:.4g} (bound {limit}) at "
                    f"t = {t[k]:.6g} s (sample {k})"}
