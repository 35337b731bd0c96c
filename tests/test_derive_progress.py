"""A long derive is never silent: a stage over the heartbeat says so on stderr while it
runs (issue 26, point 12)."""

from __future__ import annotations

import re
import time

from derive.__main__ import _Clock


def test_a_long_stage_prints_a_heartbeat_while_it_runs(capsys):
    clock = _Clock(quiet=False, heartbeat=0.2)
    clock.timed("kinematics: frames", time.sleep, 0.9)
    clock.timed("a short stage", time.sleep, 0.01)
    out, err = capsys.readouterr()
    beats = re.findall(r"^  \.\.\. kinematics: frames: (\d+\.\d) s so far$", err, flags=re.M)
    assert len(beats) >= 3, err
    assert [float(b) for b in beats] == sorted(float(b) for b in beats)
    assert "a short stage" not in err  # under the heartbeat: only its line on stdout
    assert re.search(r"^  kinematics: frames\s+9\d\d\.\d ms$", out, flags=re.M), out


def test_a_quiet_derive_has_no_heartbeat(capsys):
    clock = _Clock(quiet=True, heartbeat=0.1)
    clock.timed("slow", time.sleep, 0.4)
    assert capsys.readouterr() == ("", "")


def test_the_derivation_reports_each_stage_as_it_begins():
    import derive
    from derive.description import load_description
    from derive.model import derive_model

    began, ended = [], []
    desc = load_description(derive.shipped_descriptions()["two_link_planar"])
    derive_model(desc, lambda name, seconds: ended.append(name), began.append)
    assert began == ended and began[0] == "symbols" and len(began) >= 4


def test_the_derive_benchmark_runs_every_stage(tmp_path, capsys):
    """derive.bench's own stage clock keeps up with generate's (it once lacked begin)."""
    import json

    from derive import bench

    assert bench.main(["--joints", "2", "--json", str(tmp_path / "rows.json")]) == 0
    rows = json.loads((tmp_path / "rows.json").read_text())["rows"]
    assert [r["robot"] for r in rows] == ["general2"]
    stages = [s["stage"] for s in rows[0]["stages"]]
    assert stages[0].startswith("load + validate") and len(stages) >= 8
    assert "general2" in capsys.readouterr().out
