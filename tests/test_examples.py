"""The examples of examples/ run as a user runs them, and say what they claim.

Each Python script runs in a fresh interpreter from the repository's root; the firmware
main is compiled as C99 with warnings as errors against the generated sources, then run.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(args: list[str], timeout: float = 600) -> str:
    out = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout


def test_every_example_is_run_here():
    here = Path(__file__).read_text()
    for path in EXAMPLES.iterdir():
        if path.suffix in (".py", ".c"):
            assert f'"{path.name}"' in here, f"examples/{path.name} is not run by the tests"


def test_paper_experiment(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "paper_experiment.py"),
                "--figures", str(tmp_path)])
    assert "paper's claim (inside 1 mm / 0.5 deg after settling): holds" in out
    assert "max |error| after 2 s: 0.40 mm, 0.79 mm, 0.19 deg" in out
    assert {p.name for p in tmp_path.iterdir()} == {"fig3_tracking.png", "fig4_errors.png",
                                                    "fig5_inputs.png"}


def test_own_urdf(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "own_urdf.py"), "--out", str(tmp_path)])
    assert "derived ur5: 6 joints" in out
    assert "first-time bar (5 mm / 2 deg, no saturation): met" in out
    assert (tmp_path / "ur5_experiment.toml").is_file()
    assert (tmp_path / "generated" / "ur5" / "ur5_cso.h").is_file()


def test_tuning(tmp_path):
    out = _run([sys.executable, str(EXAMPLES / "tuning.py"), "--out", str(tmp_path)])
    assert "gain sets tried" in out and "tuned: max error after settling" in out
    assert (tmp_path / "gains.toml").is_file() and (tmp_path / "pareto").is_dir()


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler")
def test_firmware_main(tmp_path):
    cc = shutil.which("cc") or shutil.which("gcc")
    folder = ROOT / "generated" / "a465_planar"
    binary = tmp_path / "firmware_main"
    _run([cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-I", str(folder),
          str(EXAMPLES / "firmware_main.c"), str(folder / "a465_planar_cso.c"),
          str(folder / "a465_planar_controller.c"), "-lm", "-o", str(binary)])
    out = _run([str(binary)])
    assert out.startswith("after 1000 steps (t = 0.999 s): tau = [")
    assert "NaN reading: joint measurement q is not finite; state still at 1000 steps" in out
