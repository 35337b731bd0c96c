"""Shared fixtures: derived models, their CasADi functions, the loaded runtime robots."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("CSO_GENERATED_DIR", str(ROOT / "generated"))
# One compile cache for every test and session, never the user's ~/.cache: entries are
# content-addressed (sources, compiler and flags in the key), so tests share them safely.
TEST_CACHE = Path(tempfile.gettempdir()) / f"cso_codegen-test-cache-{os.getuid()}"
os.environ.setdefault("CSO_CACHE_DIR", str(TEST_CACHE))

from toolchain import BACKEND, NO_COMPILER  # noqa: E402  (after the environment is set)

# Files whose tests share an expensive per-process or per-module fixture run in one
# pytest-xdist worker (`--dist loadgroup` in pyproject.toml), so it is built once: the
# firmware files share test_firmware.generated_root() (every shipped robot derived
# afresh) and the cross builds; the published-arm files derive six- and seven-axis arms
# in module fixtures. Every other test goes to whichever worker is free.
XDIST_GROUPS = {
    "test_firmware.py": "firmware",
    "test_firmware_fuzz.py": "firmware",
    "test_firmware_m32.py": "firmware",
    "test_target.py": "firmware",
    "test_cores.py": "firmware",
    "test_published_first_guess.py": "published_first_guess",
    "test_published_urdf.py": "published_urdf",
    "test_task_coordinates.py": "task_coordinates",
}


def pytest_configure(config):
    config.addinivalue_line("markers", "compiler: needs a C compiler; skipped without one")
    config.addinivalue_line("markers", "xdist_group(name): run in the worker of that group")


@pytest.hookimpl(tryfirst=True)  # before pytest-xdist reads the groups
def pytest_collection_modifyitems(config, items):
    """Without a C compiler the tests marked ``compiler`` are skipped, with the reason;
    the others run on the serialized backend (the fixtures below take `BACKEND`). The
    files of XDIST_GROUPS get their group."""
    for item in items:
        group = XDIST_GROUPS.get(item.path.name)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
    if NO_COMPILER:
        skip = pytest.mark.skip(reason=NO_COMPILER)
        for item in items:
            if "compiler" in item.keywords:
                item.add_marker(skip)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def descriptions():
    from derive import load_description, shipped_descriptions

    return {name: load_description(path) for name, path in shipped_descriptions().items()}


@pytest.fixture(scope="session")
def models(descriptions):
    from derive import derive_model

    return {name: derive_model(desc) for name, desc in descriptions.items()}


@pytest.fixture(scope="session")
def casadi_functions(models):
    from cso_codegen.codegen.functions import build_functions
    from cso_codegen.codegen.law import build_law

    out = {}
    for name, model in models.items():
        fns = build_functions(model, name)
        fns.update(build_law(model, name))
        out[name] = fns
    return out


@pytest.fixture(scope="session")
def a465(models):
    return models["a465_planar"]


@pytest.fixture(scope="session")
def a465_fns(casadi_functions):
    return casadi_functions["a465_planar"]


@pytest.fixture(scope="session")
def robot():
    from cso_codegen import load_robot

    return load_robot("a465_planar", backend=BACKEND)


@pytest.fixture
def rng():
    return np.random.default_rng(20061)


def random_configurations(rng, count: int, dof: int = 3) -> np.ndarray:
    """Joint positions away from the elbow singularity (|sin q2| >= sin 0.3)."""
    q = rng.uniform(-np.pi, np.pi, size=(count, dof))
    q[:, 1] = rng.choice([-1.0, 1.0], size=count) * rng.uniform(0.3, np.pi - 0.3, size=count)
    return q


def planar_experiment_text(duration: float = 0.05, goal: str = "[0.45, 0.35, 45.0]",
                           t_final: float = 15.0) -> str:
    """A short a465_planar experiment file (the paper's gains, x(0) and x_d(0))."""
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS

    return f"""[experiment]
robot = "a465_planar"
gains = "{PAPER_GAINS.as_posix()}"
duration = {duration!r}
sample_period = 0.001
angle_unit = "deg"

[initial]
pose = [0.4076, 0.301, -0.5]
joint_guess = [90.0, -90.0, 0.0]

[trajectory]
start = [0.406, 0.305, 0.0]
goal = {goal}
t_final = {t_final!r}
"""
