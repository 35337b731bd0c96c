"""`python -m derive`: reproducibility, --check, atomic writes, clear errors on bad input."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "derive" / "robots" / "a465_planar.toml"


def derive(*args, seed="0", cwd=ROOT):
    env = dict(os.environ, PYTHONHASHSEED=seed)
    return subprocess.run([sys.executable, "-m", "derive", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_check_passes_on_the_committed_tree():
    result = derive("--check")
    assert result.returncode == 0, result.stdout + result.stderr


def test_output_is_byte_for_byte_reproducible_across_hash_seeds(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert derive("--out", str(a), seed="1").returncode == 0
    assert derive("--out", str(b), seed="987654").returncode == 0
    ta, tb = tree(a), tree(b)
    assert ta and ta.keys() == tb.keys()
    assert [k for k in ta if ta[k] != tb[k]] == []
    assert ta == tree(ROOT / "generated")


def test_check_lists_the_files_that_differ(tmp_path):
    out = tmp_path / "gen"
    assert derive("--robot", "a465_planar", "--out", str(out)).returncode == 0
    (out / "a465_planar" / "MODEL.md").write_text("edited\n")
    (out / "a465_planar" / "a465_planar_model.c").unlink()
    result = derive("--robot", "a465_planar", "--out", str(out), "--check")
    assert result.returncode == 1
    assert "a465_planar/MODEL.md (differs)" in result.stdout
    assert "a465_planar/a465_planar_model.c (missing)" in result.stdout


def test_stages_are_reported_with_elapsed_time(tmp_path):
    result = derive("--robot", "a465_planar", "--out", str(tmp_path))
    assert result.returncode == 0
    for stage in ("kinematics", "dynamics", "task-space", "CasADi", "emit", "write"):
        assert re.search(rf"{stage}.*\d+\.\d ms", result.stdout), stage


def test_help():
    result = derive("--help")
    assert result.returncode == 0
    for flag in ("--robot", "--spec", "--out", "--check"):
        assert flag in result.stdout


def test_controller_is_model_free(tmp_path):
    """Other masses, inertias and friction: the model C changes, the controller C (and the
    firmware built on it, double and float) does not."""
    text = SHIPPED.read_text()
    for old, new in (("mass = 4.909", "mass = 7.5"), ("inertia_zz = 0.0368", "inertia_zz = 0.09"),
                     ("viscous_friction = 2.0", "viscous_friction = 4.5"),
                     ("rotor_inertia = 0.003", "rotor_inertia = 0.01"),
                     ("com = [0.1530, 0.0]", "com = [0.2, 0.01]")):
        assert old in text
        text = text.replace(old, new)
    spec = tmp_path / "a465_planar.toml"
    spec.write_text(text)
    out = tmp_path / "gen"
    result = derive("--spec", str(spec), "--out", str(out))
    assert result.returncode == 0, result.stderr
    new, shipped = out / "a465_planar", ROOT / "generated" / "a465_planar"
    for name in ("a465_planar_controller.c", "a465_planar_controller.h",
                 "a465_planar_controller_f32.c", "a465_planar_cso.c", "a465_planar_cso.h"):
        assert (new / name).read_bytes() == (shipped / name).read_bytes(), name
    model = "a465_planar_model.c"
    assert (new / model).read_bytes() != (shipped / model).read_bytes()


MALFORMED = [
    ("unknown key", ("mass = 4.909", "mass = 4.909\nmas = 1.0"), "joints[0].mas", "unknown key"),
    ("missing key", ("mass = 3.017\n", ""), "joints[1].mass", "missing required key"),
    ("negative length", ("length = 0.33", "length = -0.33"), "joints[1].length", "> 0"),
    ("zero mass", ("mass = 0.415", "mass = 0.0"), "joints[2].mass", "> 0"),
    ("nan", ("inertia_zz = 0.0657", "inertia_zz = nan"), "joints[0].inertia_zz", "finite"),
    ("inf", ("viscous_friction = 3.0", "viscous_friction = inf"), "joints[0].viscous_friction",
     "finite"),
    ("non-positive inertia", ("inertia_zz = 0.00058", "inertia_zz = -0.001"),
     "joints[2].inertia_zz", "> 0"),
    ("limits out of order", ("limits = [-105.0, 105.0]", "limits = [105.0, -105.0]"),
     "joints[2].limits", "below upper"),
    ("wrong vector length", ("com = [0.0929, 0.0]", "com = [0.0929, 0.0, 0.0]"),
     "joints[0].com", "2 entries"),
    ("string for number", ("length = 0.305", 'length = "0.305"'), "joints[0].length",
     "must be a number"),
    ("bad encoder counts", ("encoder_counts = 202000", "encoder_counts = 0"),
     "joints[2].encoder_counts", "positive integer"),
    ("unknown chain", ('chain = "planar"', 'chain = "delta"'), "robot.chain", "one of"),
    ("bad gravity direction", ("gravity_direction = [0, -1, 0]", "gravity_direction = [0, -1, 1]"),
     "robot.gravity_direction", "unit axis"),
    ("bad robot name", ('name = "a465_planar"', 'name = "A465 planar"'), "robot.name",
     "lower-case identifier"),
    ("not toml", ("[robot]", "[robot"), "<file>", "not valid TOML"),
    ("bad angle unit", ('angle_unit = "deg"', 'angle_unit = "grad"'), "robot.angle_unit", "one of"),
    ("negative friction", ("coulomb_friction = 2.96", "coulomb_friction = -1.0"),
     "joints[1].coulomb_friction", ">= 0"),
    ("provenance for no field", ('mass = "CAD estimate (wrist', 'masses = "CAD estimate (wrist'),
     "joints[2].sources.masses", "names no field"),
]


@pytest.mark.parametrize("case", MALFORMED, ids=[c[0] for c in MALFORMED])
def test_malformed_description_is_rejected_clearly(case, tmp_path):
    _, (old, new), field, rule = case
    text = SHIPPED.read_text()
    assert old in text, old
    spec = tmp_path / "bad.toml"
    spec.write_text(text.replace(old, new, 1))
    out = tmp_path / "gen"
    result = derive("--spec", str(spec), "--out", str(out))
    assert result.returncode == 2, result.stdout + result.stderr
    message = result.stderr.strip().splitlines()[-1]
    assert message.startswith(f"error: {spec}: {field}: "), message
    assert rule in message, message
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_failed_run_leaves_the_existing_tree_untouched(tmp_path):
    out = tmp_path / "gen"
    assert derive("--robot", "a465_planar", "--out", str(out)).returncode == 0
    before = tree(out)
    bad = tmp_path / "bad.toml"
    bad.write_text(SHIPPED.read_text().replace("mass = 4.909", "mass = -1"))
    result = derive("--robot", "a465_planar", "--spec", str(bad), "--out", str(out))
    assert result.returncode == 2
    assert tree(out) == before


def test_unknown_robot_is_a_usage_error():
    result = derive("--robot", "puma560", "--check")
    assert result.returncode == 2
    assert "unknown robot 'puma560'" in result.stderr
