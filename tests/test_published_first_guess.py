"""The first guess on published arms it was not made on, before any tuning.

Eight published arms of six and seven axes, vendored unedited in tests/data/urdf/ (NOTICE
there: source, licence, sha256) with the TOML wrappers that lock their grippers, torsos
or waists and name their tool links and augmented tasks, and nothing else: no rotor
inertia, friction or encoder data that is not published (the reader's defaults, stated
as assumptions in the default experiment). None of them is used to set the constants of
the rule (runtime/experiment/first_guess.py). Each is derived once per module into a temporary
folder, then its default experiment (what `simulate --robot NAME` runs) with the first
guess on the nominal plant must be finite, never saturate, and hold every coordinate
within 5 mm / 2° after the settle time: the issue's bar for a guess before any tuning.
The same bar on the shipped robots (the paper's arm a465_planar with the paper's gains).

The published arms tried that do not meet the bar are listed, with their numbers, by
`python -m cso_codegen.bench.first_guess` (cso_codegen/bench/data/first_guess.json).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cso_codegen.bench import first_guess as bench

#: the vendored arms that meet the bar (robot name -> description file)
ARMS = {name: bench.PUBLISHED[name] for name in bench.MEETS_BAR}
SHIPPED = ("a465", "rrp_arm", "two_link_planar", "a465_planar")


@pytest.fixture(scope="module")
def arms_generated(tmp_path_factory):
    """The arms, derived in one call into a temporary folder."""
    from cso_codegen.codegen.emit import write_tree
    from derive.__main__ import _Clock, generate

    out = tmp_path_factory.mktemp("published_first_guess")
    write_tree(out, generate([bench.DATA / spec for spec in ARMS.values()],
                             _Clock(quiet=True)))
    return out


def _check(row: dict) -> None:
    assert row["ok"], f"{row['robot']}: {row.get('reason')}"
    assert row["finite"], row
    assert row["saturation_count"] == 0, row
    error = np.asarray(row["max_error_after_settle"])  # mm and degrees
    limit = np.where(np.array(row["task"]) == "angle", math.degrees(bench.MAX_ANGLE_ERROR),
                     bench.MAX_POSITION_ERROR * 1e3)
    assert np.all(error <= limit), (
        f"{row['robot']}: max error after {row['settle_time']} s "
        f"{np.round(error, 2).tolist()} ({' '.join(row['max_error_units'])}) "
        f"over {limit.tolist()}")


def test_the_arms_are_six_and_seven_axes_never_vendored_before():
    assert len(ARMS) >= 8
    assert not set(ARMS) & {"ur5", "panda_augmented", "panda_locked", "so100", "twodofs"}
    for spec in ARMS.values():
        assert (bench.DATA / spec).is_file()


@pytest.mark.parametrize("name", sorted(ARMS))
def test_first_guess_meets_the_bar_on_a_published_arm(name, arms_generated, monkeypatch):
    from cso_codegen.runtime.load.artifacts import ENV_GENERATED

    monkeypatch.setenv(ENV_GENERATED, str(arms_generated))
    row = bench.first_guess_run(name, threads=2)
    assert row["dof"] in (6, 7)
    assert row["gains"] == "first guess"
    _check(row)


@pytest.mark.parametrize("name", SHIPPED)
def test_first_guess_meets_the_bar_on_a_shipped_robot(name):
    row = bench.first_guess_run(name, threads=2)
    if name == "a465_planar":
        assert "paper" in row["gains"] or "gain file" in row["gains"], row["gains"]
    else:
        assert row["gains"] == "first guess"
    _check(row)
