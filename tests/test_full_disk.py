"""A full disk while writing results: exit 2 with the folder and the reason, no
traceback, and nothing half-written left behind (issue 26, point 11)."""

from __future__ import annotations

import errno
import json
from dataclasses import replace

import pytest


def _full(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.fixture(scope="module")
def short_experiment(tmp_path_factory):
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS
    from cso_codegen.studies.tune import experiment_toml

    path = tmp_path_factory.mktemp("short") / "short.toml"
    experiment = replace(paper_experiment(), duration=0.5, settle_time=0.2)
    path.write_text(experiment_toml(experiment, str(PAPER_GAINS)))
    return path


def test_simulate_on_a_full_disk_exits_2_and_leaves_the_folder_as_it_was(
        short_experiment, tmp_path, monkeypatch, capsys):
    from cso_codegen.runtime.show import plots, simulate

    out = tmp_path / "run"
    out.mkdir()
    (out / "metrics.json").write_text("{}")  # an earlier run's
    monkeypatch.setattr(plots, "paper_figures", _full)  # the disk fills at the figures
    status = simulate.main(["--experiment", str(short_experiment), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert f"error: --out {out}: writing failed (No space left on device)" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert (out / "metrics.json").read_text() == "{}"


def test_tune_on_a_full_disk_exits_2_and_keeps_the_last_state_whole(
        short_experiment, tmp_path, monkeypatch, capsys):
    from cso_codegen.studies import tune

    out = tmp_path / "tune"
    argv = ["--robot", "a465_planar", "--experiment", str(short_experiment), "--popsize",
            "4", "--budget", "8", "--out", str(out), "--no-progress", "--threads", "1"]
    real = tune._write_text

    def full_at_the_results(path, text):
        if path.name == "evaluations.json":
            _full()
        real(path, text)

    monkeypatch.setattr(tune, "_write_text", full_at_the_results)
    status = tune.main(argv)
    err = capsys.readouterr().err
    assert status == 2
    assert f"error: --out {out}: writing failed (No space left on device)" in err
    assert "--resume continues from it" in err and "Traceback" not in err
    assert not [p.name for p in out.iterdir() if ".tmp-" in p.name]
    state = json.loads((out / "state.json").read_text())
    assert len(state["evaluations"]) >= 8
