"""What the float routine tests (test_atan2.py, test_expf.py) share: a template snippet
rendered as the generator renders it, built with the host C compiler, and the symbols its
Cortex-M4F object leaves undefined (the libm calls that remain; no double helpers)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import jinja2
import pytest

TEMPLATES = Path(__file__).resolve().parents[1] / "templates"
CC = shutil.which("cc") or shutil.which("gcc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wdouble-promotion",
         "-Wfloat-conversion"]


def render(source: str, **context) -> str:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             trim_blocks=True, lstrip_blocks=True)
    return env.from_string(source).render(**context)


def build(directory: Path, text: str) -> Path:
    """``text`` built as an executable ``directory/harness`` (-O2, warnings as errors)."""
    if CC is None:
        pytest.skip("no C compiler: neither cc nor gcc is on PATH")
    (directory / "harness.c").write_text(text)
    done = subprocess.run([CC, *FLAGS, "-O2", str(directory / "harness.c"), "-o",
                           str(directory / "harness"), "-lm"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return directory / "harness"


def cortex_m4_undefined(directory: Path, text: str) -> set[str]:
    """The undefined symbols of ``text`` compiled for the Cortex-M4F at -Os."""
    gcc, nm = shutil.which("arm-none-eabi-gcc"), shutil.which("arm-none-eabi-nm")
    if gcc is None or nm is None:
        pytest.skip("arm-none-eabi-gcc / arm-none-eabi-nm not installed")
    (directory / "probe.c").write_text(text)
    done = subprocess.run([gcc, *FLAGS, "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                           "-mfloat-abi=hard", "-Os", "-c", str(directory / "probe.c"), "-o",
                           str(directory / "probe.o")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    out = subprocess.run([nm, "-u", str(directory / "probe.o")], capture_output=True,
                         text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}
