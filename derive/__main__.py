"""`python -m derive`: descriptions → SymPy model → CasADi functions → generated/<robot>/.

The orchestrator at the top of the pipeline (DESIGN.md): it is the one module of
`derive` that hands models on to `cso_codegen` for emission.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .description import DescriptionError, load_description, shipped_descriptions
from .export import export_files
from .model import derive_model

EXIT_DIFFERS = 1
EXIT_BAD_INPUT = 2


class _Clock:
    """Prints each stage's name and elapsed time (indented under its robot)."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.start = time.perf_counter()

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, flush=True)

    def stage(self, name: str, seconds: float) -> None:
        self.say(f"  {name:<52s} {seconds * 1e3:8.1f} ms")

    def timed(self, name: str, fn, *args):
        t0 = time.perf_counter()
        out = fn(*args)
        self.stage(name, time.perf_counter() - t0)
        return out


def _parser() -> argparse.ArgumentParser:
    shipped = ", ".join(shipped_descriptions())
    parser = argparse.ArgumentParser(
        prog="python -m derive",
        description="Derive robot models with SymPy and emit CasADi C, a header, CMake, "
                    "manifest.json, MODEL.md and serialized functions into "
                    "<out>/<robot>/. Without --robot or --spec every shipped robot is "
                    f"regenerated ({shipped}).",
    )
    parser.add_argument("--robot", action="append", default=[], metavar="NAME",
                        help="a shipped robot to regenerate (repeatable)")
    parser.add_argument("--spec", action="append", default=[], metavar="FILE", type=Path,
                        help="a robot description TOML file to generate from (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("generated"), metavar="DIR",
                        help="output root (default: ./generated)")
    parser.add_argument("--check", action="store_true",
                        help="regenerate into a temporary folder and exit 1 listing the "
                             "files that differ from --out; writes nothing")
    parser.add_argument("--quiet", action="store_true", help="print only errors and diffs")
    return parser


def _descriptions(args, parser) -> list[Path]:
    shipped = shipped_descriptions()
    paths = []
    for name in args.robot:
        if name not in shipped:
            parser.exit(EXIT_BAD_INPUT, f"error: --robot: unknown robot {name!r} "
                                        f"(shipped: {', '.join(shipped)})\n")
        paths.append(shipped[name])
    paths.extend(args.spec)
    return paths or list(shipped.values())


def generate(paths: list[Path], clock: _Clock) -> dict[str, dict[str, bytes]]:
    """Load, derive and render every description; raises DescriptionError on bad input."""
    from cso_codegen.codegen.emit import render_robot
    from cso_codegen.codegen.functions import build_functions
    from cso_codegen.codegen.law import build_law

    descriptions = [clock.timed(f"load + validate {p.name}", load_description, p)
                    for p in paths]
    artifacts: dict[str, dict[str, bytes]] = {}
    for desc in descriptions:
        if desc.name in artifacts:
            raise DescriptionError(desc.path, "robot.name",
                                   f"robot {desc.name!r} is given twice in this run")
        clock.say(f"{desc.name}:")
        model = derive_model(desc, clock.stage)
        functions = clock.timed("CasADi functions (SymPy -> SX, CSE)",
                                build_functions, model, desc.name)
        functions.update(clock.timed("control-observer law (5)-(18): init, step, step kernel",
                                     build_law, model, desc.name))
        artifacts[desc.name] = clock.timed("emit C, header, CMake, manifest, MODEL.md",
                                           render_robot, model, functions)
        artifacts[desc.name].update(clock.timed("export URDF (+ TOML wrapper), MJCF",
                                                export_files, desc))
    return artifacts


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    clock = _Clock(args.quiet)
    paths = _descriptions(args, parser)
    try:
        artifacts = generate(paths, clock)
    except DescriptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from cso_codegen.codegen.emit import diff_tree, write_tree

    if args.check:
        problems = diff_tree(args.out, artifacts)
        if problems:
            print(f"{len(problems)} generated file(s) differ from {args.out}:")
            for line in problems:
                print(f"  {line}")
            print("regenerate with: python -m derive")
            return EXIT_DIFFERS
        clock.say(f"check: {args.out} is up to date "
                  f"({sum(len(f) for f in artifacts.values())} files)")
    else:
        clock.timed(f"write {args.out}/ (atomic)", write_tree, args.out, artifacts)
        for robot, files in artifacts.items():
            clock.say(f"wrote {args.out / robot}/ ({len(files)} files)")
    clock.say(f"total {time.perf_counter() - clock.start:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
