"""The bench section of the batch's vector units (cso_codegen/bench/studies.py `lanes`):
its callgrind counts per unit on a short batch, the same numbers from every unit, and
its table (goals, AVX-512 said not measured where the CPU has none)."""

from __future__ import annotations

import json
import shutil

import pytest

from cso_codegen.runtime.load.compiled import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")


def test_units_are_counted_and_agree(tmp_path):
    if shutil.which("valgrind") is None:
        pytest.skip("no valgrind")
    from cso_codegen.bench import studies

    studies._checkout_python(None, studies._DUMP, str(tmp_path), "1")
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["vectorized"] and meta["runs"] == 1 and meta["count"] == 16001
    counted = studies._callgrind_units(tmp_path)
    units = counted["units"]
    assert set(units) == {"generic", "avx2", "avx512"}
    assert units["generic"]["measured"]  # every x86-64 CPU runs the two-lane unit
    for name, unit in units.items():
        if not unit["measured"]:
            assert "no AVX" in unit["reason"], name
            continue
        assert unit["same_numbers_as_generic"], name
        split = unit["breakdown"]
        total = unit["instructions_per_run_sample"]
        assert split["sincos (libm)"] > 0 and split["exp (libm)"] > 0
        assert abs(sum(split.values()) - total) < 1e-6 * total
        # one run in a group of 2 (4) lanes: the spare lanes' work is counted too
        assert 1000 < total < 20000, (name, total)


def _result(avx512: bool, instructions: float, two_cores: float) -> dict:
    def unit(lanes, measured, value=0.0):
        if not measured:
            return {"lanes": lanes, "measured": False, "reason": "this CPU has no AVX512"}
        return {"lanes": lanes, "measured": True, "instructions_per_run_sample": value,
                "breakdown": {"sincos (libm)": value / 2, "exp (libm)": 10.0,
                              "batch unit (sample function, sin/cos memory, reduction)":
                                  value / 2 - 10.0},
                "same_numbers_as_generic": True}

    tree = {"runs": 16, "samples": 16001, "unit": "avx2",
            "units": {"generic": unit(2, True, 2 * instructions),
                      "avx2": unit(4, True, instructions),
                      "avx512": unit(8, avx512, instructions / 2)},
            "runs_per_s": {"1_core": two_cores / 2, "2_cores": two_cores,
                           "per_cpu_second_1_thread": two_cores / 1.8}}
    return {"rounds": 3, "runs_timed": 64, "cpus": 2, "load_average_start": [1.0],
            "load_average_end": [1.2], "goals": {"instructions_per_run_sample": 1500.0,
                                                 "runs_per_s_2_cores": 300.0},
            "avx512_measured": avx512, "trees": {"now": tree, "before": tree}}


def test_table_says_what_is_not_measured_and_the_goals():
    from cso_codegen.bench.studies import lanes_table

    text = "\n".join(lanes_table(_result(False, 2000.0, 250.0)))
    assert "AVX-512 is not measured on this machine" in text
    assert "not measured: this CPU has no AVX512" in text
    assert "(avx2: 2000, NOT met)" in text and "(250, NOT met)" in text
    met = "\n".join(lanes_table(_result(True, 1400.0, 320.0)))
    assert "AVX-512 is not measured" not in met
    assert "(avx2: 1400, met)" in met and "(320, met)" in met


def test_bench_table_has_the_lanes_section():
    from cso_codegen.bench.suite import _lanes_table

    assert _lanes_table(_result(False, 2000.0, 250.0))[0].startswith("lanes: ")
    assert _lanes_table({"skipped": "no valgrind"}) == ["lanes: skipped (no valgrind)"]
