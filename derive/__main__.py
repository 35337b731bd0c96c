"""`python -m derive`: descriptions → SymPy model → CasADi functions → generated/<robot>/.

The orchestrator at the top of the pipeline (docs/DESIGN.md): it is the one module of
`derive` that hands models on to `cso_codegen` for emission.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import threading
import time
import weakref
from pathlib import Path

import numpy as np

from .description import DescriptionError, load_description, shipped_descriptions
from .export import export_files
from .model import derive_model

EXIT_DIFFERS = 1
EXIT_BAD_INPUT = 2


class _Clock:
    """Prints each stage's name and elapsed time (indented under its robot), and, while a
    stage runs longer than ``HEARTBEAT`` seconds, a line on stderr every ``HEARTBEAT``
    seconds saying which stage it is and for how long (a long derive is never silent)."""

    HEARTBEAT = 5.0

    def __init__(self, quiet: bool, heartbeat: float | None = None):
        self.quiet = quiet
        self.start = time.perf_counter()
        self.heartbeat = self.HEARTBEAT if heartbeat is None else heartbeat
        self._current: tuple[str, float] | None = None
        self._lock = threading.Lock()
        if not quiet:  # the thread ends once the clock is gone
            threading.Thread(target=_Clock._watch, args=(weakref.ref(self),), daemon=True,
                             name="derive-heartbeat").start()

    def say(self, text: str) -> None:
        if not self.quiet:
            print(text, flush=True)

    def begin(self, name: str) -> None:
        with self._lock:
            self._current = (name, time.perf_counter())

    def stage(self, name: str, seconds: float) -> None:
        with self._lock:
            self._current = None
        self.say(f"  {name:<52s} {seconds * 1e3:8.1f} ms")

    def timed(self, name: str, fn, *args):
        self.begin(name)
        t0 = time.perf_counter()
        out = fn(*args)
        self.stage(name, time.perf_counter() - t0)
        return out

    @staticmethod
    def _watch(ref) -> None:
        told, pause = None, 0.0
        while True:
            time.sleep(pause)
            clock = ref()
            if clock is None:
                return
            pause, beat = min(1.0, clock.heartbeat / 2), clock.heartbeat
            with clock._lock:
                current = clock._current
            del clock
            if current is None:
                continue
            name, began = current
            elapsed = time.perf_counter() - began
            last = told[1] if told is not None and told[0] == current else 0.0
            if elapsed - last >= beat:
                shown = f"{elapsed:.1f}" if elapsed < 10 else f"{elapsed:.0f}"
                sys.stderr.write(f"  ... {name}: {shown} s so far\n")
                sys.stderr.flush()
                told = (current, elapsed)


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
                        help="a robot description to generate from: TOML, or a bare URDF or "
                             "MJCF file (repeatable)")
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


SINGULAR_SAMPLES = 32
SINGULAR_RATIO = 1e-9  # σ_min/σ_max of J(q) below this counts as singular


def check_not_singular_everywhere(desc, jacobian) -> None:
    """Refuse a robot whose task Jacobian J(q) (eq. (3)) is singular at every one of
    SINGULAR_SAMPLES configurations drawn inside the joint limits (e.g. three joints
    about one axis): Assumption 1 needs an invertible J along the trajectory."""
    lower = np.array([j.lower if math.isfinite(j.lower) else -math.pi for j in desc.joints])
    upper = np.array([j.upper if math.isfinite(j.upper) else math.pi for j in desc.joints])
    rng = np.random.default_rng(20061)
    best = 0.0
    for q in rng.uniform(lower, upper, size=(SINGULAR_SAMPLES, desc.dof)):
        J = np.array(jacobian(q), dtype=float)
        if np.all(np.isfinite(J)):
            sigma = np.linalg.svd(J, compute_uv=False)
            best = max(best, float(sigma[-1] / sigma[0]) if sigma[0] > 0 else 0.0)
    if best < SINGULAR_RATIO:
        raise DescriptionError(desc.path, "joints",
                               f"the task Jacobian J(q) is singular at all {SINGULAR_SAMPLES} "
                               f"configurations sampled inside the joint limits (largest "
                               f"sigma_min/sigma_max {best:.3g} < {SINGULAR_RATIO:g}): the "
                               f"joints cannot move the tool along every task coordinate "
                               f"(e.g. joints about one axis), and the law needs J^-1")


def generate(paths: list[Path], clock: _Clock) -> dict[str, dict[str, bytes]]:
    """Load, derive and render every description; raises DescriptionError on bad input."""
    from cso_codegen.codegen.emit import render_robot
    from cso_codegen.codegen.functions import build_functions
    from cso_codegen.codegen.law import build_law

    descriptions = [clock.timed(f"load + validate {p.name}", load_description, p)
                    for p in paths]
    artifacts: dict[str, dict[str, bytes]] = {}
    seen: dict[str, str] = {}
    for desc in descriptions:  # before any derivation
        if desc.name in seen:
            raise DescriptionError(desc.path, "robot.name",
                                   f"robot {desc.name!r} is given twice in this run (also by "
                                   f"{seen[desc.name]}): two descriptions never write into "
                                   "one folder")
        seen[desc.name] = desc.path
    for desc in descriptions:
        clock.say(f"{desc.name}:")
        for notice in desc.notices:
            clock.say(f"  {notice}")
        model = derive_model(desc, clock.stage, clock.begin)
        functions = clock.timed("CasADi functions (SymPy -> SX, CSE)",
                                build_functions, model, desc.name)
        clock.timed("J(q) not singular everywhere (32 samples)",
                    check_not_singular_everywhere, desc, functions["jacobian"])
        functions.update(clock.timed("control-observer law (5)-(18): init, step, step kernel",
                                     build_law, model, desc.name))
        artifacts[desc.name] = clock.timed("emit C, header, CMake, manifest, MODEL.md",
                                           render_robot, model, functions)
        exports = clock.timed("export URDF (+ TOML wrapper), MJCF", export_files, desc)
        artifacts[desc.name] = _with_exports(artifacts[desc.name], exports)
    return artifacts


def _with_exports(files: dict[str, bytes], exports: dict[str, bytes]) -> dict[str, bytes]:
    """``files`` plus the export files, which the manifest's ``files`` table then lists
    too (a folder holding files its manifest does not list is not replaced)."""
    data = json.loads(files["manifest.json"])
    data["files"].update({k: hashlib.sha256(v).hexdigest() for k, v in exports.items()})
    data["files"] = dict(sorted(data["files"].items()))
    return {**files, **exports,
            "manifest.json": (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()}


def _same_descriptions(out: Path, artifacts: dict[str, dict[str, bytes]]) -> None:
    """Refuse to replace ``out/<robot>/`` generated from a description file of another
    name: two descriptions never write into one folder."""
    for robot, files in artifacts.items():
        manifest = out / robot / "manifest.json"
        new = json.loads(files["manifest.json"])["description"]["file"]
        try:
            old = json.loads(manifest.read_text())["description"]["file"]
        except (OSError, ValueError, KeyError, TypeError):
            continue  # no manifest of ours: not a folder written from a description
        if old != new:
            raise DescriptionError(str(out / robot), "<folder>", f"was generated from "
                                   f"{old!r}; {new!r} is another description named "
                                   f"{robot!r}: refusing to write over it (give one of them "
                                   "another robot.name, or remove the folder)")


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    clock = _Clock(args.quiet)
    paths = _descriptions(args, parser)
    if args.out.exists() and not args.out.is_dir():
        print(f"error: --out: {args.out}: is a file, not a folder", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        artifacts = generate(paths, clock)
    except DescriptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from cso_codegen.codegen.tree import OutputError, diff_tree, write_tree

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
        try:
            _same_descriptions(args.out, artifacts)
        except DescriptionError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            said = clock.timed(f"write {args.out}/ (all or nothing)", write_tree, args.out,
                               artifacts)
        except OutputError as exc:
            print(f"error: --out: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        for line in said:
            clock.say(line)
        for robot, files in artifacts.items():
            clock.say(f"wrote {args.out / robot}/ ({len(files)} files)")
    clock.say(f"total {time.perf_counter() - clock.start:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
