"""`python -m cso_codegen sweep`: grids and Monte-Carlo samples over gains and plant.

Parameters (``NAME``):
- plant: ``payload`` [kg], ``coulomb_scale``, ``viscous_scale``, ``friction_scale``
  (both frictions), ``resolution_scale`` (encoder), ``sample_period`` [s]
  (runtime/experiment/scenarios.py);
- gains: ``Kp``, ``Lambda_x``, ``Lambda_z``, ``K_beta``, ``K_gamma``, ``k_d``, ``k``,
  ``sign_eps``. A matrix gain's value sets every diagonal entry; ``Kp[0]`` sets one
  (0-based).

- ``--grid NAME=LO:HI:N`` (N points, LO…HI) or ``--grid NAME=V1,V2,…``: the runs are the
  Cartesian product of every ``--grid``;
- ``--sample NAME=LO:HI[:log]`` with ``--samples N``: N Monte-Carlo draws, uniform (or
  log-uniform) and independent, seeded by ``--seed``;
- ``--robustness N``: the robustness report of one gain set over N sampled plants:
  payload U(0, 30 % of the link masses), Coulomb and viscous friction log-U(×0.5, ×2)
  each, encoder resolution log-U(×1, ×4).

The gains are ``--gains FILE``, else the experiment's (or, for a robot without one, the
model-based first guess of studies/plan.py). Writes into ``--out``: ``runs.csv`` (one row
per run, SI units; also ``runs.parquet`` where pyarrow is installed), ``report.json``
(settings, per-metric distributions, failed runs with their reasons; written last, it
names the run: ``tool`` and ``config``), heat maps
(``heatmap_<metric>.png``) of two-parameter grids, ``robustness.png`` of one-parameter
grids, and ``distributions.png`` of samples. A failed run (non-finite state, or a
non-finite metric such as an input variation that overflowed) is a row with its reason.
It is left out of every distribution and marked "fail" in the heat maps. report.json is
strict JSON (no NaN or Infinity). An ``--out`` that holds a result file no sweep wrote,
or another sweep's results, is refused unless ``--force``; every file is written whole
(a private folder in ``--out``, then one rename per file). Bad input exits 2 with a
message naming the parameter.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..runtime.experiment.definition import ExperimentError
from ..runtime.experiment.gains import MATRIX_GAINS, SCALAR_GAINS, GainsError, load_gains
from ..runtime.experiment.scenarios import (
    PLANT_PARAMETERS,
    Scenario,
    ScenarioError,
    check_plant_value,
)
from ..runtime.experiment.task import task_angle_mask
from ..runtime.load.artifacts import ArtifactError, add_generated_option, use_generated
from ..runtime.show.simulate import progress_printer
from . import plan
from .engine import EngineError, RunSpec, Study, make_engine

EXIT_BAD_INPUT = 2
PLANT_NAMES = tuple(PLANT_PARAMETERS) + ("friction_scale",)
GAIN_NAMES = MATRIX_GAINS + SCALAR_GAINS
METRICS = ("error_after_settle", "share_inside_band", "tv_mean", "saturation_count")
TOOL = "cso_codegen sweep"
# every file a sweep may write into --out; report.json, written last, says which run
RESULTS = ("runs.csv", "runs.parquet", "robustness.png", "distributions.png",
           *(f"heatmap_{m}.png" for m in METRICS[:3]), "report.json")


class SweepError(ValueError):
    """Bad sweep input; the message names the parameter and the rule."""


@dataclass(frozen=True)
class Axis:
    name: str
    values: tuple[float, ...] = ()
    low: float = 0.0
    high: float = 0.0
    log: bool = False


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise SweepError(f"{where}: must be finite, got {text!r}")
    return value


_GAIN_ENTRY = re.compile(r"^([A-Za-z_]+)\[(\d+)\]$")
MAX_SEED = 2**63 - 1
MAX_RUNS = 100_000  # rows of one sweep, each held in memory with its metrics


def check_name(name: str, n: int) -> None:
    match = _GAIN_ENTRY.match(name)
    base = match.group(1) if match else name
    if match and match.group(2) != str(int(match.group(2))):
        # Kp[00] is Kp[0]: one axis under two names would label rows wrongly
        raise SweepError(f"parameter {name!r}: write the entry as "
                         f"{base}[{int(match.group(2))}] (no leading zeros)")
    if base not in PLANT_NAMES + GAIN_NAMES:
        raise SweepError(f"unknown parameter {name!r} (plant: {', '.join(PLANT_NAMES)}; "
                         f"gains: {', '.join(GAIN_NAMES)}, a matrix gain's entry as Kp[0])")
    if match:
        if base not in MATRIX_GAINS:
            raise SweepError(f"parameter {name!r}: only matrix gains have entries")
        if int(match.group(2)) >= n:
            raise SweepError(f"parameter {name!r}: the robot has {n} entries (0…{n - 1})")


def check_value(name: str, value: float) -> None:
    base = _GAIN_ENTRY.match(name).group(1) if _GAIN_ENTRY.match(name) else name
    if base in PLANT_NAMES:
        try:
            check_plant_value("coulomb_scale" if base == "friction_scale" else base, value)
        except ScenarioError as exc:
            raise SweepError(f"{name}: {exc}") from None
    elif base == "sign_eps":
        if value < 0:
            raise SweepError(f"{name}: must be >= 0, got {value:g}")
    elif value <= 0:
        raise SweepError(f"{name}: a gain must be > 0, got {value:g}")


def parse_axis(text: str, option: str, n: int) -> Axis:
    if "=" not in text:
        raise SweepError(f"{option} {text!r}: expected NAME=LO:HI:N or NAME=V1,V2,…")
    name, spec = (part.strip() for part in text.split("=", 1))
    check_name(name, n)
    where = f"{option} {name}"
    if option == "--sample":
        parts = spec.split(":")
        if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
            raise SweepError(f"{where}: expected LO:HI or LO:HI:log, got {spec!r}")
        low, high = (_number(p, where) for p in parts[:2])
        log = len(parts) == 3
        if low > high:
            raise SweepError(f"{where}: range {low:g}:{high:g} is empty (LO > HI)")
        if log and low <= 0:
            raise SweepError(f"{where}: a log range needs LO > 0, got {low:g}")
        for value in (low, high):
            check_value(name, value)
        return Axis(name, low=low, high=high, log=log)
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise SweepError(f"{where}: expected LO:HI:N, got {spec!r}")
        low, high = (_number(p, where) for p in parts[:2])
        try:
            count = int(parts[2])
        except ValueError:
            raise SweepError(f"{where}: N must be an integer, got {parts[2]!r}") from None
        if count < 1:
            raise SweepError(f"{where}: N must be at least 1, got {count}")
        if count > MAX_RUNS:
            raise SweepError(f"{where}: N = {count} points; at most {MAX_RUNS:,} runs in "
                             f"one sweep (every row is held in memory)")
        if low > high:
            raise SweepError(f"{where}: range {low:g}:{high:g} is empty (LO > HI)")
        values = tuple(np.linspace(low, high, count).tolist()) if count > 1 else (low,)
    else:
        values = tuple(_number(p, where) for p in spec.split(",") if p.strip())
        if not values:
            raise SweepError(f"{where}: no values")
    for value in values:
        check_value(name, value)
    return Axis(name, values=values)


def apply(point: dict[str, float], base_vector: np.ndarray, layout: list[dict]
          ) -> tuple[np.ndarray, Scenario]:
    """The gain vector and scenario of one point of the sweep."""
    vector = base_vector.copy()
    plant = {}
    offsets = {e["name"]: (e["offset"], e["size"]) for e in layout}
    for name, value in point.items():
        match = _GAIN_ENTRY.match(name)
        if match:
            lo, _ = offsets[match.group(1)]
            vector[lo + int(match.group(2))] = value
        elif name in offsets:
            lo, size = offsets[name]
            vector[lo:lo + size] = value
        elif name == "friction_scale":
            plant["coulomb_scale"] = plant["viscous_scale"] = value
        else:
            plant[name] = value
    label = ",".join(f"{k}={v:.6g}" for k, v in point.items()) or "nominal"
    return vector, Scenario(label, **plant)


def points_of(args, axes: list[Axis], samples: list[Axis], n_samples: int, seed: int
              ) -> list[dict[str, float]]:
    if axes:
        return [dict(zip([a.name for a in axes], combo))
                for combo in itertools.product(*(a.values for a in axes))]
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(n_samples):
        point = {}
        for axis in samples:
            if axis.log:
                point[axis.name] = float(math.exp(rng.uniform(math.log(axis.low),
                                                              math.log(axis.high))))
            else:
                point[axis.name] = float(rng.uniform(axis.low, axis.high))
        points.append(point)
    return points


def row_of(run: int, point: dict, metrics: dict, band: np.ndarray, mask) -> dict:
    row = {"run": run, **point, "ok": bool(metrics.get("ok")), "reason": metrics.get("reason",
                                                                                      "")}
    n = band.size
    if not row["ok"]:
        return row
    te, u = metrics["tracking_error"], metrics["input"]
    after = te["max_abs_after_settle"]
    if None not in after:
        row["error_after_settle"] = float(np.max(np.asarray(after) / band))
        for i, v in enumerate(after):
            row[f"max_error_after_settle_{i}"] = v
    for i in range(n):
        row[f"rms_error_{i}"] = te["rms"][i]
        row[f"tv_{i}"] = u["total_variation_per_second"][i]
        row[f"u_min_{i}"], row[f"u_max_{i}"] = u["min"][i], u["max"][i]
    row["share_inside_band"] = te["share_all_inside_band"]
    row["tv_mean"] = float(np.mean(u["total_variation_per_second"]))
    row["saturation_count"] = u["saturation_count"]
    row["inside_limits"] = metrics["joints"]["inside_limits"]
    bad = [f"{k} = {v!r}" for k, v in row.items() if k not in point and k != "run"
           and isinstance(v, float) and not math.isfinite(v)]
    if bad:  # a run is a number or a failure, as in simulate: never an ok row with inf
        return {"run": run, **point, "ok": False,
                "reason": "non-finite metric: " + ", ".join(bad[:4])
                          + (f" and {len(bad) - 4} more" if len(bad) > 4 else "")}
    return row


def write_table(rows: list[dict], folder: Path) -> list[str]:
    columns: list[str] = []
    for row in rows:
        for key in row:
            if key not in columns:
                columns.append(key)
    with (folder / "runs.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(rows)
    written = ["runs.csv"]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({c: [row.get(c) for row in rows] for c in columns})
    pq.write_table(table, folder / "runs.parquet")
    return written + ["runs.parquet"]


def distributions(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["ok"]]
    out = {"runs": len(rows), "failed": len(rows) - len(ok)}
    for metric in METRICS:
        values = np.array([r[metric] for r in ok if metric in r], dtype=float)
        if values.size:
            q = np.quantile(values, [0.0, 0.05, 0.5, 0.95, 1.0])
            stats = dict(zip(("min", "p05", "median", "p95", "max"), q.tolist()))
            stats["mean"] = float(np.sum(values / values.size))  # no overflow at 1e308
            # finite metrics can still interpolate past the doubles: null, never NaN
            out[metric] = {k: (v if math.isfinite(v) else None) for k, v in stats.items()}
    return out


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen sweep",
        description="Closed-loop runs over a grid or Monte-Carlo samples of gains and plant "
                    "parameters; one row per run in runs.csv, heat maps and distributions "
                    "as PNG, report.json.")
    parser.add_argument("--robot", required=True, metavar="NAME")
    parser.add_argument("--experiment", type=Path, metavar="FILE")
    parser.add_argument("--gains", type=Path, metavar="FILE",
                        help="gain TOML (default: the experiment's, or the first guess)")
    parser.add_argument("--grid", action="append", default=[], metavar="NAME=LO:HI:N")
    parser.add_argument("--sample", action="append", default=[], metavar="NAME=LO:HI[:log]")
    parser.add_argument("--samples", type=int, default=None, help="Monte-Carlo draws")
    parser.add_argument("--robustness", type=int, default=None, metavar="N",
                        help="robustness report of the gain set over N sampled plants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--dask", action="store_true",
                        help="run on an in-process Dask LocalCluster (2 workers)")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address")
    parser.add_argument("--force", action="store_true",
                        help="replace results in --out that this sweep did not write (a "
                             "file of the same name, or another sweep's)")
    add_generated_option(parser)
    return parser


@dataclass
class _Plan:
    """A sweep checked before any run: what runs, from which gains, into which folder."""

    robot: object
    experiment: object
    source: str
    axes: list
    samples: list
    points: list
    specs: list
    config: dict
    previous: object


def _plan(args) -> _Plan:
    """Robot, experiment, gains, the axes and the run list, ``--out`` created; every
    problem is `SweepError`-like bad input, found before any run."""
    from ..runtime.load.loader import load_robot

    use_generated(args.generated)
    robot = load_robot(args.robot, backend="compiled")
    experiment = plan.study_experiment(robot, args.experiment)
    if args.gains:
        gains, source = load_gains(args.gains), str(args.gains)
    else:
        gains, source = plan.seed_gains(robot, experiment)
    layout = robot.manifest["controller"]["gain_layout"]
    base = gains.vector(robot.dof, layout)
    if not 0 <= args.seed <= MAX_SEED:
        raise SweepError(f"--seed: must be an integer in [0, 2**63 - 1], got {args.seed}")
    axes, samples, n_samples = _axes_of(args, robot)
    _check_sample_periods(axes + samples, experiment)
    config = _config(robot, experiment, source, base, axes + samples, n_samples, args.seed)
    previous = check_out(args.out, config, args.force)
    try:  # before the runs: a --out that cannot hold the results is bad input
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"--out {args.out}: {exc.strerror or exc}") from None
    points = points_of(args, axes, samples, n_samples or 0, args.seed)
    specs = []
    for i, point in enumerate(points):
        vector, scenario = apply(point, base, layout)
        specs.append(RunSpec(i, tuple(float(v) for v in vector), scenario))
    return _Plan(robot, experiment, source, axes, samples, points, specs, config, previous)


def _report(args, p: _Plan, results: dict, elapsed: float, engine_name: str):
    """(rows of runs.csv, report.json's content) of the finished runs."""
    mask = task_angle_mask(p.robot.manifest)
    band = np.where(mask, p.experiment.orientation_band, p.experiment.position_band)
    rows = [row_of(s.id, p.points[s.id], results[s.id], band, mask) for s in p.specs]
    report = {"tool": TOOL, "config": p.config,
              "robot": p.robot.name, "experiment": p.experiment.source, "gains": p.source,
              "parameters": [vars(a) for a in p.axes + p.samples], "seed": args.seed,
              "runs_per_second": len(p.specs) / elapsed, "engine": engine_name,
              "distribution": distributions(rows),
              "failed": [{"run": r["run"], "reason": r["reason"]} for r in rows if not r["ok"]]}
    return rows, report


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    say = progress_printer(7)
    try:
        p = _plan(args)
        try:
            engine = make_engine(args.scheduler, args.dask, args.threads)
        except EngineError as exc:
            raise SweepError(f"--scheduler: {exc}") from None
    except (ArtifactError, ExperimentError, GainsError, SweepError) as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_BAD_INPUT
    say(f"{p.robot.name}: {len(p.specs)} runs of {p.experiment.duration:g} s, gains "
        f"{p.source}, engine {engine.name}")
    t0 = time.perf_counter()
    try:
        results = engine.evaluate(Study(p.robot.name, p.experiment), p.specs)
    finally:
        engine.close()
    elapsed = max(time.perf_counter() - t0, 1e-9)
    say(f"{len(p.specs)} runs in {elapsed:.2f} s ({len(p.specs) / elapsed:.1f} runs/s)")
    rows, report = _report(args, p, results, elapsed, engine.name)
    try:
        written = _write_results(args, p.axes, p.samples, rows, p.robot, report, p.previous)
    except OSError as exc:
        sys.stderr.write(f"error: --out {args.out}: writing failed ({exc.strerror or exc}); "
                         f"the results there are the earlier ones, whole\n")
        return EXIT_BAD_INPUT
    say(f"wrote {', '.join(written)} to {args.out}")
    _print_distribution(report["distribution"])
    return 0


def _axes_of(args, robot) -> tuple[list, list, int | None]:
    """(grid axes, sampled axes, sample count) of the command line, checked: one kind of
    sweep, a budget for samples, no parameter twice; ``--robustness N`` samples payload,
    friction and encoder resolution itself."""
    axes = [parse_axis(t, "--grid", robot.dof) for t in args.grid]
    samples = [parse_axis(t, "--sample", robot.dof) for t in args.sample]
    n_samples = args.samples
    if args.robustness is not None:
        if axes or samples:
            raise SweepError("--robustness samples its own plants: give no --grid or "
                             "--sample with it")
        payload = plan.default_payload(robot)
        samples = [Axis("payload", low=0.0, high=payload),
                   Axis("coulomb_scale", low=0.5, high=2.0, log=True),
                   Axis("viscous_scale", low=0.5, high=2.0, log=True),
                   Axis("resolution_scale", low=1.0, high=4.0, log=True)]
        n_samples = args.robustness
        if n_samples < 1:
            raise SweepError(f"--robustness: needs at least 1 plant, got {n_samples}")
    if axes and samples:
        raise SweepError("give --grid or --sample, not both")
    if not axes and not samples:
        raise SweepError("nothing to sweep: give --grid, --sample or --robustness")
    if samples and (n_samples is None or n_samples < 1):
        raise SweepError(f"--samples: a budget of at least 1 run is needed, got "
                         f"{n_samples}")
    runs = math.prod(len(a.values) for a in axes) if axes else n_samples
    if runs > MAX_RUNS:
        what = ("the grid's product" if axes else
                "--robustness" if args.robustness is not None else "--samples")
        raise SweepError(f"{what}: {runs:,} runs; at most {MAX_RUNS:,} in one sweep (every "
                         f"row is held in memory)")
    names = [a.name for a in axes + samples]
    if len(set(names)) != len(names):
        raise SweepError(f"a parameter is given twice: {names}")
    for name in names:  # Kp and Kp[0] both set Kp[0]: which one wins is not for us to say
        match = _GAIN_ENTRY.match(name)
        if match and match.group(1) in names:
            raise SweepError(f"parameter {name!r}: {match.group(1)} sets every entry "
                             f"already; give {match.group(1)} or its entries, not both")
    return axes, samples, n_samples


def _check_sample_periods(axes: list[Axis], experiment) -> None:
    """Every sample_period of the sweep gives a run of at most MAX_SAMPLES samples (as
    an experiment file's; the series are held in memory) and no more than the run."""
    from ..runtime.experiment.definition import MAX_SAMPLES

    for axis in axes:
        if axis.name != "sample_period":
            continue
        shortest = min(axis.values) if axis.values else axis.low
        longest = max(axis.values) if axis.values else axis.high
        if experiment.duration / shortest > MAX_SAMPLES:
            raise SweepError(f"sample_period: {shortest:g} s gives "
                             f"{experiment.duration / shortest:.3g} samples of the "
                             f"{experiment.duration:g} s run; at most {MAX_SAMPLES:,} (every "
                             f"series is held in memory)")
        if longest > experiment.duration:
            raise SweepError(f"sample_period: {longest:g} s is longer than the "
                             f"{experiment.duration:g} s run")


def _print_distribution(dist: dict) -> None:
    print(f"  runs {dist['runs']}, failed {dist['failed']}")
    for metric in METRICS:
        if metric in dist:
            d = dist[metric]
            print(f"  {metric:<20s} median {d['median']:.4g}  p95 {d['p95']:.4g}  "
                  f"max {d['max']:.4g}")


def _config(robot, experiment, source, base, axes, n_samples, seed) -> str:
    """What makes two sweeps the same run: robot (and its description), experiment,
    gains, parameters, sample count and seed."""
    text = json.dumps([robot.name, robot.manifest["description"]["sha256"],
                       repr(experiment), source, [float(v) for v in base],
                       [vars(a) for a in axes], n_samples, seed], sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _owner(report: Path) -> str | None:
    """The config of the sweep that wrote ``report`` (report.json), or None when it is not
    a sweep's."""
    try:
        if report.is_symlink() or report.stat().st_size > 64 << 20:
            return None
        doc = json.loads(report.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if isinstance(doc, dict) and doc.get("tool") == TOOL and isinstance(doc.get("config"), str):
        return doc["config"]
    return None


def check_out(out: Path, config: str, force: bool) -> set[str]:
    """Refuse an --out that holds results this sweep would replace and did not write:
    a file named as one of RESULTS without a sweep's report.json beside it, or the
    results of a sweep with other settings; ``force`` replaces them. Returns the result
    files of an earlier sweep there (removed once the new ones are in place)."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out}: is a file, not a folder")
    present = [n for n in RESULTS if (out / n).exists() or (out / n).is_symlink()]
    if not present:
        return set()
    owner = _owner(out / "report.json")
    if not force:
        if owner is None:
            shown = ", ".join(present[:3]) + (", ..." if len(present) > 3 else "")
            raise SweepError(f"--out {out}: holds {shown}, which no sweep wrote (no "
                             f"report.json of a sweep); choose another --out, or --force "
                             f"to replace them")
        if owner != config:
            raise SweepError(f"--out {out}: holds the results of another sweep (robot, "
                             f"experiment, gains, parameters or seed differ); choose another "
                             f"--out, or --force to replace them")
    return set(present) if owner is not None else set()


def _write_results(args, axes, samples, rows, robot, report, previous: set[str]) -> list[str]:
    """Every result written into a private folder in --out, then renamed into place one by
    one (each file whole or not at all), report.json last; an earlier sweep's results
    that this one does not write are then removed."""
    args.out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".sweep-", dir=args.out))
    try:
        written = write_table(rows, staging) + _figures(axes, samples, rows, args, robot,
                                                        staging)
        # strict JSON: every number is finite (a failed run is a reason, not a NaN)
        (staging / "report.json").write_text(json.dumps(report, indent=1, allow_nan=False)
                                             + "\n")
        written.append("report.json")
        for name in written:
            with open(staging / name, "rb") as handle:
                os.fsync(handle.fileno())
            os.replace(staging / name, args.out / name)
        for name in sorted(previous - set(written)):
            (args.out / name).unlink(missing_ok=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return written


def _figures(axes, samples, rows, args, robot, folder: Path) -> list[str]:
    from .report import distributions_plot, heat_map, line_plot

    def metric_values(metric):
        return np.array([r.get(metric, np.nan) if r["ok"] else np.nan for r in rows],
                        dtype=float)

    written = []
    if len(axes) == 2:
        (a, b) = axes
        for metric in METRICS[:3]:
            grid = metric_values(metric).reshape(len(a.values), len(b.values)).T
            heat_map(a.name, a.values, b.name, b.values, grid, f"{robot.name}: {metric}",
                     folder / f"heatmap_{metric}.png")
            written.append(f"heatmap_{metric}.png")
    elif len(axes) == 1:
        line_plot(axes[0].name, axes[0].values,
                  {m: metric_values(m) for m in METRICS}, folder / "robustness.png")
        written.append("robustness.png")
    elif samples:
        distributions_plot({m: metric_values(m) for m in METRICS[:3]},
                           folder / "distributions.png",
                           f"{robot.name}: {len(rows)} sampled runs")
        written.append("distributions.png")
    return written


if __name__ == "__main__":
    sys.exit(main())
