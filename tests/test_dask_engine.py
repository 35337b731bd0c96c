"""The Dask engine's costs (issue 24, point 4): a worker loads the robot and builds a
study's loops once, however many tasks and evaluate calls it serves; chunks cover every
run exactly once, in lane groups. No assertion on time."""

from __future__ import annotations

from dataclasses import replace

import pytest

from cso_codegen.runtime.load.compiled import compiler
from cso_codegen.studies.engine import MAX_CHUNK, chunk_size, split


@pytest.mark.parametrize("runs, slots, size", [
    (0, 2, 8), (1, 2, 8), (7, 2, 8), (8, 2, 8), (9, 2, 8), (17, 2, 16), (64, 2, 32),
    (65, 2, 40), (64, 1, 64), (1000, 2, MAX_CHUNK), (3, 16, 8), (100, 3, 40),
])
def test_chunk_size_is_a_multiple_of_the_lanes_and_shares_the_runs(runs, slots, size):
    assert chunk_size(runs, slots, lanes=8) == size


@pytest.mark.parametrize("runs, size", [(0, 8), (3, 8), (8, 8), (13, 8), (64, 32), (65, 32),
                                        (100, 40), (1, 1)])
def test_split_covers_every_run_exactly_once_in_order(runs, size):
    specs = list(range(100, 100 + runs))
    chunks = split(specs, size)
    assert [s for chunk in chunks for s in chunk] == specs
    assert all(0 < len(chunk) <= size for chunk in chunks)
    assert all(len(chunk) == size for chunk in chunks[:-1])
    assert len(chunks) == -(-runs // size)


def test_bench_table_prints_the_cpu_rates_and_the_ratio():
    from cso_codegen.bench.studies import table

    r = {"experiment": {"duration_s": 16.0, "samples": 16001}, "runs": 64, "repeats": 3,
         "cpus": 2, "load_average": [3.0, 3.0, 3.0],
         "runs_per_s": {"batch_2_cores": 180.0, "dask_2_workers": 150.0},
         "ms_per_run": {"batch_2_cores": 5.56, "dask_2_workers": 6.67},
         "batch_runs_per_cpu_second": 140.0, "goal_runs_per_s": 200.0, "meets_goal": False,
         "runs_per_cpu_second": {"batch_2_cores": 120.0, "dask_2_workers": 108.0,
                                 "dask_tasks_only": 118.0},
         "dask_cpu_s": {"worker_processes": 0.55, "of_which_tasks": 0.54,
                        "client_scheduler_nannies": 0.04, "local_2_threads": 0.53},
         "dask_cpu_ratio": 0.9, "dask_cpu_goal": 0.85, "meets_dask_cpu_goal": True,
         "dask_runs_per_task": 32}
    text = "\n".join(table(r))
    assert "  dask_2_workers      108.0" in text
    assert "workers 0.550 s (tasks 0.540 s) + client, scheduler and nannies 0.040 s" in text
    assert "32 runs per task" in text
    assert "Dask / local runs per CPU-second: 0.90, goal >= 0.85: met" in text


@pytest.mark.skipif(compiler() is None, reason="no C compiler")
def test_a_worker_loads_the_robot_and_builds_a_loop_once_over_many_tasks_and_calls():
    pytest.importorskip("distributed")
    from cso_codegen.bench.studies import _specs
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.studies.engine import DaskEngine, LocalEngine, Study, load_counts

    experiment = replace(paper_experiment(), duration=0.5, settle_time=0.2)
    study = Study("a465_planar", experiment)
    specs = _specs(21)  # not a multiple of the lanes
    heavy = [replace(s, id=s.id + 100, scenario=Scenario(f"p{s.id}", payload=0.05))
             for s in specs[:3]]
    local = LocalEngine(1).evaluate(study, specs + heavy)
    nominal = ("loop", "a465_planar", experiment.sample_period, False)
    engine = DaskEngine(None, workers=2, chunk=4)  # several tasks on each worker
    try:
        engine.prepare(study, specs)
        counts = engine.client.run(load_counts)
        assert len(counts) == 2  # each worker, before any task
        assert all(c == {("robot", "a465_planar"): 1, nominal: 1} for c in counts.values())
        for _ in range(3):
            assert engine.evaluate(study, specs) == {s.id: local[s.id] for s in specs}
        engine.chunk = None  # the engine's own chunks
        assert engine.evaluate(study, specs + heavy) == local
        assert engine.task_cpu_s > 0
        counts = engine.client.run(load_counts)
        payload = ("loop", "a465_planar", experiment.sample_period, True)
        assert all(c == {("robot", "a465_planar"): 1, nominal: 1, payload: 1}
                   for c in counts.values()), counts
    finally:
        engine.close()
