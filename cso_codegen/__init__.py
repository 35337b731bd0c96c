"""CasADi side of the toolkit: the generated functions, compiled and run.

- ``cso_codegen.codegen``: SymPy → CasADi bridge, the function set, C emission and the
  firmware targets (build time);
- ``cso_codegen.runtime``: loads ``generated/`` and closes the loop (run time; never
  imports SymPy or the build side), in four sub-packages: ``load``, ``experiment``,
  ``loop``, ``show``;
- ``cso_codegen.studies``: the tuner and the sweeps over many runs;
- ``cso_codegen.bench``: the benchmarks.

The public API is the names below, imported on first use (``import cso_codegen`` loads
nothing heavy)::

    from cso_codegen import load_robot, paper_experiment, run_closed_loop
    result = run_closed_loop(paper_experiment())
"""

from __future__ import annotations

import importlib

# public name -> module that defines it
_PUBLIC = {
    "Robot": "runtime.load.loader",
    "load_robot": "runtime.load.loader",
    "Experiment": "runtime.experiment.definition",
    "Variant": "runtime.experiment.definition",
    "load_experiment": "runtime.experiment.definition",
    "paper_experiment": "runtime.experiment.definition",
    "compare_variants": "runtime.experiment.definition",
    "Gains": "runtime.experiment.gains",
    "load_gains": "runtime.experiment.gains",
    "paper_gains": "runtime.experiment.gains",
    "QuinticTrajectory": "runtime.experiment.trajectory",
    "Scenario": "runtime.experiment.scenarios",
    "check_trajectory": "runtime.experiment.preflight",
    "build_default_experiment": "runtime.experiment.default_experiment",
    "first_guess": "runtime.experiment.first_guess",
    "ControlObserver": "runtime.loop.control_observer",
    "BackwardDifferenceController": "runtime.loop.control_observer",
    "Plant": "runtime.loop.plant",
    "ExperimentResult": "runtime.loop.run",
    "run_experiment": "runtime.loop.run",
    "run_closed_loop": "runtime.loop.closed_loop",
    "prepare_closed_loop": "runtime.loop.closed_loop",
    "batch_loop": "runtime.loop.batch",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'cso_codegen' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
