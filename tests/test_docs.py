"""The documentation site builds with warnings as errors, and documents the public API.

`mkdocs build --strict` fails on a broken link, a page missing from the navigation or
an API page naming an object that does not exist. A public name without a docstring
would render as an empty entry, which MkDocs does not count as a warning: the second
test refuses it.
"""

from __future__ import annotations

import importlib
import inspect
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_site_builds_strict(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet",
                          "-d", str(tmp_path / "site")], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    api = (tmp_path / "site" / "api" / "loop" / "index.html").read_text()
    assert "ControlObserver" in api and "run_closed_loop" in api


def _api_modules() -> list[str]:
    names = []
    for page in sorted((ROOT / "docs" / "api").glob("*.md")):
        names += re.findall(r"^::: ([\w.]+)$", page.read_text(), flags=re.M)
    return names


def _undocumented(module) -> list[str]:
    missing = []
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and inspect.isfunction(member) \
                        and not (member.__doc__ or "").strip():
                    missing.append(f"{name}.{attr}")
    return missing


def test_every_public_name_of_the_api_pages_has_a_docstring():
    modules = _api_modules()
    assert "cso_codegen.runtime.loop.control_observer" in modules
    missing = [f"{m}.{name}" for m in modules for name in
               _undocumented(importlib.import_module(m))]
    assert not missing, "public names without a docstring:\n" + "\n".join(missing)


def test_the_docstring_check_sees_a_missing_docstring():
    import types

    module = types.ModuleType("fake_module")

    def public(x):
        return x

    public.__module__ = "fake_module"
    module.public = public
    assert _undocumented(module) == ["public"]


def test_the_api_index_names_every_public_name():
    import cso_codegen

    text = (ROOT / "docs" / "api" / "index.md").read_text()
    missing = [name for name in cso_codegen.__all__ if f"`{name}" not in text]
    assert not missing, f"docs/api/index.md does not list {missing}"
    for name in cso_codegen.__all__:
        assert getattr(cso_codegen, name).__doc__, name
