"""Fuzz of the gain and experiment readers (issue "Trust", "A corpus, kept"): whatever
TOML (or bytes) they are given, they return a value or raise their own named error
(`GainsError`, `ExperimentError`: file, field, rule), never another exception."""

from __future__ import annotations

import math
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cso_codegen.runtime.experiment.definition import ExperimentError, load_experiment
from cso_codegen.runtime.experiment.gains import PAPER_GAINS, GainsError, load_gains

SETTINGS = settings(max_examples=120, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
                    st.booleans(), st.text(max_size=12),
                    st.sampled_from(["a465_planar", "../generated/a465_planar", "gains.toml",
                                     "deg", "rad", "desired", "/dev/zero", ""]))
values = st.one_of(scalars, st.lists(scalars, max_size=7))


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode().replace('"', '\\"') + '"'
    return "[" + ", ".join(toml_value(x) for x in v) + "]"


def toml(doc: dict) -> str:
    lines = []
    for table, entries in doc.items():
        lines.append(f"[{table}]")
        lines += [f"{key} = {toml_value(v)}" for key, v in entries.items()]
    return "\n".join(lines) + "\n"


def tables(names: dict[str, list[str]]):
    return st.fixed_dictionaries({
        table: st.dictionaries(st.sampled_from(keys + ["bogus"]), values, max_size=len(keys) + 1)
        for table, keys in names.items()})


GAIN_KEYS = {"gains": ["Kp", "Lambda_x", "Lambda_z", "K_beta", "K_gamma", "k_d", "k",
                       "sign_eps"]}
EXPERIMENT_KEYS = {
    "experiment": ["robot", "gains", "duration", "sample_period", "observer_start",
                   "angle_unit"],
    "initial": ["pose", "joint_guess"],
    "trajectory": ["start", "goal", "t_final"],
    "plant": ["coulomb", "substeps", "quantize"],
    "metrics": ["settle_time", "position_band", "orientation_band"]}


@contextmanager
def _folder():
    """A fresh folder holding the paper's gains as gains.toml, removed afterwards."""
    folder = Path(tempfile.mkdtemp(prefix="cso-fuzz-"))
    shutil.copy(PAPER_GAINS, folder / "gains.toml")
    try:
        yield folder
    finally:
        shutil.rmtree(folder)


def _loads_or_fails_by_name(path: Path, load, error) -> None:
    """``load(path)`` returns, or raises ``error`` with a message starting at the file."""
    try:
        load(path)
    except error as exc:
        assert str(exc).startswith(str(path))


@SETTINGS
@given(doc=tables(GAIN_KEYS))
def test_gain_files_load_or_fail_by_name(doc):
    with _folder() as folder:
        path = folder / "g.toml"
        path.write_text(toml(doc))
        _loads_or_fails_by_name(path, load_gains, GainsError)


@SETTINGS
@given(doc=tables(EXPERIMENT_KEYS))
def test_experiment_files_load_or_fail_by_name(doc):
    with _folder() as folder:
        path = folder / "e.toml"
        path.write_text(toml(doc))
        _loads_or_fails_by_name(path, load_experiment, ExperimentError)


@SETTINGS
@given(data=st.binary(max_size=200))
def test_arbitrary_bytes_fail_by_name(data):
    with _folder() as folder:
        for name, load, error in (("g.toml", load_gains, GainsError),
                                  ("e.toml", load_experiment, ExperimentError)):
            path = folder / name
            path.write_bytes(data)
            _loads_or_fails_by_name(path, load, error)


def _mutations(base: dict):
    """The valid ``base`` with one to three fields replaced by anything, or removed."""
    fields = [(t, k) for t, entries in base.items() for k in entries]
    change = st.tuples(st.sampled_from(fields), st.one_of(st.none(), values))

    def apply(changes):
        doc = {t: dict(entries) for t, entries in base.items()}
        for (table, key), value in changes:
            if value is None:
                doc[table].pop(key, None)
            else:
                doc[table][key] = value
        return doc

    return st.lists(change, min_size=1, max_size=3).map(apply)


PAPER = {"experiment": {"robot": "a465_planar", "gains": "gains.toml", "duration": 0.05,
                        "sample_period": 0.001, "observer_start": "desired",
                        "angle_unit": "deg"},
         "initial": {"pose": [0.4076, 0.301, -0.5], "joint_guess": [90.0, -90.0, 0.0]},
         "trajectory": {"start": [0.406, 0.305, 0.0], "goal": [0.45, 0.35, 45.0],
                        "t_final": 0.05},
         "plant": {"coulomb": True, "substeps": 1, "quantize": True},
         "metrics": {"settle_time": 2.0, "position_band": 0.001, "orientation_band": 0.5}}
GAINS = {"gains": {"Kp": 8.0, "Lambda_x": [19.0, 30.0, 24.0], "Lambda_z": [19.0, 30.0, 24.0],
                   "K_beta": [8.0, 14.0, 10.0], "K_gamma": 0.08, "k_d": 30.0, "k": 0.01,
                   "sign_eps": 0.0}}


@SETTINGS
@given(doc=_mutations(PAPER))
def test_nearly_valid_experiments_load_or_fail_by_name(doc):
    test_experiment_files_load_or_fail_by_name.hypothesis.inner_test(doc)


@SETTINGS
@given(doc=_mutations(GAINS))
def test_nearly_valid_gains_load_or_fail_by_name(doc):
    test_gain_files_load_or_fail_by_name.hypothesis.inner_test(doc)
