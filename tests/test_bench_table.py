"""The benchmark command's printed table: every section is a table, not a JSON dump."""

from __future__ import annotations

from cso_codegen.bench.suite import _table


def _results(**sections):
    base = {
        "robot": "a465_planar",
        "derive": {"command_s": 1.0, "stages_ms": {"kinematics": 100.0}},
        "c_harness": {"compiler": "cc", "flags": "-O2", "ns_per_call": {"fk": 24.0}},
        "python": {"compiled": {"single_us": {"fk": 1.5}, "batch_us_per_state": {"H": 0.05}}},
    }
    base.update(sections)
    return base


def test_closed_loop_rows_and_targets():
    row = {"substeps": 1, "compiled_ms": 8.5, "python_ms": 55.0, "ratio": 6.47}
    loop = {"experiment": {"duration_s": 16.0, "samples": 16001, "substeps": 1},
            "repeats": 5, "by_substeps": [row, {**row, "substeps": 10, "compiled_ms": 71.0}],
            "targets_ms": {"compiled": 10.0, "python": 100.0},
            "meets_targets": {"compiled": True, "python": True},
            "end_to_end": {"compiled_ms": 19.0, "python_ms": 137.0}, "compiled_build_s": 0.3}
    text = _table(_results(closed_loop=loop, firmware={"skipped": "no C compiler"}))
    assert "        1       8.50      55.00        6.5  <- shipped" in text
    assert "compiled < 10 ms (met), python < 100 ms (met)" in text
    assert "firmware: skipped (no C compiler)" in text
    assert "{" not in text.split("closed loop", 1)[1]  # no JSON


def test_firmware_and_models_sections():
    firmware = {"step": "a465_planar_cso_step", "compiler": "cc",
                "x86_guard": {"instructions_per_step": 1040},
                "double": {"ns_per_step": 66.7, "instructions_per_step": 1274.0,
                           "dominated_by": "kernel 56 %",
                           "breakdown": {"k_step_kernel": 600.0, "sincos": 159.0}},
                "single": {"skipped": "no float kernel"},
                "kernel_graph": {"symbol": "k_step_kernel", "arithmetic": 200, "inputs": 50,
                                 "outputs": 30, "constants": 20},
                "cortex_m4f": {"flags": "-Os", "total": {"text": 6121, "data": 0, "bss": 0},
                               "guard": {"text": 8192, "data_plus_bss": 0}},
                "target": {"machine": "QEMU mps2-an386", "robots": {"a465_planar": {
                    "guard": {"instructions": 900, "stack": 1024, "text": 8192},
                    **{opt: {"instructions_exact": 846.0, "instructions_calibrated": 853.0,
                             "cycles": [1567.0, 1633.0], "sizes": {"text": 5941},
                             "stack_painted": 464} for opt in ("-Os", "-O2")}}}}}
    models = {"states": 10000, "robots": {"a465": {
        "generated_us_per_state": {"H": 0.3}, "pinocchio_us_per_state": {"H": 0.9},
        "speedup": {"H": 3.0}}}}
    text = _table(_results(firmware=firmware, models_vs_pinocchio=models))
    assert "double         66.7        1274 (over the guard)  kernel 56 %" in text
    assert "single     skipped (no float kernel)" in text
    assert ".text 6121 B, .data 0 B, .bss 0 B" in text
    assert "regression guard <= 1040 instructions" in text and "goal" not in text
    assert ("a465_planar  -Os     846   853.0    900  1567-1633    5941   8192    464   1024"
            in text)
    assert ("kernel graph: 200 arithmetic ops, 50 input reads, 30 output writes, 20 constants;"
            " 2.00 x86 instructions per graph op") in text
    assert "a465           H           0.300      0.900      3.0x" in text


def test_first_load_section():
    first = {"compiler": "cc", "cpus": 2, "repeats": 3, "goal_cold_load_s": 3.0,
             "robots": {"a465": {"units": 5, "c_kB": 720.0, "serial_build_s": 7.8,
                                 "serial_cpu_s": 7.5, "cold_load_s": 6.4,
                                 "compiler_cpu_s": 7.6, "critical_path_cpu_s": 6.1,
                                 "warm_load_ms": 12.5, "longest_unit": "a465_model.c"}}}
    text = _table(_results(first_load=first))
    assert "first load_robot, cold cache (cc -O2, 2 CPUs, median of 3); goal <= 3 s" in text
    assert ("a465            720      7.80 s  7.50 s    6.40 s  7.60 s    6.10 s    12.5 ms  "
            "a465_model.c") in text


def test_studies_section():
    studies = {"experiment": {"duration_s": 16.0, "samples": 16001}, "runs": 64,
               "repeats": 3, "cpus": 2, "load_average": [3.5, 3.0, 2.0],
               "runs_per_s": {"python_api": 20.0, "batch_1_core": 95.0,
                              "batch_2_cores": 180.0, "dask_2_workers": 150.0},
               "ms_per_run": {"python_api": 50.0, "batch_1_core": 10.53,
                              "batch_2_cores": 5.56, "dask_2_workers": 6.67},
               "batch_runs_per_cpu_second": 101.0,
               "goal_runs_per_s": 200.0, "meets_goal": False}
    text = _table(_results(studies=studies))
    assert "  batch_2_cores       180.0     5.56" in text
    assert "goal >= 200 runs/s on 2 cores: NOT met" in text
    assert "load average 3.5 on 2 cores" in text
    assert "batch path per CPU-second of one core: 101.0 runs" in text


def test_own_arms_section():
    arm = {"file": "panda_locked.toml", "dof": 6, "task": "spatial_rpy", "tool_link": "tcp",
           "locked": ["f1", "j3"], "derive_s": 2.5, "generated_c_bytes": 1407999,
           "first_load_compile_s": 12.25, "max_error_vs_pinocchio": {"H": 3e-14},
           "max_error": 3e-14}
    text = _table(_results(own_arms={"states": 200, "repeats": 3,
                                     "robots": {"panda_locked": arm}}))
    assert "  panda_locked       6      2.50    1375      12.25    3.0e-14  f1, j3" in text


def test_bench_studies_alone_takes_options_not_a_bare_output_path(tmp_path, monkeypatch,
                                                                  capsys):
    """`python -m cso_codegen.bench.studies --help` wrote its results into a file named
    --help (argv[1] was the output path); it now prints its help and runs nothing."""
    import pytest

    from cso_codegen.bench import studies as bench_studies

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench_studies, "run", lambda: pytest.fail("ran the benchmark"))
    for argv, status in ((["--help"], 0), (["results.json"], 2)):
        with pytest.raises(SystemExit) as exit_:
            bench_studies.main(argv)
        assert exit_.value.code == status
    assert "--json FILE" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
