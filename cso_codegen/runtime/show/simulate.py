"""`python -m cso_codegen simulate`: the paper's Section 4 experiment in simulation.

Runs the experiment (default: the shipped ``data/paper_experiment.toml``) with the
control-observer — or, with ``--compare``, every variant of `compare_variants` — and
writes into ``--out``:

- ``metrics.json``: per variant the tracking/observation error statistics, the input
  range, saturation count and total variation per second (SI units, stated inside);
- ``timeseries.npz``: every series of every variant, keys ``<variant>/<series>``;
- ``fig3_tracking.png``, ``fig4_errors.png``, ``fig5_inputs.png``: the paper's Figs. 3–5
  for the first variant (with ``--compare`` also ``<variant>/fig*.png`` for the others);
- ``--plant mujoco`` runs on the exported MJCF instead (runtime/loop/mujoco_plant.py);
  ``--plant both`` adds the first variant on MuJoCo (``<variant>_mujoco``) and
  ``fig_plants.png``; ``--animate`` adds ``animation.gif`` / ``.mp4`` (runtime/show/animate.py).

All files are produced in a temporary folder first and moved into place at the end, so
a failed run leaves ``--out`` as it was. Bad input (experiment or gain file) is reported
as ``file: field: rule`` with exit status 2; a refused pre-flight exits 1; a run that
diverges (the controller refuses a step, or a series goes non-finite) exits 3, saying
when and what, and naming the part that left its range first (plant or controller,
which joint or coordinate, which quantity: runtime/loop/divergence.py). It still writes the
run up to its last finite sample: ``metrics.json`` (with a ``diverged`` entry),
``timeseries.npz`` and the figures. ``metrics.json`` is strict JSON (no NaN).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..experiment.default_experiment import (
    DefaultExperimentError,
    gains_origin,
    write_default_experiment,
)
from ..experiment.definition import (
    OBSERVER_STARTS,
    PAPER_EXPERIMENT,
    ExperimentError,
    Variant,
    compare_variants,
    initial_joints,
    load_experiment,
)
from ..experiment.gains import GainsError, load_gains
from ..experiment.preflight import DEFAULT_THRESHOLD
from ..experiment.task import task_angle_mask
from ..load.artifacts import ArtifactError, add_generated_option, use_generated
from ..loop.control_observer import ControlObserverError
from ..loop.mujoco_plant import PLANTS
from ..loop.run import DivergedRun, experiment_plant, run_experiment

EXIT_REFUSED = 1
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
ENGINES = ("python", "compiled")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen simulate",
        description="Close the control-observer loop on the simulated robot (the paper's "
                    "Section 4 by default) and write metrics.json, timeseries.npz and "
                    "the paper's Figs. 3-5 as PNG.")
    parser.add_argument("--experiment", type=Path, default=None, metavar="FILE",
                        help="experiment TOML (default: the shipped paper_experiment.toml; "
                             "with --robot of another robot, that robot's default "
                             "experiment, written to OUT/experiment/)")
    parser.add_argument("--robot", metavar="NAME",
                        help="generated robot to use instead of the experiment's")
    parser.add_argument("--gains", type=Path, metavar="FILE",
                        help="gain TOML instead of the experiment's (default: the paper's)")
    parser.add_argument("--out", type=Path, default=Path("out/simulate"), metavar="DIR",
                        help="output folder (default: ./out/simulate)")
    parser.add_argument("--compare", action="store_true",
                        help="also run the observer with the other x̂(0), without s_d, and "
                             "the backward-difference baseline with and without s_d")
    parser.add_argument("--observer-start", choices=OBSERVER_STARTS, default=None,
                        help="x̂(0) = x_d(0) ('desired') or x(0) ('measured'); default: "
                             "the experiment file's")
    parser.add_argument("--preflight-threshold", type=float, default=DEFAULT_THRESHOLD,
                        metavar="C",
                        help="refuse the run if x_d(t) comes closer than this conditioning "
                             f"to a singularity (Remark 1; default {DEFAULT_THRESHOLD:g})")
    parser.add_argument("--skip-preflight", action="store_true",
                        help="run without the singularity pre-flight of x_d(t)")
    parser.add_argument("--engine", choices=ENGINES, default="python",
                        help="python (default): the loop in Python over "
                             "ControlObserver.step and Plant.step; compiled: the whole "
                             "loop as one generated function compiled to C (same numbers, "
                             "about twice as fast at 10 plant sub-steps; built once, "
                             "cached). The backward-difference baselines of --compare run "
                             "in Python")
    parser.add_argument("--plant", choices=PLANTS, default="native",
                        help="native (default): the generated model with exact stick-slip "
                             "friction; mujoco: the exported MJCF on MuJoCo (optional "
                             "package 'mujoco', Python loop); both: also the first variant "
                             "on MuJoCo, side by side (fig_plants.png, table)")
    parser.add_argument("--animate", action="store_true",
                        help="also write animation.gif (and .mp4 where ffmpeg is) of the "
                             "first variant: the arm, desired and actual tool path")
    add_generated_option(parser)
    return parser


def _mm_deg(values, mask) -> np.ndarray:
    return np.asarray(values, dtype=float) * np.where(mask, 180.0 / np.pi, 1e3)


def _cell(x: float, width: int, decimals: int) -> str:
    """``x`` in fixed point, or in three significant digits once it would not fit."""
    return f"{x:{width}.{decimals}f}" if abs(x) < 1e4 else f"{x:{width}.3g}"


def metrics_table(results, mask: np.ndarray, settle_time: float = 2.0) -> str:
    """One row per variant: the numbers of the paper's claims, in mm, degrees and volts
    (``mask``: which task coordinates are angles; maxima after ``settle_time``)."""
    def triple(v, width=6, decimals=3):
        return " ".join(_cell(x, width, decimals) for x in v)

    width = max(len(r.variant.name) for r in results)
    axes = "[" + " ".join("°" if angle else "mm" for angle in mask) + "]"
    after = f"t≥{settle_time:g}s"
    head = (f"{'variant':<{width}}  {'RMS Δx ' + axes:<20s}  "
            f"{f'max Δx {after} ' + axes:<20s}  {'in band':>7s}  "
            f"{f'max z {after} ' + axes:<20s}  {'u min..max [V]':>14s}  "
            f"{'sat':>4s}  {'TV [V/s] per joint':<20s}")
    lines = [head, "-" * len(head)]
    for r in results:
        m = r.metrics
        te, oe, u = m["tracking_error"], m["observation_error"], m["input"]
        lines.append(
            f"{r.variant.name:<{width}}  {triple(_mm_deg(te['rms'], mask)):<20s}  "
            f"{triple(_mm_deg(te['max_abs_after_settle'], mask)):<20s}  "
            f"{100 * te['share_all_inside_band']:6.1f}%  "
            f"{triple(_mm_deg(oe['max_abs_after_settle'], mask)):<20s}  "
            f"{_cell(min(u['min']), 6, 2)}..{_cell(max(u['max']), 5, 2)}  "
            f"{u['saturation_count']:4d}  "
            f"{triple(u['total_variation_per_second'], 6, 2):<20s}")
    return "\n".join(lines)


def _write_outputs(results, folder: Path, voltage_limit, compare: bool,
                   engine: str = "python", plant: str = "native",
                   diverged: dict | None = None) -> None:
    from .plots import paper_figures

    experiment = results[0].experiment
    doc = {
        "experiment": {
            "source": experiment.source, "robot": experiment.robot,
            "gains": str(experiment.gains_file), "duration": experiment.duration,
            "sample_period": experiment.sample_period, "coulomb": experiment.coulomb,
            "substeps": experiment.substeps, "quantize": experiment.quantize,
            "engine": engine, "plant": plant,
        },
        "variants": {
            r.variant.name: {"label": r.variant.label, "controller": r.variant.controller,
                             "observer_start": r.variant.observer_start,
                             "with_sd": r.variant.with_sd, "metrics": r.metrics}
            for r in results},
    }
    if diverged:
        doc["diverged"] = diverged
    text = json.dumps(_strict(doc), indent=2, sort_keys=True, allow_nan=False)
    (folder / "metrics.json").write_text(text + "\n")
    arrays = {f"{r.variant.name}/{key}": value for r in results
              for key, value in r.series.items()}
    np.savez(folder / "timeseries.npz", **arrays)
    paper_figures(results[0], folder, voltage_limit)
    if compare:
        for r in results[1:]:
            paper_figures(r, folder / r.variant.name, voltage_limit)


def _strict(value):
    """``value`` with every non-finite float as None (JSON has no NaN or infinity)."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return _strict(value.tolist())
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def divergence(result) -> str | None:
    """When and where a run's series first went non-finite, or None."""
    from ..loop.divergence import first_nonfinite

    first = first_nonfinite(result.series)
    if first is None:
        return None
    k, name, i = first
    value = np.asarray(result.series[name]).reshape(len(result.series[name]), -1)[k, i]
    t = result.series["t"][k] if "t" in result.series else float("nan")
    return (f"{result.variant.name}: diverged at t = {t:.6g} s (sample {k}): "
            f"{name}[{i}] is {float(value)!r}")


def _check_out(out: Path) -> str | None:
    """Why ``--out`` cannot take the results (None: it can)."""
    existing = out
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"--out: {existing}: is a file, not a folder"
    try:  # a real probe: access() says yes to root on read-only mounts
        os.rmdir(tempfile.mkdtemp(dir=existing, prefix=".simulate-probe-"))
    except OSError as exc:
        return f"--out: {existing}: cannot create folders in it ({exc.strerror})"
    return None


def _move_into(source: Path, target: Path) -> None:
    """Move every file of ``source`` into ``target`` (replacing), keeping sub-folders."""
    for path in sorted(source.rglob("*")):
        if path.is_file():
            dest = target / path.relative_to(source)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(path), str(dest))


def _default_experiment_file(robot: str | None, out: Path, say) -> Path:
    """The paper's experiment, or for another robot its default one (written to out)."""
    from ..load.loader import load_robot

    if robot is None or robot == load_experiment(PAPER_EXPERIMENT).robot:
        return PAPER_EXPERIMENT
    path, gains_path = write_default_experiment(load_robot(robot), out / "experiment")
    say(f"no --experiment: the default experiment of {robot} (start pose away from "
        f"singularities), written to {path}; gains: {gains_origin(gains_path)}; plant "
        f"from the description:")
    for line in path.read_text().splitlines():
        if line.startswith(("#   ", "# warning")):
            print(line[1:], flush=True)
    return path


class _Stop(Exception):
    """End `main` with ``code``; ``message`` (if any) goes to stderr as ``error: …``."""

    def __init__(self, code: int, message: str | None = None):
        super().__init__(message)
        self.code, self.message = code, message


def _check_arguments(args) -> None:
    """The command line's own rules, before anything is loaded."""
    threshold = args.preflight_threshold
    if not (math.isfinite(threshold) and 0.0 <= threshold < 1.0):
        raise _Stop(EXIT_BAD_INPUT, f"--preflight-threshold: must be a number in [0, 1), "
                                    f"got {threshold!r}")
    problem = _check_out(args.out)
    if problem:
        raise _Stop(EXIT_BAD_INPUT, problem)
    if args.plant != "native" and args.engine == "compiled":
        raise _Stop(EXIT_BAD_INPUT, "--engine compiled closes the loop on the native plant "
                                    "only; use --engine python with --plant mujoco/both")
    try:
        use_generated(args.generated)
    except ArtifactError as exc:
        raise _Stop(EXIT_BAD_INPUT, str(exc)) from None


def _load_inputs(args, say):
    """(experiment, gains, robot), each checked against the others; bad input: exit 2."""
    from ..load.loader import load_robot

    try:
        if args.experiment is None:
            args.experiment = _default_experiment_file(args.robot, args.out, say)
        experiment = load_experiment(args.experiment, robot=args.robot)
        if args.observer_start:
            experiment = replace(experiment, observer_start=args.observer_start)
        gains = load_gains(args.gains) if args.gains else experiment.gains()
        robot = load_robot(experiment.robot)
        gains.vector(robot.dof, robot.manifest["controller"]["gain_layout"])
        try:
            initial_joints(robot, experiment.initial_pose, experiment.joint_guess)
        except ExperimentError as exc:
            raise ExperimentError(f"{experiment.source}: initial.pose: x(0) cannot be "
                                  f"reached: {exc}") from None
        if args.plant != "native":
            from ..loop.mujoco_plant import require_mujoco

            require_mujoco(robot)
    except (ExperimentError, GainsError, ArtifactError, DefaultExperimentError) as exc:
        raise _Stop(EXIT_BAD_INPUT, str(exc)) from None
    return experiment, gains, robot


def _preflight(args, experiment, robot, say) -> None:
    """Remark 1: refuse (exit 1) if x_d(t) comes too close to a singularity."""
    if args.skip_preflight:
        return
    from ..experiment.preflight import check_trajectory

    t_check = np.linspace(0.0, experiment.duration, 321)
    report = check_trajectory(robot, (t_check, experiment.trajectory.sample(t_check)[0]),
                              args.preflight_threshold, q_guess=experiment.joint_guess)
    say(f"pre-flight (Remark 1): {report.message}")
    if not report.ok:
        raise _Stop(EXIT_REFUSED)


def _make_plant(args, experiment, robot, python_loop: list[bool]):
    """The plant of every variant (the compiled loop takes only its graph)."""
    if args.plant == "mujoco":
        from ..loop.mujoco_plant import experiment_mujoco_plant

        return experiment_mujoco_plant(experiment, robot)
    # The compiled loop takes only the plant's graph: no compiled sample map needed.
    return experiment_plant(experiment, robot, "auto" if any(python_loop) else "vm")


class _Diverged(Exception):
    """A run diverged: ``result`` is the run up to its last finite sample (or None),
    ``report`` what to write and say about it."""

    def __init__(self, result, report: dict):
        super().__init__(report["message"])
        self.result, self.report = result, report


def _diverged(name: str, message: str, partial, robot, plant) -> _Diverged:
    """The divergence of variant ``name``, with what blew up first in ``partial``."""
    from ..loop.divergence import first_blowup

    first = (first_blowup(partial.series, robot.manifest, plant.voltage_limit)
             if partial is not None else None)
    report = {"variant": name, "message": message,
              "samples_kept": 0 if partial is None else len(partial.series["t"]),
              "first_out_of_range": first}
    return _Diverged(partial, report)


def _checked(result, robot, plant):
    """``result``; `_Diverged` (with the run cut before its first non-finite sample) if
    one of its series went non-finite."""
    from ..loop.divergence import first_nonfinite, truncated_result

    diverged = divergence(result)
    if diverged:  # cut before the sample it names
        partial = truncated_result(result, first_nonfinite(result.series)[0], robot, plant)
        raise _diverged(result.variant.name, diverged, partial, robot, plant)
    return result


def _run_variant(experiment, variant, in_python: bool, robot, gains, plant):
    """One variant on the Python or the compiled loop; divergence: `_Diverged`."""
    if in_python:
        run = run_experiment
    else:
        from ..loop.closed_loop import run_closed_loop as run
    try:
        result = run(experiment, variant, robot=robot, gains=gains, plant=plant)
    except DivergedRun as exc:
        raise _diverged(variant.name, f"{variant.name}: diverged: {exc}", exc.result, robot,
                        plant) from None
    except ControlObserverError as exc:
        raise _diverged(variant.name, f"{variant.name}: diverged: {exc}", None, robot,
                        plant) from None
    except ArtifactError as exc:  # e.g. the compiled loop cannot be built here
        raise _Stop(EXIT_BAD_INPUT, f"{variant.name}: {exc}\n(--engine python needs no "
                                    f"compiler); nothing written") from None
    return _checked(result, robot, plant)


def _run_variants(args, experiment, robot, gains, say):
    """(results, plant, divergence report or None): every variant, then with ``--plant
    both`` the first on MuJoCo; at a divergence the runs so far and the diverged one up
    to its last finite sample."""
    variants = (compare_variants(experiment.observer_start) if args.compare else
                (Variant("observer", observer_start=experiment.observer_start),))
    compiled = args.engine == "compiled"
    python_loop = [not (compiled and v.controller == "observer") for v in variants]
    plant = _make_plant(args, experiment, robot, python_loop)
    results = []
    try:
        for variant, in_python in zip(variants, python_loop):
            t0 = time.perf_counter()
            results.append(_run_variant(experiment, variant, in_python, robot, gains, plant))
            engine = "" if in_python else " [compiled loop]"
            say(f"{variant.name:<28s} {variant.label}{engine}: "
                f"{time.perf_counter() - t0:5.2f} s")
        if args.plant == "both":
            from ..loop.mujoco_plant import run_on_mujoco

            t0 = time.perf_counter()
            try:
                result = run_on_mujoco(experiment, variants[0], robot, gains)
            except ControlObserverError as exc:
                raise _diverged("observer_mujoco", f"observer_mujoco: diverged: {exc}",
                                None, robot, plant) from None
            results.append(_checked(result, robot, plant))
            say(f"{results[-1].variant.name:<28s} {variants[0].label} [MuJoCo plant]: "
                f"{time.perf_counter() - t0:5.2f} s")
    except _Diverged as stop:
        if stop.result is not None:
            results.append(stop.result)
        return results, plant, stop.report
    return results, plant, None


def _write(args, results, robot, plant, say, diverged: dict | None = None) -> None:
    """Every output file, made in a temporary folder and moved into ``--out`` at the end
    (after a divergence: the runs there are, the diverged one cut before it)."""
    say("writing metrics, time series and figures")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _Stop(EXIT_BAD_INPUT, f"--out: {args.out}: cannot create it ({exc.strerror})"
                    ) from None
    try:
        with tempfile.TemporaryDirectory(dir=args.out, prefix=".simulate-") as tmp:
            _write_outputs(results, Path(tmp), plant.voltage_limit,
                           args.compare or args.plant == "both", args.engine, args.plant,
                           diverged)
            if args.plant == "both" and diverged is None:
                from .plots import plant_error_figure

                plant_error_figure(results[0], results[-1], Path(tmp) / "fig_plants.png")
            if args.animate and diverged is None:
                from .animate import animate_result

                for path in animate_result(results[0], robot, Path(tmp) / "animation.gif"):
                    say(f"animation: {path.name}")
            _move_into(Path(tmp), args.out)
    except OSError as exc:  # a full disk, a folder made read-only meanwhile, …
        raise _Stop(EXIT_BAD_INPUT, f"--out {args.out}: writing failed "
                                    f"({exc.strerror or exc}); the run's files, written to "
                                    f"a temporary folder first, were removed") from None
    say(f"wrote metrics.json, timeseries.npz and Figs. 3-5 to {args.out}")


def _report_divergence(args, results, robot, plant, say, diverged: dict) -> None:
    """Write what there is and stop with exit 3, naming what blew up first."""
    first = diverged["first_out_of_range"]
    kept = diverged["samples_kept"]
    if results:
        _write(args, results, robot, plant, say, diverged)
        kept_text = (f"kept the {kept} samples before it in {args.out} (metrics.json "
                     f"'diverged', timeseries.npz, figures)" if kept else
                     f"wrote the runs before it to {args.out}")
    else:
        kept_text = "nothing to write: it failed at the first samples"
    blame = f"; first out of range: {first['text']}" if first else ""
    raise _Stop(EXIT_DIVERGED, f"{diverged['message']}{blame}; {kept_text}")


def progress_printer(width: int = 6) -> Callable[[str], None]:
    """``say(text)``: print ``[  1.23 s] text`` (seconds since this call), flushed."""
    start = time.perf_counter()

    def say(text: str) -> None:
        print(f"[{time.perf_counter() - start:{width}.2f} s] {text}", flush=True)

    return say


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    say = progress_printer()
    try:
        _check_arguments(args)
        experiment, gains, robot = _load_inputs(args, say)
        say(f"robot {robot.name} ({robot.backend}), gains {gains.source}, "
            f"{experiment.samples} samples of {experiment.sample_period * 1e3:g} ms")
        _preflight(args, experiment, robot, say)
        results, plant, diverged = _run_variants(args, experiment, robot, gains, say)
        if diverged is not None:
            _report_divergence(args, results, robot, plant, say, diverged)
        _write(args, results, robot, plant, say)
    except _Stop as stop:
        if stop.message is not None:
            sys.stderr.write(f"error: {stop.message}\n")
        return stop.code
    print()
    print(metrics_table(results, task_angle_mask(robot.manifest),
                        results[0].experiment.settle_time))
    return 0


if __name__ == "__main__":
    sys.exit(main())
