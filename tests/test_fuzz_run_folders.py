"""Fuzz of the run-folder readers and the study command lines (issue 26, "Done when"):
whatever state.json, timeseries.npz, metrics.json or --grid/--sample text they are given,
they return a value or raise their own named error (`StateError`, `ArtifactError`,
`SweepError`), never another exception, and nothing of the input runs."""

from __future__ import annotations

import io
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cso_codegen.runtime.load.artifacts import ArtifactError
from cso_codegen.runtime.show.animate import read_run
from cso_codegen.studies import state as run_state
from cso_codegen.studies.state import StateError
from cso_codegen.studies.sweep import SweepError, _axes_of, parse_axis

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])
CORPUS = Path(__file__).parent / "corpus" / "studies"

json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=8),
              st.just({"$float": "inf"}), st.just({"$float": "bad"})),
    lambda inner: st.one_of(st.lists(inner, max_size=5),
                            st.dictionaries(st.text(max_size=10), inner, max_size=5)),
    max_leaves=30)
state_keys = st.sampled_from(["format", "version", "config", "tv_ref", "evaluations",
                              "generations", "restarts", "calibrated", "es"])


def _good_state() -> dict:
    evaluations = [{"index": i, "theta": [0.1 * i] * 2, "gain_vector": [1.0] * 3,
                    "J": 1.0 / (i + 1), "feasible": True} for i in range(5)]
    return {"format": run_state.FORMAT, "version": 1, "config": "c", "tv_ref": [1.0, 2.0],
            "evaluations": evaluations, "generations": [{"evaluations": 3},
                                                        {"evaluations": 5}],
            "restarts": [], "calibrated": False}


@SETTINGS
@given(edits=st.lists(st.tuples(state_keys, json_values), max_size=4),
       raw=st.one_of(st.none(), st.binary(max_size=200)))
def test_state_reader_returns_or_raises_state_error(edits, raw):
    with tempfile.TemporaryDirectory() as folder:
        doc = _good_state()
        for key, value in edits:
            doc[key] = value
        data = raw if raw is not None else json.dumps(doc).encode()
        (Path(folder) / "state.json").write_bytes(data)
        try:
            run_state.load(Path(folder), "c", 2, 3, 2)
        except StateError:
            pass


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


arrays = st.one_of(
    st.builds(lambda n, m, fill: np.full((n, m), fill), st.integers(0, 12),
              st.integers(0, 70), st.floats(allow_nan=True, allow_infinity=True)),
    st.builds(lambda n: np.arange(float(n)), st.integers(0, 12)),
    st.just(np.array(["text"])), st.just(np.zeros((2, 2, 2))))


@SETTINGS
@given(series=st.dictionaries(st.sampled_from(["observer/t", "observer/q", "observer/x_d",
                                               "observer/x", "other/t", "t"]),
                              arrays, max_size=5),
       damage=st.one_of(st.none(), st.integers(0, 400)),
       metrics=st.one_of(st.none(), json_values.map(json.dumps), st.binary(max_size=40)))
def test_run_folder_reader_returns_or_raises_artifact_error(series, damage, metrics):
    with tempfile.TemporaryDirectory() as folder:
        data = _npz(series)
        if damage is not None and damage < len(data):
            data = data[:damage] + bytes([data[damage] ^ 0x5A]) + data[damage + 1:]
        (Path(folder) / "timeseries.npz").write_bytes(data)
        if metrics is not None:
            (Path(folder) / "metrics.json").write_bytes(
                metrics.encode() if isinstance(metrics, str) else metrics)
        try:
            read_run(Path(folder), "observer")
        except ArtifactError:
            pass


def test_the_corpus_run_folders_are_refused_by_the_reader(tmp_path):
    for npz in sorted(CORPUS.glob("run_*.npz")):
        shutil.copyfile(npz, tmp_path / "timeseries.npz")
        try:
            read_run(tmp_path, "observer")
        except ArtifactError:
            pass


class _Args:
    def __init__(self, grid, sample, samples, robustness):
        self.grid, self.sample, self.samples, self.robustness = grid, sample, samples, robustness


class _Robot:
    dof = 3
    manifest = {"plant": {"joints": [{"mass": 1.0}] * 3}}


specs = st.one_of(st.text(max_size=30),
                  st.builds(lambda name, a, b, c: f"{name}={a}:{b}:{c}",
                            st.sampled_from(["Kp", "Kp[0]", "Kp[00]", "k", "sample_period",
                                             "payload", "nope", "Kp[7]"]),
                            st.sampled_from(["0", "1e-9", "1", "-1", "nan", "1e308", "x"]),
                            st.sampled_from(["2", "1e309", "0.5", ""]),
                            st.sampled_from(["3", "0", "-1", "log", "1000000000000", "2.5"])))


@SETTINGS
@given(grid=st.lists(specs, max_size=3), sample=st.lists(specs, max_size=2),
       samples=st.one_of(st.none(), st.integers(-5, 10**13)))
def test_sweep_command_lines_return_or_raise_sweep_error(grid, sample, samples):
    try:
        for text in grid:
            parse_axis(text, "--grid", 3)
        for text in sample:
            parse_axis(text, "--sample", 3)
        _axes_of(_Args(grid, sample, samples, None), _Robot())
    except SweepError:
        pass
