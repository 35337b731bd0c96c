"""Project-level rules: the README's commands, CI, and the one-way data flow."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module_name(path: Path) -> str:
    """Dotted name of a module of the repository (``cso_codegen/runtime/plant.py`` →
    ``cso_codegen.runtime.plant``; a package's ``__init__.py`` is the package)."""
    parts = list(path.resolve().relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, source: str | None = None) -> set[str]:
    """Absolute names of every module ``path`` imports, relative imports resolved:
    ``from ..codegen import law`` in cso_codegen/runtime/x.py gives cso_codegen.codegen
    and cso_codegen.codegen.law (the name may be a module or an attribute)."""
    tree = ast.parse(path.read_text() if source is None else source)
    package = _module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)
    return names


def test_imports_resolve_relative_names():
    runtime = ROOT / "cso_codegen" / "runtime"
    names = _imports(runtime / "preflight.py")
    assert "cso_codegen.runtime.loader" in names  # `from .loader import load_robot`
    names = _imports(runtime / "preflight.py", "from ..codegen import law\nfrom . import plant\n")
    assert {"cso_codegen.codegen", "cso_codegen.codegen.law",
            "cso_codegen.runtime.plant"} <= names


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"^    (python3 -m venv .*)$", text, flags=re.M)


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    commands = _setup_commands()
    assert len(commands) == 2, commands
    main_job, tests = commands
    assert "python -m derive" in main_job and "simulate" in main_job
    assert "pytest" in tests
    after_activate = tests.split(". .venv/bin/activate && ", 1)[1]
    assert after_activate in (ROOT / ".ci" / "run").read_text()


def test_derive_never_imports_the_codegen_side():
    for path in (ROOT / "derive").glob("*.py"):
        if path.name == "__main__.py":  # the orchestrator on top of the pipeline
            continue
        bad = {m for m in _imports(path) if m.split(".")[0] in ("cso_codegen", "casadi")}
        assert not bad, f"{path.name} imports {bad}"


def test_runtime_never_imports_sympy_or_the_build_side():
    for path in (ROOT / "cso_codegen" / "runtime").glob("*.py"):
        bad = {m for m in _imports(path)
               if m.split(".")[0] in ("sympy", "derive") or m.startswith("cso_codegen.codegen")}
        assert not bad, f"{path.name} imports {bad}"
    code = ("import sys, numpy as np; from cso_codegen import load_robot; "
            "r = load_robot('a465_planar'); r.fk(np.zeros(3)); r.cso_law_step; "
            "assert 'sympy' not in sys.modules and 'cso_codegen.codegen' not in sys.modules; "
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr


def test_the_law_is_built_from_kinematics_only():
    """law.py must not touch the dynamic model (H, C, g, D live in model.dynamics)."""
    tree = ast.parse((ROOT / "cso_codegen" / "codegen" / "law.py").read_text())
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    used |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    forbidden = {"dynamics", "task_space", "inertia", "coriolis", "gravity", "friction", "theta"}
    assert used & forbidden == set()
    assert "kinematics" in used


def _tracked_text_files() -> list[Path]:
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.split("\0")
    files = []
    for name in filter(None, listed):
        path = ROOT / name
        if path.is_file() and b"\0" not in path.read_bytes()[:4096]:
            files.append(path)
    return files


def _cited_documents(text: str) -> set[str]:
    """The Markdown file names in ``text`` (scanning back from each ``.md``: linear)."""
    allowed = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./-")
    cited = set()
    for match in re.finditer(r"\.md\b", text):
        start = match.start()
        while start > 0 and text[start - 1] in allowed:
            start -= 1
        if start < match.start():
            cited.add(text[start:match.end()])
    return cited


def test_no_file_cites_a_document_the_repository_does_not_contain():
    """Every Markdown document a tracked file names exists: at the root, next to the
    file, or (the per-robot MODEL.md and README.md) in each robot's generated folder."""
    robots = [p for p in (ROOT / "generated").iterdir() if p.is_dir()]
    missing = []
    for path in _tracked_text_files():
        if path.name == "NOTICE":  # attribution of third-party files, naming their docs
            continue
        text = path.read_text(errors="replace")
        for cited in _cited_documents(text):
            places = [ROOT / cited, path.parent / cited, ROOT / "generated" / cited]
            places += [robot / cited for robot in robots]
            if not any(p.is_file() for p in places):
                missing.append(f"{path.relative_to(ROOT)}: {cited}")
    assert not missing, "cited but not in the repository:\n" + "\n".join(sorted(missing))


def _command_modules() -> list[str]:
    from cso_codegen.__main__ import COMMANDS

    return ["derive.__main__", "cso_codegen.plant_convergence",
            *(module for module, _ in COMMANDS.values())]


@pytest.mark.parametrize("module", _command_modules())
def test_the_readme_documents_every_option_of_every_command(module, capsys):
    """Each ``--option`` of a command's --help appears in the README's Commands section
    (every command of ``python -m cso_codegen``, ``python -m derive`` and the plant study)."""
    import importlib

    with pytest.raises(SystemExit):
        importlib.import_module(module).main(["--help"])
    options = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", capsys.readouterr().out))
    options -= {"--help"}
    assert options
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Commands"):text.index("\n## ", text.index("## Commands") + 1)]
    undocumented = {o for o in options if not re.search(rf"(?<![\w-]){o}(?![\w-])", section)}
    assert not undocumented, f"{module}: README's Commands section lacks {undocumented}"


def test_the_gain_names_of_the_runtime_are_the_layout_of_every_manifest():
    """The layout has one definition (codegen/law.py, written into each manifest); the
    runtime's gain names, which validate gain files, must be exactly its blocks."""
    import json

    from cso_codegen.codegen.law import GAIN_BLOCKS, GAIN_SCALARS, gain_layout
    from cso_codegen.runtime.gains import MATRIX_GAINS, SCALAR_GAINS

    assert (MATRIX_GAINS, SCALAR_GAINS) == (GAIN_BLOCKS, GAIN_SCALARS)
    for manifest in sorted((ROOT / "generated").glob("*/manifest.json")):
        doc = json.loads(manifest.read_text())
        assert doc["controller"]["gain_layout"] == gain_layout(int(doc["dof"])), manifest


def test_the_description_reference_names_every_field_and_task_kind():
    """docs/DESCRIPTIONS.md has a row for every key the description readers accept and
    every named task kind: a field added to a reader without its documentation fails."""
    from derive import description as d
    from derive.task import TASK_KINDS

    text = (ROOT / "docs/DESCRIPTIONS.md").read_text()
    tables = (d._ROBOT_KEYS, d._DH_ROBOT_KEYS, d._URDF_ROBOT_KEYS, d._TOOL_KEYS,
              d._JOINT_KEYS, d._DH_JOINT_KEYS, d._URDF_JOINT_KEYS)
    keys = {k for table in tables for k in table} | set(TASK_KINDS) | set(d.CHAIN_KINDS)
    missing = sorted(k for k in keys if f"`{k}`" not in text and f'"{k}"' not in text)
    assert not missing, f"docs/DESCRIPTIONS.md does not document {missing}"
