"""The tuner's objective: tracking error after settling and input variation over scenarios.

For one gain set, run on every scenario s (`plan.tuning_scenarios`):

- **error** e_s = max_i (max_{t ≥ t_settle} |Δx_i(t)|) / band_i: the worst coordinate's
  error after settling, in units of its band (1 mm, 0.5°). 1 is the band's edge;
- **outside** o_s = 1 − (share of the run with every coordinate inside its band);
- **variation** v_s = max_i TV_i / L_i: the total variation per second of the input
  (chattering) of the worst joint, as a share of the smoothness goal's limit
  L_i = 3 u_max,i per second (30 V/s for a ±10 V amplifier; `tv_limit`).

    J = mean_s e_s + max_s e_s + 50 · (mean_s o_s + max_s o_s) + w_tv · mean_s v_s
                                                                          (w_tv = 0.5)

The worst scenario enters beside the mean, for the in-band share as for the error: the
goal asks its share of every held-out plant, and with the mean alone one plant (the
Panda's payload) could stay out of the band for 6 % of the run while seven others
stayed in.

w_tv prefers, among sets of about the same accuracy, the smoother one: on the paper's
arm 0.05 chose a set at 75 % of the variation limit where one at 43 % was 0.01 band
units less accurate on average.

**Hard constraints** on every scenario: the run is finite, never saturates, keeps the
joint limits, and no joint's input varies by more than its limit L_i per second (the
scenario's limit: the encoder ×2 scenario reads half the counts and may vary twice as
much). Optionally (``tv_cap``, off by default) the nominal scenario's variation is also
capped relative to the first guess's, r_i = TV_i / TV_ref,i ≤ tv_cap. A gain set that
breaks one gets J = 1000 + 10 b + 5 min(r − 1, 1) + 4 e/(1 + e) (`infeasible_rank`: b
broken constraints, r the largest variation over its limit or cap, e the error term).
So every feasible set ranks above every infeasible one, and among infeasible sets fewer
broken constraints rank higher, then less variation over the limit, then less error. A
failed run (non-finite) is recorded with its reason and never enters a mean.

The Pareto front is over the feasible sets: (mean_s e_s, mean_s v_s), both minimised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

W_TV = 0.5
W_OUTSIDE = 50.0
INFEASIBLE = 1000.0


TV_PER_U_MAX = 3.0  # the smoothness goal: TV_i <= 3 u_max,i per second


@dataclass(frozen=True)
class Weights:
    tv: float = W_TV
    outside: float = W_OUTSIDE
    tv_cap: float | None = None  # optional cap on the nominal TV relative to the first guess
    tv_hold: float = 1.0  # the runs' TV held to this share of the limit (ranks the excess)


def tv_limit(manifest: dict) -> np.ndarray:
    """L_i = 3 u_max,i per second: the smoothness goal's limit per joint [V/s]."""
    return TV_PER_U_MAX * np.array([float(j["voltage_limit"])
                                    for j in manifest["plant"]["joints"]])


def scenario_terms(metrics: dict, band: np.ndarray, limit: np.ndarray,
                   tv_ref: np.ndarray | None = None, hold: float = 1.0) -> dict:
    """e_s, o_s, v_s (a share of the limit ``limit``), the variation relative to
    ``tv_ref`` (if given) and the broken constraints of one run's metrics; the run's
    variation is held to ``hold`` × ``limit``."""
    if not metrics.get("ok", False):
        return {"broken": [f"failed: {metrics.get('reason', 'unknown')}"]}
    te = metrics["tracking_error"]
    broken = []
    if metrics["input"]["saturation_count"]:
        broken.append(f"saturated in {metrics['input']['saturation_count']} joint samples")
    if not metrics["joints"]["inside_limits"]:
        broken.append("left the joint limits")
    after = te["max_abs_after_settle"]
    error = (float(np.max(np.asarray(after, dtype=float) / band)) if None not in after
             else float(np.max(np.asarray(te["rms"]) / band)))
    tv = np.asarray(metrics["input"]["total_variation_per_second"], dtype=float)
    share = tv / np.asarray(limit, dtype=float)
    if np.any(share > hold):
        i = int(np.argmax(share))
        broken.append(f"input variation {tv[i]:.4g} V/s on joint {i + 1} over "
                      f"{hold * float(np.asarray(limit)[i]):.4g} V/s")
    terms = {"error": error, "outside": 1.0 - te["share_all_inside_band"],
             "variation": float(np.max(share)), "broken": broken}
    if tv_ref is not None:
        terms["relative_variation"] = float(np.max(tv / tv_ref))
    return terms


def objective(terms: list[dict], weights: Weights = Weights()) -> dict:
    """J and its parts from the scenario terms of one gain set, the nominal scenario first
    (module docstring)."""
    broken = [t["broken"] for t in terms]
    count = sum(1 for b in broken if b)
    usable = [t for t in terms if "error" in t]
    if usable:
        errors = np.array([t["error"] for t in usable])
        error_term = float(errors.mean() + errors.max())
        mean_error = float(errors.mean())
        outsides = np.array([t["outside"] for t in usable])
        outside = float(outsides.mean())
        outside_term = float(outsides.mean() + outsides.max())
        variation = float(np.mean([t["variation"] for t in usable]))
    else:
        error_term = mean_error = outside = outside_term = variation = float("nan")
    relative = terms[0].get("relative_variation")
    over_cap = (weights.tv_cap is not None and relative is not None
                and relative > weights.tv_cap)
    feasible = count == 0 and not over_cap
    if feasible:
        value = error_term + weights.outside * outside_term + weights.tv * variation
    else:
        over = [t["variation"] / weights.tv_hold for t in usable
                if t["variation"] > weights.tv_hold]
        if over_cap:
            over.append(relative / weights.tv_cap)
        value = infeasible_rank(count + int(bool(over_cap)), max(over, default=1.0),
                                error_term)
    return {"J": float(value), "feasible": bool(feasible), "mean_error": mean_error,
            "max_error": float(errors.max()) if usable else float("nan"),
            "outside": outside, "max_outside": float(outsides.max()) if usable else float("nan"),
            "variation": variation, "broken_scenarios": count,
            "over_tv_cap": bool(over_cap)}


def infeasible_rank(broken: int, tv_ratio: float, error_term: float) -> float:
    """J of an infeasible set: INFEASIBLE + 10 b + 5 min(r − 1, 1) + 4 e / (1 + e), with b
    the broken constraints (scenarios, and the cap), r the largest input variation over
    its limit or cap (1 when under them) and e the error term. The three parts order the
    sets lexicographically: fewer broken constraints first, then less input variation
    over the limit, then less error,
    so CMA-ES is led back toward feasibility (before, the error term could outweigh a
    broken scenario and pulled the search toward ever higher gains)."""
    excess = min(max(tv_ratio - 1.0, 0.0), 1.0)
    error = error_term / (1.0 + error_term) if np.isfinite(error_term) else 1.0
    return INFEASIBLE + 10.0 * broken + 5.0 * excess + 4.0 * error


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of ``points`` (minimise every column)."""
    points = np.asarray(points, dtype=float)
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)
