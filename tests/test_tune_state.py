"""tune's resumable state is plain JSON, checked before use, and CMA-ES is rebuilt from
it (issue 26, point 1: ``--resume`` unpickled state.pkl, so a crafted file ran code)."""

from __future__ import annotations

import json
import os
import pickle

import numpy as np
import pytest

from cso_codegen.studies import state as run_state
from cso_codegen.studies.state import StateError

DIM, GAINS, TV = 4, 5, 3
BOUNDS = [[-3.0] * DIM, [3.0] * DIM]


def options(restarts: int) -> dict:
    return {"bounds": BOUNDS, "seed": 1 + restarts, "verbose": -9, "popsize": 6}


def recorded_run(generations: int = 4, restart_after: int | None = 2):
    """A search like tune's: evaluation 0 is the first guess, then generations, one
    restart; returns (strategy at the end, its state)."""
    import cma

    es = cma.CMAEvolutionStrategy(np.zeros(DIM), 0.4, options(0))
    evaluations = [{"index": 0, "theta": [0.0] * DIM, "gain_vector": [1.0] * GAINS,
                    "J": 5.0, "feasible": True, "scenarios": {"nominal": {"tv": np.inf}}}]
    state = {"config": "0123456789abcdef", "tv_ref": [1.0, 2.0, 3.0], "es": b"unused",
             "evaluations": evaluations, "generations": [], "restarts": []}
    for g in range(generations):
        thetas = es.ask()
        scores = [float(np.sum((t - 0.3) ** 2)) for t in thetas]
        for t, J in zip(thetas, scores):
            evaluations.append({"index": len(evaluations), "theta": t.tolist(),
                                "gain_vector": [1.0] * GAINS, "J": J, "feasible": J < 1,
                                "scenarios": {}})
        es.tell(thetas, scores)
        state["generations"].append({"evaluations": len(evaluations), "best": min(scores)})
        if g == restart_after:
            best = min(evaluations, key=lambda e: e["J"])
            state["restarts"].append({"evaluations": len(evaluations),
                                      "from_index": best["index"], "sigma": 0.2})
            es = cma.CMAEvolutionStrategy(np.asarray(best["theta"]), 0.2, options(1))
    return es, state


def test_the_rebuilt_strategy_is_the_one_the_run_left(tmp_path):
    import cma

    es, state = recorded_run()
    run_state.save(tmp_path, state)
    assert not any(p.name.startswith(".state") for p in tmp_path.iterdir())  # no tmp left
    loaded = run_state.load(tmp_path, "0123456789abcdef", DIM, GAINS, TV)
    assert loaded["evaluations"][0]["scenarios"]["nominal"]["tv"] == np.inf  # tagged inf
    rebuilt = run_state.rebuild(cma, loaded, DIM, 0.4, options)
    np.testing.assert_array_equal(rebuilt.mean, es.mean)
    assert rebuilt.sigma == es.sigma and rebuilt.countiter == es.countiter
    np.testing.assert_array_equal(rebuilt.C, es.C)
    text = (tmp_path / "state.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda c: pytest.fail(c))  # strict JSON


class Boom:
    def __reduce__(self):
        return (os.system, (f"touch {os.environ['CSO_BOOM']}",))


def test_a_pickle_is_never_read(tmp_path, monkeypatch):
    marker = tmp_path / "ran"
    monkeypatch.setenv("CSO_BOOM", str(marker))
    (tmp_path / "state.pkl").write_bytes(pickle.dumps({"es": Boom()}))
    with pytest.raises(StateError, match=r"state\.pkl: a pickled state of an older version "
                                         r"is not read \(unpickling can run code\)"):
        run_state.load(tmp_path, "x", DIM, GAINS, TV)
    assert not marker.exists()


def _mutated(tmp_path, edit):
    _, state = recorded_run(generations=2, restart_after=None)
    run_state.save(tmp_path, state)
    doc = json.loads((tmp_path / "state.json").read_text())
    edit(doc)
    (tmp_path / "state.json").write_text(json.dumps(doc))


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(format="x"), "format: must be 'cso_codegen.tune.state'"),
    (lambda d: d.update(version=2), "version: must be 1, got 2"),
    (lambda d: d.update(extra=1), "unknown field 'extra'"),
    (lambda d: d.pop("tv_ref"), "missing field 'tv_ref'"),
    (lambda d: d.update(config="other"), "is a run with other settings"),
    (lambda d: d["evaluations"][3]["theta"].pop(), r"evaluations\[3\]\.theta: must be a list "
                                                   r"of 4 finite numbers"),
    (lambda d: d["evaluations"][2].update(index=7), r"evaluations\[2\]: index: must be 2"),
    (lambda d: d["evaluations"][1].update(J="1"), r"evaluations\[1\]\.J: must be a number"),
    (lambda d: d["generations"][1].update(evaluations=99), r"generations\[1\]\.evaluations: "
                                                            r"must be an integer in \[8, 13\]"),
    (lambda d: d["generations"].pop(), "generations: account for 7 evaluations, the file "
                                       "holds 13"),
    (lambda d: d["restarts"].append({"evaluations": 7, "from_index": 9, "sigma": 0.1}),
     r"restarts\[0\]\.from_index: must be an integer in \[0, 6\]"),
    (lambda d: d.update(tv_ref={"$float": "1e9"}), r'"\$float" must be "inf", "-inf" or "nan"'),
])
def test_a_bad_state_is_refused_by_field(tmp_path, edit, message):
    _mutated(tmp_path, edit)
    with pytest.raises(StateError, match=message):
        run_state.load(tmp_path, "0123456789abcdef", DIM, GAINS, TV)


@pytest.mark.parametrize("data, message", [
    (b'{"format": "cso_codegen.tune.state", "version": 1, "tv_ref": [Na', "not JSON"),
    (b'{"tv_ref": [NaN]}', "NaN is not JSON"),
    (b"\x80\x04\x95", "not UTF-8 text"),
    (b"[" * 100000 + b"]" * 100000, "nested too deeply"),
    (b"[]", "must be a JSON object"),
])
def test_a_file_that_is_not_a_state_is_refused(tmp_path, data, message):
    (tmp_path / "state.json").write_bytes(data)
    with pytest.raises(StateError, match=message):
        run_state.load(tmp_path, "x", DIM, GAINS, TV)


def test_a_replay_that_does_not_fit_the_population_is_refused(tmp_path):
    import cma

    _, state = recorded_run(generations=2, restart_after=None)
    with pytest.raises(StateError, match=r"generations\[0\]: holds 6 evaluations, the "
                                         r"population is 5"):
        run_state.rebuild(cma, state, DIM, 0.4, lambda k: {**options(k), "popsize": 5})


def test_each_evaluation_is_encoded_once_and_the_file_is_the_document(tmp_path, monkeypatch):
    """A run saves after every generation: each evaluation's JSON is made once (encoding
    all of them every time made a long run quadratic), and the file is still exactly the
    JSON of `state_document`, generation after generation."""
    _, state = recorded_run(generations=4)
    evaluations = state["evaluations"]
    reference = json.dumps(run_state.state_document(state), allow_nan=False,
                           separators=(",", ":")) + "\n"
    calls = []
    encode = run_state._encode
    monkeypatch.setattr(run_state, "_encode", lambda v: calls.append(v) or encode(v))

    def encoded():  # how many evaluations were encoded
        return sum(any(v is e for e in evaluations) for v in calls)

    partial = {**state, "evaluations": evaluations[:7]}
    run_state.save(tmp_path, partial)
    assert encoded() == 7
    partial["evaluations"] = evaluations  # the next generations recorded
    run_state.save(tmp_path, partial)
    assert encoded() == len(evaluations)
    text = (tmp_path / run_state.STATE_FILE).read_text()
    assert text == reference
    run_state.save(tmp_path, partial)  # nothing new: nothing encoded again
    assert encoded() == len(evaluations)
    assert (tmp_path / run_state.STATE_FILE).read_text() == text
    assert run_state.ENCODED not in json.loads(text)
    with pytest.raises(ValueError, match="fewer evaluations"):
        run_state.save(tmp_path, {**partial, "evaluations": evaluations[:3]})
