"""`python -m cso_codegen tune`: gains in the paper's structure for any arm, by CMA-ES.

The tuned gains keep the paper's structure: diagonal K_p, Λ_x, Λ_z, K_β, K_γ, the
scalars k_d and k, and, with ``--tune-eps``, the boundary layer ε. Each entry is
g = g₀ e^θ, with θ ∈ [−3, 3] searched by CMA-ES (the `cma` package) from θ = 0, where g₀
is the first guess (studies/plan.py: the experiment's gains, or a model-based guess;
the model never enters the controller). ε = 1e-2 e^θ, θ ∈ [−5, 5], when tuned.

The objective and its hard constraints are in studies/objective.py. It uses the
scenarios of `plan.tuning_scenarios`: two trajectories; payload on each; Coulomb and viscous
friction ×0.5 and ×2; encoder resolution ×2; sample period ×2. Every tuning run's input
variation is held to ``TUNING_TV_SHARE`` (90 %) of the smoothness goal, 3 u_max per
second per joint, so that the held-out trajectory keeps the whole of it. One generation
(the population × every scenario) is one call to the engine: local threads, or Dask
with ``--dask`` / ``--scheduler``. The default budget follows the arm:
``BUDGET_PER_GAIN`` gain sets per tuned log-gain (5n + 2 of them for n joints), then,
while the best feasible set does not yet meet the goal's error band and in-band share on
the tuning plants that lie inside the held-out range (`tuning_goal_unmet`: nominal,
trajectory B, payload on A and on B), more generations, up to ``EXTEND_PER_GAIN`` per gain. "Meet"
keeps a margin here (`early_stop_share`: a fifth of the out-of-band allowance kept for
the held-out trajectory). An arm whose gains need more (the Panda's payload) so gets the
evaluations it needs and the others stop where they did; the held-out plants never
steer the search. CMA-ES is separable (``SEPARABLE``: a diagonal covariance, one step
per log-gain), which adapts in fewer generations on the 5n + 2 log-gains of an arm.

With ``--hold S`` every tuning run lasts S s longer than the experiment, the goal held:
a limit cycle in the hold then enters the objective (on the Panda a 1 s hold hid one of
1.5 mm, and the tuner kept ε too small). The validation keeps the experiment's length.

The stages follow the arm. An arm of ``GROUPED_FROM_JOINTS`` (4) joints or more is first
tuned with one log-gain per gain name (K_p, Λ_x, Λ_z, K_β, K_γ, k_d, k, and ε with
``--tune-eps``): θ takes one value per name, so the first guess's ratios between joints
and between coordinates are kept while the levels move, by CMA-ES with a full covariance
over those 7 or 8 log-gains, for ``GROUPED_PER_GROUP`` (40) sets per grouped log-gain.
Then every log-gain is searched from the best set so far with the step
``GROUPED_THEN_SIGMA`` (0.15). On the Panda's 37 log-gains, searched all from the first
guess, the best J was 6.3 after 995 sets and 5.2 after 2,087; grouped first, 4.4 after
975, and the default run stops at 1,241 with the goal met. A smaller arm searches every
log-gain from the start.

The step starts at ``--sigma`` (0.4 in log-gain). In the search over every log-gain, once
a feasible set is found, a generation with fewer than a quarter of its sets feasible
restarts CMA-ES from the best set so far with half the step (`shrunk_step`, at most 4
times); this calibration ends at the first generation that needs no restart. So a robot
whose feasible region is narrower than the first step still gets tuned without a
hand-set ``--sigma``.

Writes into ``--out``:
- ``gains.toml``: the best feasible gains (`simulate --gains` reads them);
- ``experiment.toml`` (a robot without an experiment file: the default experiment) and
  ``experiment_holdout.toml`` (the held-out trajectory C), for `simulate --experiment`;
- ``evaluations.json``: every evaluation (θ, gains, objective parts, per-scenario
  metrics), the seed, the best, and the validation of best against seed (payload ×
  friction on the experiment's trajectory, and payload 0, P/2, P × friction ×0.7, ×1,
  ×1.3 on C), with the goal's verdict on C (`goal_verdict`: every coordinate within
  its band after settling, no saturation, at least 95 % of the run in band (98.5 % on
  the paper's arm), no joint's input variation over 3 u_max per second), and the
  accuracy-smoothness Pareto front of the feasible sets;
- ``pareto/gains_<index>.toml``: a gain file per point of that front;
- ``convergence.png``, ``pareto.png``, ``tuned_vs_start.png``;
- ``state.json``: the run's records, plain JSON (studies/state.py: checked before use,
  CMA-ES rebuilt by replaying them; no pickle). ``--resume`` continues a run to a new
  ``--budget`` (evaluations in all), so a run can be resumed or extended.
Bad input (unknown robot, a budget below 1, an unreachable scheduler, a bad file) exits
with status 2 and a message naming it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..runtime.experiment.default_experiment import FINGERPRINT_LINE, plant_fingerprint
from ..runtime.experiment.definition import ExperimentError
from ..runtime.experiment.gains import MATRIX_GAINS, Gains, GainsError, load_gains
from ..runtime.experiment.scenarios import Scenario, ScenarioError, gravity_vector
from ..runtime.experiment.task import task_angle_mask
from ..runtime.load.artifacts import ArtifactError, add_generated_option, use_generated
from ..runtime.show.simulate import progress_printer
from . import plan
from . import state as run_state
from .engine import EngineError, RunSpec, Study, make_engine
from .objective import W_TV, Weights, objective, pareto_front, scenario_terms, tv_limit

EXIT_BAD_INPUT = 2
BOUND = 3.0
BUDGET_PER_GAIN = 30  # default budget: gain sets per tuned log-gain
EXTEND_PER_GAIN = 90  # without --budget, at most this many while the tuning goal is unmet
# the tuning scenarios whose plants lie inside the held-out range (payload 0…P, friction
# ×0.7…×1.3): the best set's share inside the band on them decides an extension
GOAL_SCENARIOS = ("nominal", "trajectory_B", "payload", "payload_B")
MAX_HOLD = 60.0  # s: --hold at most (a tuning run's series are held in memory)
#: what a tuning run writes into --out (a folder holding one is refused without
#: --resume or --force)
RESULTS = ("gains.toml", "evaluations.json", "validation.json", "experiment.toml",
           "experiment_holdout.toml", "state.json", "convergence.png", "pareto.png",
           "tuned_vs_start.png")
# The tuning runs are held to this share of the smoothness limit, so that the held-out
# trajectory, never tuned on, keeps the whole limit (the two-link arm's C took 30.8 V/s
# from gains held to 30 on A and B)
TUNING_TV_SHARE = 0.9
# ε = EPS_START e^θ with θ ∈ [−EPS_BOUND, EPS_BOUND]: 6.7e-5 … 1.5 task units/s. The
# boundary layer acts on s_1, which holds at mm/s in a hold: on the Panda only ε ≳ 0.1
# ended the limit cycle of sign(s_1) with the encoder steps (then 4,096 counts per turn),
# far above the 2e-2 that e^±3 around 1e-3 reached.
EPS_START = 1e-2
EPS_BOUND = 5.0
SHRINK_BELOW = 0.25  # feasible share of a generation under which the step is shrunk
SHRINK_FACTOR = 0.5
MAX_RESTARTS = 4  # 0.4 -> 0.025 at most
HOLDOUT_PREFIX = "holdout_C_"
HOLDOUT_FRICTIONS = (0.7, 1.0, 1.3)  # with payload 0, P/2, P: the goal's ±30 %
GOAL_SHARE = 0.95  # of the run inside the band on every held-out plant
PAPER_SHARE = 0.985  # on the paper's arm
# Before the search stops early, the best set keeps this share of the goal's out-of-band
# allowance in hand on the tuning plants (95 % in band → 96 %, 98.5 % → 98.8 %): the
# held-out trajectory is harder (on the Panda, 95.1 % on the tuning payload plant was
# 94.8 % on the held-out one)
GOAL_MARGIN = 0.2
# CMA-ES with a diagonal covariance (separable CMA-ES, cma's ``CMA_diagonal``): it learns
# n step sizes instead of n² / 2 covariances, so it adapts in fewer generations on the 37
# log-gains of a seven-axis arm (Panda, default budget: 94.8 % in band on the held-out
# plants after 2,171 sets, where the full covariance had 93.2 % after 3,330)
SEPARABLE = True
# Stages that follow the arm (module docstring): an arm of GROUPED_FROM_JOINTS joints or
# more is first tuned with one log-gain per gain name, for GROUPED_PER_GROUP sets per
# grouped log-gain; then every log-gain from the best set so far with the step
# GROUPED_THEN_SIGMA
GROUPED_FROM_JOINTS = 4
GROUPED_PER_GROUP = 40
GROUPED_THEN_SIGMA = 0.15


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen tune",
        description="Find control-observer gains (paper structure) for a robot by CMA-ES "
                    "over a set of perturbed-plant scenarios; write gains.toml, a report "
                    "JSON of every evaluation and PNGs.")
    parser.add_argument("--robot", required=True, metavar="NAME", help="generated robot")
    parser.add_argument("--experiment", type=Path, metavar="FILE",
                        help="experiment TOML (default: the paper's on a465_planar, else a "
                             "default experiment, written to OUT/experiment.toml)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output folder (default: out/tune/NAME)")
    parser.add_argument("--budget", type=int, default=None,
                        help="gain sets to evaluate, the first guess included; the last "
                             "generation runs whole, so a run may pass N by less than one "
                             f"population (default {BUDGET_PER_GAIN} per tuned gain: 360 for "
                             "a two-joint arm, 1,110 for seven joints, then up to "
                             f"{EXTEND_PER_GAIN} per gain while the best set misses the goal "
                             "on the tuning plants)")
    parser.add_argument("--popsize", type=int, default=None,
                        help="CMA-ES population (default: cma's, 4 + 3 ln(dim))")
    parser.add_argument("--sigma", type=float, default=0.4,
                        help="CMA-ES initial step in log-gain (default 0.4; halved in a first "
                             "stage while most of a generation is infeasible)")
    parser.add_argument("--seed", type=int, default=1, help="CMA-ES random seed")
    parser.add_argument("--payload", type=float, default=None,
                        help="payload of the payload scenarios [kg] (default: 30%% of the "
                             "link masses the model carries)")
    parser.add_argument("--tv-cap", type=float, default=None, metavar="R",
                        help="also cap the nominal input variation at R times the first "
                             "guess's (default: off; every run is held to the smoothness "
                             "goal, 3 u_max per second on every joint)")
    parser.add_argument("--hold", type=float, default=0.0, metavar="S",
                        help="tuning runs hold the goal S s longer than the experiment (a "
                             "limit cycle in the hold shows); validation keeps the "
                             "experiment's duration (default 0)")
    parser.add_argument("--tune-eps", action="store_true",
                        help="also tune the boundary layer sign_eps (default: exact sign)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in OUT (to --budget evaluations in all)")
    parser.add_argument("--force", action="store_true",
                        help="replace the results a run left in OUT (default: refuse an OUT "
                             "that holds them, so that no run is lost)")
    parser.add_argument("--threads", type=int, default=None,
                        help="local threads (default: every core)")
    parser.add_argument("--dask", action="store_true",
                        help="run on an in-process Dask LocalCluster (2 workers)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the Dask cluster at ADDRESS (e.g. tcp://host:8786)")
    parser.add_argument("--validate", type=Path, metavar="GAINS",
                        help="tune nothing: validate the gain file GAINS against the first "
                             "guess (held-out trajectory, payload x friction; the goal's "
                             "verdict) and write OUT/validation.json")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_generated_option(parser)
    return parser


class Space:
    """θ ↔ gain vector: g = g₀ e^θ per entry of the manifest's gain layout."""

    def __init__(self, robot, seed: Gains, tune_eps: bool):
        self.n = n = robot.dof
        self.layout = robot.manifest["controller"]["gain_layout"]
        self.base = seed.vector(n, self.layout)
        self.tuned = [i for e in self.layout if e["name"] != "sign_eps"
                      for i in range(e["offset"], e["offset"] + e["size"])]
        self.eps_index = next(e["offset"] for e in self.layout if e["name"] == "sign_eps")
        self.tune_eps = tune_eps
        self.dim = len(self.tuned) + int(tune_eps)
        # θ entries by gain name (ε last when tuned): the grouped stage's log-gains
        names = [e["name"] for e in self.layout if e["name"] != "sign_eps"]
        where = {i: names.index(e["name"]) for e in self.layout if e["name"] != "sign_eps"
                 for i in range(e["offset"], e["offset"] + e["size"])}
        self.group_of = [where[i] for i in self.tuned] + [len(names)] * int(tune_eps)
        self.grouped_dim = len(names) + int(tune_eps)
        self._first_of_group = [self.group_of.index(g) for g in range(self.grouped_dim)]
        self.grouped = robot.dof >= GROUPED_FROM_JOINTS

    def expand(self, phi) -> np.ndarray:
        """θ of the grouped log-gains φ: each entry takes its gain name's φ."""
        return np.asarray(phi, dtype=float)[self.group_of]

    def phi(self, theta) -> np.ndarray:
        """φ of a θ that `expand` made (each name's first entry)."""
        return np.asarray(theta, dtype=float)[self._first_of_group]

    def grouped_bounds(self) -> list[list[float]]:
        """CMA-ES box of φ: as `bounds`, one entry per gain name."""
        upper = [BOUND] * (self.grouped_dim - int(self.tune_eps)) + [EPS_BOUND] * int(
            self.tune_eps)
        return [[-b for b in upper], upper]

    def grouped_end(self) -> int:
        """Evaluations (the first guess's included) at which the grouped stage ends: the
        first generation end at or after it; 0 for an arm without the stage."""
        return 1 + GROUPED_PER_GROUP * self.grouped_dim if self.grouped else 0

    def bounds(self) -> list[list[float]]:
        """CMA-ES box [lower, upper] of θ: ±BOUND per gain, ±EPS_BOUND for ε."""
        upper = [BOUND] * len(self.tuned) + [EPS_BOUND] * int(self.tune_eps)
        return [[-b for b in upper], upper]

    def vector(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        g = self.base.copy()
        g[self.tuned] = self.base[self.tuned] * np.exp(theta[:len(self.tuned)])
        if self.tune_eps:
            g[self.eps_index] = EPS_START * math.exp(theta[-1])
        return g

    def gains(self, vector: np.ndarray, source: str) -> Gains:
        values = {}
        for entry in self.layout:
            lo, size = entry["offset"], entry["size"]
            values[entry["name"]] = (tuple(float(v) for v in vector[lo:lo + size])
                                     if entry["name"] in MATRIX_GAINS else float(vector[lo]))
        return Gains(**values, source=source)


def gains_toml(gains: Gains, header: str) -> str:
    lines = [f"# {line}" if line else "#" for line in header.splitlines()] + ["", "[gains]"]
    for name in ("Kp", "Lambda_x", "Lambda_z", "K_beta", "K_gamma", "k_d", "k", "sign_eps"):
        value = getattr(gains, name)
        # repr: the shortest text that reads back to the same double, so that a run with
        # the file is the run the tuner scored, bit for bit
        text = ("[" + ", ".join(repr(v) for v in value) + "]"
                if isinstance(value, tuple) else repr(value))
        lines.append(f"{name} = {text}")
    return "\n".join(lines) + "\n"


def experiment_toml(experiment, gains_name: str) -> str:
    """An experiment file (radians) that `load_experiment` reads back to ``experiment``."""
    def vec(values):
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    tr = experiment.trajectory
    return "\n".join([
        f"# Written by `python -m cso_codegen tune` ({experiment.source}).",
        "[experiment]", f'robot = "{experiment.robot}"', f'gains = "{gains_name}"',
        f"duration = {experiment.duration!r}", f"sample_period = {experiment.sample_period!r}",
        f'observer_start = "{experiment.observer_start}"', 'angle_unit = "rad"', "",
        "[initial]", f"pose = {vec(experiment.initial_pose)}",
        f"joint_guess = {vec(experiment.joint_guess)}", "",
        "[trajectory]", f"start = {vec(tr.start)}", f"goal = {vec(tr.goal)}",
        f"t_final = {tr.t_final!r}", "",
        "[plant]", f"coulomb = {str(experiment.coulomb).lower()}",
        f"substeps = {experiment.substeps}", f"quantize = {str(experiment.quantize).lower()}",
        "", "[metrics]", f"settle_time = {experiment.settle_time!r}",
        f"position_band = {experiment.position_band!r}",
        f"orientation_band = {math.degrees(experiment.orientation_band)!r}", ""])


class Evaluator:
    """Gain vectors → objective over the scenarios, one engine call per generation."""

    def __init__(self, engine, study: Study, scenarios: list[Scenario], band, weights,
                 goal_limit: np.ndarray):
        """``goal_limit``: the smoothness goal's TV limit per joint; the tuning runs are
        held to ``weights.tv_hold`` of it (`TUNING_TV_SHARE`), the validation to all."""
        self.engine, self.study, self.scenarios = engine, study, scenarios
        self.band, self.weights = band, weights
        self.goal_limit = np.asarray(goal_limit, dtype=float)
        self.tv_ref: np.ndarray | None = None
        self._next_id = 0

    def metrics(self, vectors: list[np.ndarray], scenarios: list[Scenario] | None = None,
                study: Study | None = None) -> list[list[dict]]:
        scenarios = scenarios or self.scenarios
        specs = []
        for vector in vectors:
            for scenario in scenarios:
                specs.append(RunSpec(self._next_id, tuple(float(v) for v in vector), scenario))
                self._next_id += 1
        results = self.engine.evaluate(study or self.study, specs)
        per_set = [[results[s.id] for s in specs[i:i + len(scenarios)]]
                   for i in range(0, len(specs), len(scenarios))]
        return per_set

    def score(self, runs: list[dict]) -> tuple[dict, list[dict]]:
        """The objective of one gain set's runs (one per scenario, in order): each run's
        input variation is held to the smoothness limit, times the scenario's encoder
        scale (half the counts, twice the variation); the nominal run also to the
        optional cap relative to the first guess."""
        terms = [scenario_terms(m, self.band, self.goal_limit * s.resolution_scale,
                                self.tv_ref if k == 0 else None, self.weights.tv_hold)
                 for k, (s, m) in enumerate(zip(self.scenarios, runs))]
        return objective(terms, self.weights), terms


def _config_hash(args, robot, experiment, scenarios, seed_vector) -> str:
    text = json.dumps([robot.name, robot.manifest["description"]["sha256"],
                       repr(experiment), [repr(s) for s in scenarios],
                       seed_vector.tolist(), args.tune_eps, args.tv_cap, args.sigma,
                       args.seed, args.popsize] + ([args.hold] if args.hold else []),
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _record(index, theta, vector, score, terms, runs, scenarios) -> dict:
    return {"index": index, "theta": [float(v) for v in theta],
            "gain_vector": [float(v) for v in vector], **score,
            "scenarios": {s.name: {"terms": t, "metrics": m}
                          for s, t, m in zip(scenarios, terms, runs)}}


def _goal_summary(runs: dict, mask) -> dict:
    """Per-coordinate max error after settling (mm, °), share in band, saturation, TV."""
    scale = np.where(mask, 180 / math.pi, 1e3)
    out = {}
    for name, m in runs.items():
        if not m.get("ok"):
            out[name] = {"failed": m.get("reason")}
            continue
        te = m["tracking_error"]
        after = te["max_abs_after_settle"]
        out[name] = {
            "max_error_after_settle_mm_deg": ([float(v) for v in np.asarray(after) * scale]
                                              if None not in after else None),
            "share_inside_band": te["share_all_inside_band"],
            "saturation_count": m["input"]["saturation_count"],
            "inside_limits": m["joints"]["inside_limits"],
            "tv_per_second": m["input"]["total_variation_per_second"]}
    return out


def _bad_option(args) -> str | None:
    """The first numeric option out of its range, named with its rule, or None."""
    checks = (
        (args.budget is None or args.budget >= 1,
         f"--budget: must be at least 1 evaluation, got {args.budget}"),
        (args.popsize is None or args.popsize >= 2,
         f"--popsize: must be at least 2, got {args.popsize}"),
        (math.isfinite(args.sigma) and 0 < args.sigma <= BOUND,
         f"--sigma: must be in (0, {BOUND:g}], got {args.sigma}"),
        (math.isfinite(args.hold) and 0 <= args.hold <= MAX_HOLD,
         f"--hold: must be a number of seconds in [0, {MAX_HOLD:g}], got {args.hold}"),
        (0 <= args.seed < 2**32, f"--seed: must be an integer in [0, 2^32), got {args.seed}"),
        (args.tv_cap is None or (math.isfinite(args.tv_cap) and args.tv_cap > 0),
         f"--tv-cap: must be a number > 0, got {args.tv_cap}"))
    return next((message for ok, message in checks if not ok), None)


class _BadInput(Exception):
    """A command-line problem found before any run: printed as ``error: …``, exit 2."""


@dataclass
class _Setup:
    """What a run of `main` works on, checked before any closed loop runs."""

    robot: object
    experiment: object
    payload: float
    paths: dict
    scenarios: list
    seed_source: str
    space: Space
    given: np.ndarray | None  # the gain vector of --validate


def _setup(args) -> _Setup:
    """Robot, experiment, payload, trajectories, scenarios and the search space; the
    budget the arm sets when ``--budget`` is not given."""
    from ..runtime.experiment.definition import MAX_SAMPLES
    from ..runtime.load.loader import load_robot

    try:
        use_generated(args.generated)
        robot = load_robot(args.robot, backend="compiled")
        experiment = plan.study_experiment(robot, args.experiment)
        payload = plan.default_payload(robot) if args.payload is None else args.payload
        Scenario(payload=payload)  # checks the value
        if payload > 0:
            gravity_vector(robot)  # a payload needs g's direction: before any run
        paths = plan.trajectories(robot, experiment, payload)
        scenarios = plan.tuning_scenarios(experiment, paths, payload)
        seed, seed_source = plan.seed_gains(robot, experiment)
        space = Space(robot, seed, args.tune_eps)
        given = (None if args.validate is None else
                 load_gains(args.validate).vector(robot.dof, space.layout))
    except (ArtifactError, ExperimentError, GainsError, ScenarioError) as exc:
        raise _BadInput(str(exc)) from None
    args.budget_given = args.budget is not None
    if args.budget is None:  # the arm sets it: a fixed number of sets per tuned gain
        args.budget = BUDGET_PER_GAIN * space.dim
    samples = (experiment.duration + args.hold) / experiment.sample_period
    if samples > MAX_SAMPLES:
        raise _BadInput(f"--hold: {args.hold:g} s makes a tuning run of {samples:.3g} "
                        f"samples; at most {MAX_SAMPLES:,}")
    return _Setup(robot, experiment, payload, paths, scenarios, seed_source, space, given)


def _out_folder(args, robot) -> Path:
    """``--out`` (default out/tune/<robot>), created; refused when it cannot hold the
    results or holds another run's (without ``--resume`` or ``--force``)."""
    out = args.out or Path("out/tune") / robot.name
    try:  # before any run: a --out that cannot hold the results is bad input
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _BadInput(f"--out {out}: {exc.strerror or exc}") from None
    taken = ([] if args.resume or args.force else
             _results_in(out) if args.validate is None else
             [n for n in ("validation.json",) if (out / n).exists()])
    if taken:
        raise _BadInput(f"--out {out}: holds the results of a run ({', '.join(taken)}); "
                        f"--resume extends that run, --force replaces it, or choose another "
                        f"folder")
    return out


def _resumed_state(args, out: Path, config: str, space: Space, dof: int) -> dict:
    """The run to extend, read from ``out`` as data and checked, with CMA-ES rebuilt by
    replaying its evaluations."""
    import cma

    try:
        state = run_state.load(out, config, space.dim, space.base.size, dof)
        state["strategy"] = run_state.rebuild(
            cma, state, space.dim, args.sigma, _full_options(args, space),
            str(out / run_state.STATE_FILE), _grouped_stage(args, space))
    except run_state.StateError as exc:
        raise _BadInput(f"--resume: {exc}") from None
    return state


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    say = progress_printer(7)
    try:
        problem = _bad_option(args)
        if problem:
            raise _BadInput(problem)
        s = _setup(args)
        out = _out_folder(args, s.robot)
        config = _config_hash(args, s.robot, s.experiment, s.scenarios, s.space.base)
        state = _resumed_state(args, out, config, s.space, s.robot.dof) if args.resume \
            else None
        try:
            engine = make_engine(args.scheduler, args.dask, args.threads)
        except EngineError as exc:
            raise _BadInput(f"--scheduler: {exc}") from None
    except _BadInput as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_BAD_INPUT
    try:
        if s.given is not None:
            return _validate_file(args, say, s.robot, s.experiment, s.payload, s.paths,
                                  s.scenarios, s.space, engine, out, s.given)
        return _tune(args, say, s.robot, s.experiment, s.payload, s.paths, s.scenarios,
                     s.seed_source, s.space, engine, out, state, config)
    except OSError as exc:  # a full disk, a folder made read-only meanwhile, …
        sys.stderr.write(f"error: --out {out}: writing failed ({exc.strerror or exc}); "
                         f"{out / run_state.STATE_FILE} holds the last generation saved "
                         f"whole (--resume continues from it)\n")
        return EXIT_BAD_INPUT
    finally:
        engine.close()


def _results_in(out: Path) -> list[str]:
    """The names of a tuning run's results (`RESULTS`, pareto/) already in ``out``."""
    names = [n for n in RESULTS if (out / n).exists()]
    return names + (["pareto/"] if (out / "pareto").exists() else [])


def _write_text(path: Path, text: str) -> None:
    """``text`` into ``path`` through a temporary file and a rename: a reader (or a kill)
    sees the old file or the new one, never half of one."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _tune(args, say, robot, experiment, payload, paths, scenarios, seed_source, space,
          engine, out, state, config) -> int:
    import cma

    mask = task_angle_mask(robot.manifest)
    band = np.where(mask, experiment.orientation_band, experiment.position_band)
    held = replace(experiment, duration=experiment.duration + args.hold)  # --hold
    study = Study(robot.name, held)
    evaluator = Evaluator(engine, study, scenarios, band,
                          Weights(tv_cap=args.tv_cap, tv_hold=TUNING_TV_SHARE),
                          tv_limit(robot.manifest))
    say(f"robot {robot.name}: {space.dim} log-gains, {len(scenarios)} scenarios "
        f"({', '.join(s.name for s in scenarios)}), payload {payload:.3g} kg; engine "
        f"{engine.name}; first guess: {seed_source}")
    for name, share, joint in plan.scenario_demands(robot, experiment, scenarios):
        if share > plan.ACTUATOR_SHARE:
            say(f"warning: scenario {name} needs {100 * share:.0f} % of {joint}'s reach along "
                f"the move even with perfect tracking (over {100 * plan.ACTUATOR_SHARE:.0f} "
                f"%): its saturation may leave no gain set feasible; check that joint's "
                f"effort limit and friction in the description")
    out.mkdir(parents=True, exist_ok=True)
    es, state = _start(cma, args, evaluator, space, scenarios, config, state, say)
    if es is None:
        return 1
    progress = None
    if not args.no_progress:
        from tqdm import tqdm

        progress = tqdm(total=args.budget, initial=min(len(state["evaluations"]), args.budget),
                        desc="tune", unit="gain set", file=sys.stderr)
    cap = args.budget if args.budget_given else EXTEND_PER_GAIN * space.dim
    share = early_stop_share(experiment.robot)
    announced = False
    while len(state["evaluations"]) < cap:
        done = len(state["evaluations"])
        if done >= args.budget:
            unmet = tuning_goal_unmet(state["evaluations"], share, band)
            if not unmet:
                break
            if not announced:
                say(f"{done} evaluations: the best set does not meet the goal on the tuning "
                    f"plants ({'; '.join(unmet)}); going on, to at most {cap}")
                announced = True
                if progress is not None:
                    progress.total = cap
                    progress.refresh()
        es, count, best = _generation(cma, es, args, evaluator, space, scenarios, state, say)
        _save_state(out, state)
        if progress is not None:
            progress.update(min(count, (progress.total or cap) - progress.n))
            progress.set_postfix(best=f"{best:.4g}")
    if progress is not None:
        progress.close()
    state["stopped"] = _stop_reason(state, args, share, band)
    say(state["stopped"])
    _save_state(out, state)
    return _report(args, say, robot, experiment, payload, paths, scenarios, seed_source,
                   space, evaluator, state, out, mask)


def _least_broken(evaluations: list[dict]) -> str:
    """' (the best set breaks <scenario>: <constraint>; …)' for the lowest-J set (the
    infeasible ranking puts the one with fewest broken constraints first), or ''."""
    if not evaluations:
        return ""
    best = min(evaluations, key=lambda e: e["J"])
    broken = [f"{name}: {', '.join(run['terms']['broken'])}"
              for name, run in best.get("scenarios", {}).items()
              if run.get("terms", {}).get("broken")]
    return f" (the best set breaks {'; '.join(broken)})" if broken else ""


def tuning_goal_unmet(evaluations: list[dict], share: float, band) -> list[str]:
    """Why the best feasible set so far does not meet the goal on the tuning plants that
    lie inside the held-out range (`GOAL_SCENARIOS`): a coordinate out of its band after
    settling (``band``, SI, per coordinate), or less than ``share`` of the run inside it.
    Empty when it does; no
    feasible set yet is a reason too. Saturation and input variation are constraints of
    every feasible set already."""
    feasible = [e for e in evaluations if e["feasible"]]
    if not feasible:
        return ["no feasible gain set yet" + _least_broken(evaluations)]
    best = min(feasible, key=lambda e: e["J"])
    reasons = []
    for name in GOAL_SCENARIOS:
        entry = best["scenarios"].get(name)
        if entry is None:
            continue
        te = entry["metrics"].get("tracking_error", {})
        late = te.get("max_abs_after_settle")
        if not entry["metrics"].get("ok", True) or late is None or None in late:
            reasons.append(f"{name}: no error after settling")
            continue
        outside = [i + 1 for i, (e, b) in enumerate(zip(late, band)) if e > b]
        if outside:
            reasons.append(f"{name}: coordinate {', '.join(map(str, outside))} out of the band")
        if te["share_all_inside_band"] < share:
            reasons.append(f"{name}: {100 * te['share_all_inside_band']:.1f} % in band, "
                           f"under {100 * share:.1f} %")
    return reasons


def _stop_reason(state: dict, args, share: float, band) -> str:
    done = len(state["evaluations"])
    if args.budget_given:
        return f"stopped after {done} evaluations: the budget given (--budget {args.budget})"
    unmet = tuning_goal_unmet(state["evaluations"], share, band)
    if not unmet:
        return (f"stopped after {done} evaluations: the best set meets the goal on the "
                f"tuning plants ({', '.join(GOAL_SCENARIOS)})")
    return (f"stopped after {done} evaluations, the most without --budget "
            f"({EXTEND_PER_GAIN} per gain); still unmet on the tuning plants: "
            f"{'; '.join(unmet)}")


def _start(cma, args, evaluator, space, scenarios, config, state, say):
    """(CMA-ES, state): the saved search (``--resume``), or a new one from the first
    guess, which is evaluated first and sets the variation reference; (None, None) when
    the first guess fails on the nominal plant."""
    if state is not None:
        evaluator.tv_ref = np.asarray(state["tv_ref"])
        say(f"resuming: {len(state['evaluations'])} evaluations done")
        return state.pop("strategy"), state  # rebuilt and checked by main's --resume
    seed_runs = evaluator.metrics([space.base])[0]
    nominal = seed_runs[0]
    if not nominal.get("ok"):
        sys.stderr.write(f"error: the first guess fails on the nominal plant "
                         f"({nominal.get('reason')})\n")
        return None, None
    evaluator.tv_ref = np.maximum(
        np.asarray(nominal["input"]["total_variation_per_second"]), 1e-9)
    score, terms = evaluator.score(seed_runs)
    es = run_state.first_strategy(cma, space.dim, args.sigma, _full_options(args, space),
                                  _grouped_stage(args, space))
    if space.grouped:
        say(f"stage 1: one log-gain per gain name ({space.grouped_dim}), "
            f"{space.grouped_end() - 1} sets; then all {space.dim}")
    state = {"config": config, "tv_ref": evaluator.tv_ref.tolist(), "es": None,
             "evaluations": [_record(0, np.zeros(space.dim), space.base, score, terms,
                                     seed_runs, scenarios)],
             "generations": [], "restarts": []}
    return es, state


def _generation(cma, es, args, evaluator, space, scenarios, state, say):
    """One ask and tell of CMA-ES, recorded in ``state``: (the strategy to go on with,
    restarted when the generation was mostly infeasible; its size; the best J so far)."""
    evaluations = state["evaluations"]
    grouped = space.grouped and len(evaluations) < space.grouped_end()
    asked = es.ask()
    thetas = [space.expand(p) for p in asked] if grouped else asked
    vectors = [space.vector(th) for th in thetas]
    scores = []
    for theta, vector, runs in zip(thetas, vectors, evaluator.metrics(vectors)):
        score, terms = evaluator.score(runs)
        evaluations.append(_record(len(evaluations), theta, vector, score, terms, runs,
                                   scenarios))
        scores.append(score["J"])
    es.tell(asked, scores)
    best = min(e["J"] for e in evaluations)
    generation = evaluations[-len(thetas):]
    state["generations"].append({"evaluations": len(evaluations), "best": best,
                                 "median": float(np.median(scores)), "sigma": float(es.sigma),
                                 "feasible": sum(e["feasible"] for e in generation),
                                 **({"stage": "grouped"} if grouped else {})})
    if grouped:
        if len(evaluations) >= space.grouped_end():  # stage 2: every log-gain
            start = run_state.best_evaluation(evaluations)
            say(f"stage 2 after {len(evaluations)} sets: all {space.dim} log-gains from "
                f"evaluation {start['index']} (J = {start['J']:.4g}), step "
                f"{GROUPED_THEN_SIGMA:g}")
            es = run_state.full_search(cma, evaluations, _grouped_stage(args, space),
                                       _full_options(args, space))
        return es, len(thetas), best
    es = _maybe_restart(cma, es, args, state, [e["feasible"] for e in generation], say,
                        space.bounds())
    return es, len(thetas), best


def _save_state(out: Path, state: dict) -> None:
    """``state`` to out/state.json, atomically, as plain JSON (studies/state.py)."""
    run_state.save(out, state)


def _cma_options(args, restarts: int, bounds=(-BOUND, BOUND), separable: bool = SEPARABLE
                 ) -> dict:
    """cma's options; ``bounds`` = [lower, upper], each a number or one per θ entry."""
    options = {"bounds": [list(b) if np.ndim(b) else b for b in bounds],
               "seed": args.seed + restarts, "verbose": -9,
               "CMA_diagonal": separable}
    if args.popsize:
        options["popsize"] = args.popsize
    return options


def _full_options(args, space: Space):
    """cma's options of the search over every log-gain, by restarts so far."""
    return lambda restarts: _cma_options(args, restarts, space.bounds())


def _grouped_stage(args, space: Space) -> run_state.GroupedStage | None:
    """The grouped stage, as the run starts, ends and replays it (None: the arm has none);
    a full covariance over its few log-gains."""
    if not space.grouped:
        return None
    return run_state.GroupedStage(space.grouped_dim, space.grouped_end(), space.phi,
                                  _cma_options(args, 0, space.grouped_bounds(),
                                               separable=False), GROUPED_THEN_SIGMA)


def shrunk_step(feasible: list[bool], sigma: float, restarts: int, found: bool
                ) -> float | None:
    """The step of a restart after a generation, or None to carry on.

    ``found``: some set so far is feasible. Then a generation with fewer than
    ``SHRINK_BELOW`` of its sets feasible was stepping out of the feasible region (too
    large a step for this robot: on a UR5, 0.4 put most sets over the input-variation
    cap or into saturation), and CMA-ES restarts from the best set so far with the step
    times ``SHRINK_FACTOR``, at most ``MAX_RESTARTS`` times. Otherwise CMA-ES's own step
    control carries on: before any feasible set is found, a smaller step would only
    search less (its ranking of infeasible sets, fewer broken scenarios first, leads).
    """
    if not feasible:
        raise ValueError("shrunk_step: an empty generation")
    if (not found or restarts >= MAX_RESTARTS
            or sum(feasible) >= SHRINK_BELOW * len(feasible)):
        return None
    return sigma * SHRINK_FACTOR


def _maybe_restart(cma, es, args, state, feasible: list[bool], say,
                   bounds=(-BOUND, BOUND)):
    """`shrunk_step`'s rule in a first stage: a new CMA-ES at the best θ so far, or
    ``es``. The stage ends at the first generation after a feasible set is found that
    needs no restart; from then on CMA-ES's own step control alone runs (near a
    constrained optimum many sets are infeasible by nature)."""
    restarts = state.setdefault("restarts", [])
    if state.get("calibrated"):
        return es
    best = run_state.best_evaluation(state["evaluations"])
    step = shrunk_step(feasible, es.sigma, len(restarts), bool(best["feasible"]))
    if step is None:
        state["calibrated"] = bool(best["feasible"])
        return es
    restarts.append({"evaluations": len(state["evaluations"]), "from_index": best["index"],
                     "feasible": sum(feasible), "population": len(feasible),
                     "sigma": step})
    say(f"{sum(feasible)} of {len(feasible)} gain sets feasible: restart from evaluation "
        f"{best['index']} with step {step:.3g} (was {es.sigma:.3g})")
    return cma.CMAEvolutionStrategy(np.asarray(best["theta"]), step,
                                    _cma_options(args, len(restarts), bounds))


def _report(args, say, robot, experiment, payload, paths, scenarios, seed_source, space,
            evaluator, state, out, mask) -> int:
    from .report import convergence_plot, pareto_plot, tuned_vs_start_plot

    evaluations = state["evaluations"]
    feasible = [e for e in evaluations if e["feasible"]]
    best = min(feasible or evaluations, key=lambda e: e["J"])
    seed_eval = evaluations[0]
    best_vector = np.asarray(best["gain_vector"])
    tuned = space.gains(best_vector, str(out / "gains.toml"))
    say(f"best: evaluation {best['index']} of {len(evaluations)}, J = {best['J']:.4g} "
        f"(first guess {seed_eval['J']:.4g}), feasible: {best['feasible']}")
    summary = validate(evaluator, space.base, best_vector, experiment, paths, payload, mask)
    options = "".join(f" {flag}" for flag, on in (
        (f"--budget {args.budget}", getattr(args, "budget_given", False)),
        ("--tune-eps", args.tune_eps),
        (f"--tv-cap {args.tv_cap or 0:g}", args.tv_cap is not None),
        (f"--hold {args.hold:g}", args.hold)) if on)
    header = (f"Gains tuned by `python -m cso_codegen tune --robot {robot.name}{options}` "
              f"(CMA-ES, {len(evaluations)} evaluations,\n{len(scenarios)} scenarios: "
              f"{', '.join(s.name for s in scenarios)}).\nFirst guess: {seed_source}.\n"
              f"Objective J = {best['J']:.4g} (first guess {seed_eval['J']:.4g}); "
              f"see cso_codegen/studies/objective.py.\n"
              f"{FINGERPRINT_LINE} {plant_fingerprint(robot.manifest)} (the plant it was "
              f"tuned on: runtime/experiment/default_experiment.py)")
    _write_text(out / "gains.toml", gains_toml(tuned, header))
    if experiment.source.startswith("<default"):
        _write_text(out / "experiment.toml", experiment_toml(experiment, "gains.toml"))
    _write_text(out / "experiment_holdout.toml",
                experiment_toml(plan.with_trajectory(experiment, paths["C"]), "gains.toml"))
    front = pareto_front(np.array([[e["mean_error"], e["variation"]] for e in feasible])) \
        if feasible else np.array([], dtype=int)
    pareto = _write_pareto(out, space, [feasible[i] for i in front], header)
    doc = {
        "robot": robot.name, "experiment": experiment.source, "seed_gains": seed_source,
        "payload_kg": payload, "budget": args.budget, "stopped": state.get("stopped"),
        "tv_ref": state["tv_ref"],
        "objective": "cso_codegen/studies/objective.py: J = mean e + max e + 50 mean o "
                     f"+ {W_TV:g} mean v; constraints: finite, no saturation, joint limits, input "
                     "variation <= 3 u_max per second on every joint"
                     + (f", nominal variation <= {args.tv_cap:g} x the first guess's"
                        if args.tv_cap is not None else ""),
        "scenarios": [repr(s) for s in scenarios],
        "trajectories": {k: repr(v) for k, v in paths.items()},
        "best_index": best["index"], "pareto_indices": [feasible[i]["index"] for i in front],
        "pareto": pareto,
        "generations": state["generations"], "restarts": state.get("restarts", []),
        "validation": summary,
        "evaluations": evaluations,
    }
    _write_text(out / "evaluations.json", json.dumps(doc, indent=1, default=str) + "\n")
    convergence_plot(evaluations, state["generations"], out / "convergence.png")
    pareto_plot(evaluations, front, feasible, best, out / "pareto.png")
    tuned_vs_start_plot(robot, experiment, space.gains(space.base, "first guess"), tuned,
                        out / "tuned_vs_start.png")
    _print_summary(summary, say)
    say(f"wrote gains.toml, evaluations.json, the PNGs and {len(pareto)} Pareto gain files "
        f"(pareto/: accuracy against smoothness) to {out}")
    run = (f"--experiment {args.experiment}" if args.experiment is not None
           else f"--robot {robot.name}")
    nominal = best["scenarios"]["nominal"]["metrics"]
    say(f"simulate the tuned gains: python -m cso_codegen simulate {run} --gains "
        f"{out / 'gains.toml'}  ({_run_text(nominal, mask)})")
    return 0


def _run_text(metrics: dict, mask) -> str:
    """One run's result in a few words: max error after settling, in band, TV."""
    if not metrics.get("ok"):
        return f"failed: {metrics.get('reason')}"
    te, u = metrics["tracking_error"], metrics["input"]
    scale = np.where(mask, 180 / math.pi, 1e3)
    after = te["max_abs_after_settle"]
    errors = ("" if None in after else
              "max error after settling " + " ".join(
                  f"{v:.3g}" for v in np.asarray(after, dtype=float) * scale) + " mm/°, ")
    return (f"{errors}{100 * te['share_all_inside_band']:.1f} % in band, largest input "
            f"variation {max(u['total_variation_per_second']):.3g} V/s, saturated samples "
            f"{u['saturation_count']}")


def _write_pareto(out: Path, space, points: list[dict], header: str) -> list[dict]:
    """One gain file per point of the accuracy-smoothness front (``pareto/``), most
    accurate first; the entries evaluations.json lists."""
    folder = out / "pareto"
    folder.mkdir(exist_ok=True)
    for old in folder.glob("gains_*.toml"):
        old.unlink()
    entries = []
    for e in sorted(points, key=lambda e: e["mean_error"]):
        path = folder / f"gains_{e['index']}.toml"
        _write_text(path, gains_toml(
            space.gains(np.asarray(e["gain_vector"]), str(path)),
            f"A point of the accuracy-smoothness front: evaluation {e['index']}, mean error "
            f"{e['mean_error']:.4g} bands, mean input variation {e['variation']:.4g} of the "
            f"limit.\n" + header))
        entries.append({"index": e["index"], "mean_error": e["mean_error"],
                        "variation": e["variation"], "J": e["J"],
                        "gains_file": str(path.relative_to(out))})
    return entries


def validate(evaluator, start, tuned, experiment, paths, payload, mask) -> dict:
    """The first guess ``start`` and ``tuned`` (gain vectors) on payload × friction on
    the experiment's trajectory and on held-out C (module docstring), per-scenario
    summaries, tuned no worse than start, and the goal's verdict on C for each."""
    scenarios = (plan.robustness_grid(payload) +
                 plan.robustness_grid(payload, frictions=HOLDOUT_FRICTIONS,
                                      trajectory=paths["C"], prefix=HOLDOUT_PREFIX))
    seed_runs, tuned_runs = evaluator.metrics([start, tuned], scenarios,
                                              Study(experiment.robot, experiment))
    summary = {
        "start": _goal_summary({s.name: m for s, m in zip(scenarios, seed_runs)}, mask),
        "tuned": _goal_summary({s.name: m for s, m in zip(scenarios, tuned_runs)}, mask),
    }
    summary["tuned_no_worse"] = _no_worse(summary["start"], summary["tuned"])
    summary["same_gains"] = bool(np.array_equal(np.asarray(start), np.asarray(tuned)))
    band = np.where(mask, math.degrees(experiment.orientation_band),
                    experiment.position_band * 1e3)
    summary["band_mm_deg"] = [float(v) for v in band]
    summary["goal"] = {key: goal_verdict(summary[key], band, evaluator.goal_limit,
                                         goal_share(experiment.robot))
                       for key in ("start", "tuned")}
    return summary


def _validate_file(args, say, robot, experiment, payload, paths, scenarios, space,
                   engine, out, vector) -> int:
    """``--validate FILE``: the validation of a gain file against the first guess."""
    mask = task_angle_mask(robot.manifest)
    band = np.where(mask, experiment.orientation_band, experiment.position_band)
    evaluator = Evaluator(engine, Study(robot.name, experiment), scenarios, band, Weights(),
                          tv_limit(robot.manifest))
    summary = validate(evaluator, space.base, vector, experiment, paths, payload, mask)
    _write_text(out / "validation.json", json.dumps(
        {"robot": robot.name, "gains": str(args.validate), "payload_kg": payload,
         "trajectories": {k: repr(v) for k, v in paths.items()}, "validation": summary},
        indent=1) + "\n")
    _print_summary(summary, say)
    say(f"wrote {out / 'validation.json'} (tuned = {args.validate})")
    return 0


def _no_worse(start: dict, tuned: dict) -> dict[str, bool]:
    """Per validation scenario: tuned has no larger error after settling on any coordinate,
    no smaller share inside the band and no more saturated samples than the first guess
    (so two identical sets are no worse than each other). A scenario where tuned failed
    is worse unless the first guess failed too."""
    out = {}
    for name, a in start.items():
        b = tuned[name]
        a_failed = "failed" in a or a["max_error_after_settle_mm_deg"] is None
        if "failed" in b or b["max_error_after_settle_mm_deg"] is None:
            out[name] = a_failed
        elif a_failed:
            out[name] = True
        else:
            out[name] = bool(
                np.all(np.asarray(b["max_error_after_settle_mm_deg"])
                       <= np.asarray(a["max_error_after_settle_mm_deg"]))
                and b["share_inside_band"] >= a["share_inside_band"]
                and b["saturation_count"] <= a["saturation_count"])
    return out


def early_stop_share(robot_name: str) -> float:
    """The in-band share the best set needs on the tuning plants before the search stops
    short of its cap: the goal's, with ``GOAL_MARGIN`` of its out-of-band allowance kept
    for the held-out trajectory (0.95 → 0.96; 0.985 → 0.988 on the paper's arm)."""
    return 1.0 - (1.0 - GOAL_MARGIN) * (1.0 - goal_share(robot_name))


def goal_share(robot_name: str) -> float:
    """The in-band share the goal asks on the held-out plants: 98.5 % on the paper's arm
    (its tuned file's own figure), 95 % elsewhere."""
    return PAPER_SHARE if robot_name == plan.PAPER_ROBOT else GOAL_SHARE


def goal_verdict(rows: dict, band, tv_limit=None, min_share: float = 0.0) -> dict:
    """The goal on the held-out trajectory C over payload 0…P × friction ×0.7…×1.3: every
    coordinate's max error after settling inside its band (mm, °), no saturation, the
    smallest share inside the band at least ``min_share``, and every joint's input
    variation at most ``tv_limit`` (V/s per joint; None: not checked). Returns the
    verdict, the worst error per coordinate, the smallest share inside the band, the
    saturated samples, the largest variation per joint and the reasons it is not met,
    over the ``HOLDOUT_PREFIX`` rows."""
    held = {k: r for k, r in rows.items() if k.startswith(HOLDOUT_PREFIX)}
    if not held:
        raise ValueError("goal_verdict: no held-out rows")
    if any("failed" in r or r["max_error_after_settle_mm_deg"] is None for r in held.values()):
        failed = sorted(k for k, r in held.items() if "failed" in r)
        return {"met": False, "failed": failed,
                "reasons": [f"{k}: {held[k]['failed']}" for k in failed]}
    worst = np.max([r["max_error_after_settle_mm_deg"] for r in held.values()], axis=0)
    saturation = int(sum(r["saturation_count"] for r in held.values()))
    share = float(min(r["share_inside_band"] for r in held.values()))
    tv = np.max([r["tv_per_second"] for r in held.values()], axis=0)
    band = np.asarray(band, dtype=float)
    reasons = [f"coordinate {i + 1}: {worst[i]:.3g} over the band {band[i]:g}"
               for i in np.flatnonzero(worst > band)]
    if saturation:
        reasons.append(f"saturated in {saturation} joint samples")
    if share < min_share:
        reasons.append(f"{100 * share:.1f} % in band, under {100 * min_share:.1f} %")
    if tv_limit is not None:
        limit = np.asarray(tv_limit, dtype=float)
        reasons += [f"joint {i + 1}: input variation {tv[i]:.3g} V/s over {limit[i]:.3g}"
                    for i in np.flatnonzero(tv > limit)]
    return {"met": not reasons, "worst_error_mm_deg": [float(v) for v in worst],
            "least_share_inside_band": share, "saturation_count": saturation,
            "max_tv_per_second": [float(v) for v in tv], "plants": len(held),
            "reasons": reasons}


def _worst_plant(rows: dict, band) -> str | None:
    """The held-out row with the largest error in band units (None if one failed)."""
    held = {k: r for k, r in rows.items() if k.startswith(HOLDOUT_PREFIX)}
    if any("failed" in r or r["max_error_after_settle_mm_deg"] is None for r in held.values()):
        return None
    return max(held, key=lambda k: float(np.max(
        np.asarray(held[k]["max_error_after_settle_mm_deg"]) / np.asarray(band))))


def _row_text(row: dict) -> str:
    if "failed" in row or row["max_error_after_settle_mm_deg"] is None:
        return f"failed: {row.get('failed', 'no error after settling')}"
    return (f"{' '.join(f'{v:.3f}' for v in row['max_error_after_settle_mm_deg'])} | "
            f"{100 * row['share_inside_band']:.1f}% | sat {row['saturation_count']} | "
            f"TV {max(row['tv_per_second']):.3g}")


def _print_summary(summary: dict, say) -> None:
    """The goal per gain set, the worst held-out plant of each side by side, why each
    failed scenario failed, and the per-scenario table."""
    for key, goal in summary["goal"].items():
        if "failed" in goal:
            text = "failed: " + "; ".join(goal["reasons"])
        else:
            text = (f"worst {' '.join(f'{v:.3f}' for v in goal['worst_error_mm_deg'])} mm/°, "
                    f"least {100 * goal['least_share_inside_band']:.1f}% in band, "
                    f"saturation {goal['saturation_count']}, largest input variation "
                    f"{max(goal['max_tv_per_second']):.3g} V/s")
            if goal["reasons"]:
                text += " (" + "; ".join(goal["reasons"]) + ")"
        say(f"goal on held-out C ({key}): {'met' if goal['met'] else 'not met'}: {text}")
    band = summary.get("band_mm_deg")
    if band is not None:
        for key in ("start", "tuned"):
            worst = _worst_plant(summary[key], band)
            if worst is not None:
                say(f"worst held-out plant ({key}): {worst}: {_row_text(summary[key][worst])}"
                    f"; the other set there: "
                    f"{_row_text(summary['tuned' if key == 'start' else 'start'][worst])}")
    no_worse = summary["tuned_no_worse"]
    same = summary.get("same_gains", False)
    say(f"tuned no worse than the first guess on {sum(no_worse.values())} of {len(no_worse)} "
        f"validation scenarios" + (" (the two gain sets are the same)" if same else ""))
    for key in ("start", "tuned"):
        say(f"{key}: max error after settling [mm/°] | inside band | saturation | TV [V/s]")
        for name, row in summary[key].items():
            print(f"    {name:<40s} {_row_text(row)}")


if __name__ == "__main__":
    sys.exit(main())
