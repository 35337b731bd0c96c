"""sweep as a careless or hostile user drives it (issue 26): strict JSON, non-finite runs
failed with their reason (point 5), sizes bounded before allocating (point 6), --seed
and parameter names (point 11), --out it did not write refused (point 3)."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from cso_codegen.studies import sweep


def strict(path):
    return json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in {path}"))


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import PAPER_GAINS
    from cso_codegen.studies.tune import experiment_toml

    path = tmp_path_factory.mktemp("short") / "short.toml"
    experiment = replace(paper_experiment(), duration=0.2, settle_time=0.1)
    path.write_text(experiment_toml(experiment, str(PAPER_GAINS)))
    return path


def run(short, out, *args):
    return sweep.main(["--robot", "a465_planar", "--experiment", str(short), "--threads", "1",
                       "--out", str(out), *args])


def test_non_finite_runs_are_failed_with_their_reason_and_the_report_is_strict(short,
                                                                                tmp_path):
    out = tmp_path / "sweep"
    assert run(short, out, "--sample", "Kp=1e307:1.7e308", "--samples", "3") == 0
    report = strict(out / "report.json")
    assert report["distribution"]["failed"] == 3
    assert all(f["reason"].startswith("non-finite metric: tv_0 = inf")
               for f in report["failed"])
    rows = (out / "runs.csv").read_text().splitlines()
    assert all(",False," in r for r in rows[1:]) and "inf" not in rows[0]


def test_distributions_stay_finite_at_the_edge_of_the_doubles():
    rows = [{"ok": True, "tv_mean": v} for v in (1.7e308, 1.7e308, 1e308)]
    dist = sweep.distributions(rows)["tv_mean"]
    assert dist["mean"] == pytest.approx(1.4666e308, rel=1e-3)
    json.dumps(dist, allow_nan=False)


@pytest.mark.parametrize("argv, message", [
    (["--sample", "Kp=1:2", "--samples", "2", "--seed", "-1"],
     "--seed: must be an integer in [0, 2**63 - 1], got -1"),
    (["--grid", "Kp[0]=1,2", "--grid", "Kp[00]=3,4"],
     "parameter 'Kp[00]': write the entry as Kp[0] (no leading zeros)"),
    (["--grid", "Kp=1,2", "--grid", "Kp[1]=3,4"],
     "parameter 'Kp[1]': Kp sets every entry already; give Kp or its entries, not both"),
])
def test_bad_command_lines_are_refused_by_name(short, tmp_path, capsys, argv, message):
    assert run(short, tmp_path / "out", *argv) == 2
    err = capsys.readouterr().err
    assert err.endswith(f"error: {message}\n") and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, message", [
    (["--grid", "sample_period=1e-9,1e-3"],
     "sample_period: 1e-09 s gives 2e+08 samples of the 0.2 s run; at most 2,000,000 "
     "(every series is held in memory)"),
    (["--sample", "sample_period=1e-9:1e-3", "--samples", "2"],
     "sample_period: 1e-09 s gives 2e+08 samples"),
    (["--grid", "sample_period=0.5"], "sample_period: 0.5 s is longer than the 0.2 s run"),
    (["--sample", "Kp=1:2", "--samples", "1000000000000"],
     "--samples: 1,000,000,000,000 runs; at most 100,000 in one sweep"),
    (["--robustness", "1000000000000"], "--robustness: 1,000,000,000,000 runs; at most"),
    (["--grid", "Kp=1:2:1000000000000"], "--grid Kp: N = 1000000000000 points; at most"),
    (["--grid", "Kp=1:2:1000", "--grid", "k=1:2:1000"],
     "the grid's product: 1,000,000 runs; at most 100,000 in one sweep"),
])
def test_sizes_are_bounded_before_anything_is_allocated(short, tmp_path, capsys, argv,
                                                        message):
    assert run(short, tmp_path / "out", *argv) == 2
    err = capsys.readouterr().err
    assert f"error: {message}" in err and "Traceback" not in err


def test_an_out_with_results_no_sweep_wrote_is_refused_unless_forced(short, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "runs.csv").write_text("the user's own table\n")
    assert run(short, out, "--grid", "Kp=8") == 2
    assert (f"error: --out {out}: holds runs.csv, which no sweep wrote (no report.json of a "
            f"sweep); choose another --out, or --force to replace them\n"
            in capsys.readouterr().err)
    assert (out / "runs.csv").read_text() == "the user's own table\n"
    assert sorted(p.name for p in out.iterdir()) == ["runs.csv"]
    assert run(short, out, "--grid", "Kp=8", "--force") == 0
    assert strict(out / "report.json")["tool"] == "cso_codegen sweep"


def test_another_sweeps_results_are_refused_the_same_sweep_replaces_its_own(short, tmp_path,
                                                                            capsys):
    out = tmp_path / "out"
    assert run(short, out, "--grid", "Kp=8,9", "--grid", "k=0.01,0.02") == 0
    assert (out / "heatmap_tv_mean.png").is_file()
    first = (out / "report.json").read_text()
    assert run(short, out, "--grid", "Kp=8,9", "--grid", "k=0.01,0.02") == 0  # the same run
    capsys.readouterr()
    assert run(short, out, "--grid", "Kp=10") == 2
    assert "holds the results of another sweep" in capsys.readouterr().err
    assert json.loads((out / "report.json").read_text())["config"] == json.loads(first)["config"]
    assert run(short, out, "--grid", "Kp=10", "--force") == 0
    # the earlier sweep's heat maps went with it: the folder is one run's
    assert sorted(p.name for p in out.iterdir()) == ["report.json", "robustness.png",
                                                      "runs.csv"] or \
        sorted(p.name for p in out.iterdir()) == ["report.json", "robustness.png", "runs.csv",
                                                   "runs.parquet"]


def test_a_write_that_fails_leaves_the_earlier_results_whole(short, tmp_path, capsys,
                                                             monkeypatch):
    out = tmp_path / "out"
    assert run(short, out, "--grid", "Kp=8") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def full(rows, folder):
        (folder / "runs.csv").write_text("half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(sweep, "write_table", full)
    assert run(short, out, "--grid", "Kp=8") == 2
    assert "writing failed (No space left on device)" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no .sweep-* left
