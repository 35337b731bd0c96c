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
    """Dotted name of a module of the repository (``cso_codegen/runtime/loop/plant.py`` →
    ``cso_codegen.runtime.loop.plant``; a package's ``__init__.py`` is the package)."""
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
    preflight = ROOT / "cso_codegen" / "runtime" / "experiment" / "preflight.py"
    names = _imports(preflight)
    assert "cso_codegen.runtime.load.loader" in names  # `from ..load.loader import load_robot`
    names = _imports(preflight, "from ...codegen import law\nfrom . import task\n")
    assert {"cso_codegen.codegen", "cso_codegen.codegen.law",
            "cso_codegen.runtime.experiment.task"} <= names


# The runtime's sub-packages, bottom first: each may import only those before it.
RUNTIME_LAYERS = ("load", "experiment", "loop", "show")


def _runtime_layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[:2] == ["cso_codegen", "runtime"] and len(parts) > 2:
        return RUNTIME_LAYERS.index(parts[2]) if parts[2] in RUNTIME_LAYERS else None
    return None


def test_runtime_folders_import_one_way():
    """load ← experiment ← loop ← show: no sub-package imports one above it, none is
    missing from the list, and the runtime's top holds only the package file."""
    runtime = ROOT / "cso_codegen" / "runtime"
    assert {p.name for p in runtime.iterdir() if p.is_dir() and p.name != "__pycache__"} \
        == set(RUNTIME_LAYERS)
    assert [p.name for p in runtime.glob("*.py")] == ["__init__.py"]
    against = []
    for path in runtime.rglob("*.py"):
        own = _runtime_layer(_module_name(path))
        if own is None:
            continue
        for name in _imports(path):
            other = _runtime_layer(name)
            if other is not None and other > own:
                against.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not against, "imports against the layers:\n" + "\n".join(sorted(against))


def test_the_layer_check_sees_an_upward_import():
    path = ROOT / "cso_codegen" / "runtime" / "load" / "loader.py"
    names = _imports(path, "from ..show.plots import plt\n")
    assert max(_runtime_layer(n) or 0 for n in names) == RUNTIME_LAYERS.index("show")


def test_bench_and_targets_have_their_homes():
    """No bench or target module loose at the top of the package (issue: house)."""
    top = sorted(p.name for p in (ROOT / "cso_codegen").glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "thresholds.py"], top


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
    for path in (ROOT / "cso_codegen" / "runtime").rglob("*.py"):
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
            places = [ROOT / cited, path.parent / cited, ROOT / "docs" / cited,
                      ROOT / "generated" / cited]
            places += [robot / cited for robot in robots]
            if not any(p.is_file() for p in places):
                missing.append(f"{path.relative_to(ROOT)}: {cited}")
    assert not missing, "cited but not in the repository:\n" + "\n".join(sorted(missing))


def _command_modules() -> list[str]:
    from cso_codegen.__main__ import COMMANDS

    return ["derive.__main__", "cso_codegen.bench.plant_convergence",
            *(module for module, _ in COMMANDS.values())]


def _help_options(module: str, capsys) -> set[str]:
    import importlib

    with pytest.raises(SystemExit):
        importlib.import_module(module).main(["--help"])
    options = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", capsys.readouterr().out))
    return options - {"--help"}


@pytest.mark.parametrize("module", _command_modules())
def test_the_command_reference_documents_every_option_of_every_command(module, capsys):
    """Each ``--option`` of a command's --help appears in docs/COMMANDS.md (every command
    of ``python -m cso_codegen``, ``python -m derive`` and the plant study)."""
    options = _help_options(module, capsys)
    assert options
    text = (ROOT / "docs" / "COMMANDS.md").read_text()
    undocumented = {o for o in options if not re.search(rf"(?<![\w-]){o}(?![\w-])", text)}
    assert not undocumented, f"{module}: docs/COMMANDS.md lacks {undocumented}"


def _readme_command_lines() -> list[tuple[str, str]]:
    """(module, line) of every command line of the README's code blocks."""
    from cso_codegen.__main__ import COMMANDS

    found = []
    for line in (ROOT / "README.md").read_text().splitlines():
        for part in line.split("&&"):
            match = re.match(r"\s*python -m (derive|cso_codegen) ?([a-z-]*)(.*)$", part)
            if not match or match[1] == "derive" and match[2]:
                continue
            if match[1] == "derive":
                found.append(("derive.__main__", part))
            elif match[2] in COMMANDS:
                found.append((COMMANDS[match[2]][0], part))
            else:
                raise AssertionError(f"README names no such command: {part.strip()}")
    return found


def test_the_readme_shows_each_main_command():
    modules = {module for module, _ in _readme_command_lines()}
    assert {"derive.__main__", "cso_codegen.runtime.show.simulate",
            "cso_codegen.studies.tune"} <= modules


@pytest.mark.parametrize("module, line", _readme_command_lines())
def test_every_readme_command_uses_options_its_help_lists(module, line, capsys):
    used = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", line.split("#")[0]))
    unknown = used - _help_options(module, capsys)
    assert not unknown, f"README: {line.strip()!r} uses {unknown}, not in --help"


def test_the_gain_names_of_the_runtime_are_the_layout_of_every_manifest():
    """The layout has one definition (codegen/law.py, written into each manifest); the
    runtime's gain names, which validate gain files, must be exactly its blocks."""
    import json

    from cso_codegen.codegen.law import GAIN_BLOCKS, GAIN_SCALARS, gain_layout
    from cso_codegen.runtime.experiment.gains import MATRIX_GAINS, SCALAR_GAINS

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


def _module_graph(source_of=None) -> dict[str, set[str]]:
    """Module → the package's modules it imports at module level (lazy imports inside
    functions excluded: they run after both modules are loaded)."""
    graph = {}
    for path in (ROOT / "cso_codegen").rglob("*.py"):
        text = path.read_text() if source_of is None else source_of(path)
        top = set()
        for node in ast.parse(text).body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                top |= _imports(path, ast.unparse(node))
        graph[_module_name(path)] = top
    return {m: {n for n in deps if n in graph and n != m} for m, deps in graph.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if not state.get(nxt):
                found = visit(nxt, stack)
                if found:
                    return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(graph):
        if not state.get(node):
            found = visit(node, [])
            if found:
                return found
    return None


def test_no_import_circles_in_the_package():
    cycle = _cycle(_module_graph())
    assert cycle is None, " -> ".join(cycle)
    loop = ROOT / "cso_codegen" / "runtime" / "loop" / "run.py"
    graph = _module_graph(lambda p: p.read_text() + (
        "\nfrom .run import run_experiment\n" if p.name == "plant.py" and
        p.parent == loop.parent else ""))
    assert _cycle(graph) is not None  # the check sees a circle when there is one
