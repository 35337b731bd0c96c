"""The simulate command runs the singularity pre-flight (Remark 1) before anything else."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_simulate_refuses_a_trajectory_too_close_to_singular(tmp_path):
    out = tmp_path / "sim"
    result = subprocess.run(
        [sys.executable, "-m", "cso_codegen", "simulate", "--out", str(out),
         "--preflight-threshold", "0.5"],
        cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "pre-flight (Remark 1): refused: at t = 0.000 s, pose x_d = [0.406, 0.305, 0]" in (
        result.stdout)
    assert not out.exists()
