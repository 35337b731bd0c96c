"""`python -m cso_codegen COMMAND`: bench, simulate, check-trajectory, experiment, tune,
sweep, animate."""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "bench": ("cso_codegen.bench.suite", "time the pipeline and the generated functions"),
    "simulate": ("cso_codegen.runtime.show.simulate", "run the paper's experiment in simulation"),
    "check-trajectory": ("cso_codegen.runtime.experiment.preflight",
                         "singularity pre-flight of a desired trajectory (Remark 1)"),
    "experiment": ("cso_codegen.runtime.experiment.default_experiment",
                   "init: write a default experiment for a robot as editable TOML"),
    "tune": ("cso_codegen.studies.tune", "find gains for a robot (CMA-ES over scenarios)"),
    "sweep": ("cso_codegen.studies.sweep", "grids and Monte-Carlo samples over gains and "
                                           "plant parameters"),
    "animate": ("cso_codegen.runtime.show.animate", "animate a simulated run (GIF, MP4)"),
}


def _usage() -> str:
    rows = "\n".join(f"  {name:<18s} {text}" for name, (_, text) in COMMANDS.items())
    return f"usage: python -m cso_codegen COMMAND [options]\n\ncommands:\n{rows}\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    if argv[0] not in COMMANDS:
        sys.stderr.write(f"error: unknown command {argv[0]!r}\n" + _usage())
        return 2
    module = importlib.import_module(COMMANDS[argv[0]][0])
    return module.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
