"""The resumable state of a `tune` run: ``state.json``, plain numbers, checked before use.

A pickle runs code when it is read (a ``__reduce__`` that calls ``os.system`` runs before
any check could refuse it), so the state is JSON, and nothing in it is executed or
imported: the run's records (every evaluation's θ and objective, the generations, the
restarts) and nothing of the optimiser's internals. CMA-ES is rebuilt from them by
replaying the search (`rebuild`): a new strategy with the run's options, and per
recorded generation one ``ask`` (which keeps cma's sampler and counters in step) and a
``tell`` of the recorded θ and J. cma's update is deterministic, so the rebuilt mean,
step and covariance are those of the run that wrote the file.

`load` reads at most MAX_STATE_BYTES, parses strict JSON (non-finite numbers are
written tagged, ``{"$float": "inf"}``), and checks every field (`StateError` names the
file, the field and the rule; tune exits 2). A ``state.pkl`` of an older version is
never read: it is refused with a message that says so.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

STATE_FILE = "state.json"
LEGACY_FILE = "state.pkl"
FORMAT = "cso_codegen.tune.state"
VERSION = 1
MAX_STATE_BYTES = 512 << 20  # 512 MiB: ~10⁵ evaluations of a six-axis arm
_KEYS = {"format", "version", "config", "tv_ref", "evaluations", "generations", "restarts",
         "calibrated"}


class StateError(ValueError):
    """A state file that cannot be resumed; the message names the file, field and rule."""


def _encode(value):
    """``value`` with every non-finite float as {"$float": text} (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    if isinstance(value, np.ndarray):
        return _encode(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else {"$float": repr(v)}
    return value


def _decode(obj: dict):
    if set(obj) == {"$float"}:
        text = obj["$float"]
        if text not in ("inf", "-inf", "nan"):
            raise StateError(f'"$float" must be "inf", "-inf" or "nan", got {text!r:.40}')
        return float(text)
    return obj


def _refuse_constant(name: str):
    raise StateError(f"{name} is not JSON (a non-finite number is written as "
                     f'{{"$float": "{name.lower()}"}})')


def state_document(state: dict) -> dict:
    """The JSON document of a tune state (the optimiser's pickle, "es", left out)."""
    doc = {"format": FORMAT, "version": VERSION}
    for key in sorted(_KEYS - {"format", "version"}):
        if key in state:
            doc[key] = state[key]
    doc.setdefault("calibrated", False)
    doc.setdefault("restarts", [])
    return _encode(doc)


# The key of a state dict that holds its evaluations' JSON texts, encoded once each: a run
# saves after every generation, and encoding every evaluation each time made a tune run
# quadratic (a Panda run: 5 s per save at 1,241 evaluations, about 1 s of runs per
# generation). Recorded evaluations are never changed, so a text stays right.
ENCODED = "_encoded_evaluations"
# stands for the evaluations in the document's text; a control character cannot appear
# unescaped in JSON text, so no other string of the document matches it
_PLACEHOLDER = "\u0001evaluations\u0001"


def document_text(state: dict) -> str:
    """The JSON text of `state_document`, each evaluation encoded once (`ENCODED`)."""
    evaluations = state.get("evaluations", [])
    encoded = state.setdefault(ENCODED, [])
    if len(encoded) > len(evaluations):
        raise ValueError("state: fewer evaluations than were saved before")
    for e in evaluations[len(encoded):]:
        encoded.append(json.dumps(_encode(e), allow_nan=False, separators=(",", ":")))
    doc = state_document({**state, "evaluations": _PLACEHOLDER})
    text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
    head, tail = text.split(json.dumps(_PLACEHOLDER))
    return head + "[" + ",".join(encoded) + "]" + tail


def save(out: Path, state: dict) -> Path:
    """``state`` to out/state.json through a temporary file, fsynced and renamed (a kill
    leaves the old file); the temporary file is removed if the write fails."""
    path = Path(out) / STATE_FILE
    tmp = path.with_name(f".{STATE_FILE}.tmp-{os.getpid()}")
    text = document_text(state)
    try:
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(text + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return path


def _finite_list(value, where: str, length: int | None = None) -> list[float]:
    ok = (isinstance(value, list) and all(isinstance(v, (int, float))
                                          and not isinstance(v, bool) and math.isfinite(v)
                                          for v in value))
    if not ok or (length is not None and len(value) != length):
        count = f"{length} " if length is not None else ""
        raise StateError(f"{where}: must be a list of {count}finite numbers")
    return [float(v) for v in value]


def _int(value, where: str, low: int, high: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
        raise StateError(f"{where}: must be an integer in [{low}, {high}], got "
                         f"{value!r:.40}")
    return value


def check(doc, name: str, config: str, dim: int, n_gains: int, n_tv: int) -> dict:
    """The state of ``doc`` (parsed JSON) after every check, or `StateError`."""
    if not isinstance(doc, dict):
        raise StateError(f"{name}: must be a JSON object (a tune state)")
    if doc.get("format") != FORMAT:
        raise StateError(f"{name}: format: must be {FORMAT!r} (not a tune state)")
    if doc.get("version") != VERSION:
        raise StateError(f"{name}: version: must be {VERSION}, got {doc.get('version')!r:.40}")
    unknown = sorted(set(doc) - _KEYS)
    missing = sorted(_KEYS - set(doc))
    if unknown or missing:
        raise StateError(f"{name}: " + (f"unknown field {unknown[0]!r}" if unknown
                                        else f"missing field {missing[0]!r}"))
    if doc["config"] != config:
        raise StateError(f"{name} is a run with other settings (robot, experiment, "
                         f"scenarios, seed or options differ)")
    _finite_list(doc["tv_ref"], f"{name}: tv_ref", n_tv)
    if not isinstance(doc["calibrated"], bool):
        raise StateError(f"{name}: calibrated: must be true or false")
    evaluations = doc["evaluations"]
    if not isinstance(evaluations, list) or not evaluations:
        raise StateError(f"{name}: evaluations: must be a non-empty list")
    for i, e in enumerate(evaluations):
        where = f"{name}: evaluations[{i}]"
        if not isinstance(e, dict):
            raise StateError(f"{where}: must be an object")
        if e.get("index") != i or isinstance(e.get("index"), bool):
            raise StateError(f"{where}: index: must be {i}")
        _finite_list(e.get("theta"), f"{where}.theta", dim)
        _finite_list(e.get("gain_vector"), f"{where}.gain_vector", n_gains)
        J = e.get("J")
        if not isinstance(J, (int, float)) or isinstance(J, bool) or math.isnan(J):
            raise StateError(f"{where}.J: must be a number")
        if not isinstance(e.get("feasible"), bool):
            raise StateError(f"{where}.feasible: must be true or false")
    count = len(evaluations)
    last = 1
    for i, g in enumerate(doc["generations"] if isinstance(doc["generations"], list)
                          else [None]):
        where = f"{name}: generations[{i}]"
        if not isinstance(g, dict):
            raise StateError(f"{where}: must be an object")
        last = _int(g.get("evaluations"), f"{where}.evaluations", last + 1, count)
    if last != count:
        raise StateError(f"{name}: generations: account for {last} evaluations, the file "
                         f"holds {count}")
    ends = {g["evaluations"] for g in doc["generations"]}
    if not isinstance(doc["restarts"], list):
        raise StateError(f"{name}: restarts: must be a list")
    for i, r in enumerate(doc["restarts"]):
        where = f"{name}: restarts[{i}]"
        if not isinstance(r, dict):
            raise StateError(f"{where}: must be an object")
        at = _int(r.get("evaluations"), f"{where}.evaluations", 2, count)
        if at not in ends:
            raise StateError(f"{where}.evaluations: must end a generation, got {at}")
        _int(r.get("from_index"), f"{where}.from_index", 0, at - 1)
        sigma = r.get("sigma")
        if (not isinstance(sigma, (int, float)) or isinstance(sigma, bool)
                or not (math.isfinite(sigma) and sigma > 0)):
            raise StateError(f"{where}.sigma: must be a finite number > 0")
    return {key: doc[key] for key in _KEYS - {"format", "version"}} | {"es": None}


def load(out: Path, config: str, dim: int, n_gains: int, n_tv: int) -> dict:
    """The checked state of the run in ``out`` (see `check`), or `StateError`."""
    path = Path(out) / STATE_FILE
    legacy = Path(out) / LEGACY_FILE
    if not path.is_file() and legacy.exists():
        raise StateError(f"{legacy}: a pickled state of an older version is not read "
                         f"(unpickling can run code); start the run again without --resume")
    try:
        size = path.stat().st_size
        if size > MAX_STATE_BYTES:
            raise StateError(f"{path}: {size} bytes, larger than the "
                             f"{MAX_STATE_BYTES >> 20} MiB a state may have")
        with open(path, "rb") as handle:
            data = handle.read(MAX_STATE_BYTES + 1)
    except OSError as exc:
        raise StateError(f"cannot read {path} ({exc.strerror or exc})") from None
    try:
        doc = json.loads(data.decode("utf-8"), object_hook=_decode,
                         parse_constant=_refuse_constant)
    except UnicodeDecodeError as exc:
        raise StateError(f"{path}: not UTF-8 text (byte at offset {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise StateError(f"{path}: not JSON ({exc.msg}: line {exc.lineno} column "
                         f"{exc.colno})") from None
    except (StateError, RecursionError) as exc:
        text = str(exc) if isinstance(exc, StateError) else "nested too deeply"
        raise StateError(f"{path}: {text}") from None
    return check(doc, str(path), config, dim, n_gains, n_tv)


@dataclass(frozen=True)
class GroupedStage:
    """The grouped first stage of a run (tune's ``GROUPED_*``): CMA-ES over ``dim``
    log-gains φ (θ's of one gain name alike, ``phi`` reads φ back from a θ) with cma's
    ``options``, for the generations that start before evaluation ``end``; then the full
    search from the best set so far with the step ``then_sigma``."""

    dim: int
    end: int
    phi: Callable
    options: dict
    then_sigma: float


def best_evaluation(evaluations: list[dict]) -> dict:
    """The evaluation of least J (the first of equals): where a stage or restart starts."""
    return min(evaluations, key=lambda e: e["J"])


def first_strategy(cma, dim: int, sigma: float, options, stage: GroupedStage | None):
    """The run's first CMA-ES, at θ = 0 (φ = 0 in the grouped stage, if the run has one)."""
    if stage is not None:
        return cma.CMAEvolutionStrategy(np.zeros(stage.dim), sigma, stage.options)
    return cma.CMAEvolutionStrategy(np.zeros(dim), sigma, options(0))


def full_search(cma, evaluations: list[dict], stage: GroupedStage, options):
    """The CMA-ES over every log-gain that follows the grouped stage: at the best set so
    far, with the stage's ``then_sigma``."""
    best = best_evaluation(evaluations)
    return cma.CMAEvolutionStrategy(np.asarray(best["theta"], dtype=float), stage.then_sigma,
                                    options(0))


def rebuild(cma, state: dict, dim: int, sigma: float, options, name: str = STATE_FILE,
            stage: GroupedStage | None = None):
    """CMA-ES as the run left it, replayed from its records (module docstring).

    ``options(restarts)`` gives cma's options of the strategy after that many restarts
    (tune's `_cma_options`); ``stage``: the run's grouped first stage, if it has one
    (its generations are told φ; at its end the full search starts as `tune` starts
    it). Returns the strategy."""
    evaluations = state["evaluations"]
    restarts = {r["evaluations"]: (k, r) for k, r in enumerate(state["restarts"])}
    try:
        grouped = stage is not None
        es = first_strategy(cma, dim, sigma, options, stage)
        start = 1  # evaluation 0 is the first guess, never told
        for i, g in enumerate(state["generations"]):
            end = g["evaluations"]
            told = evaluations[start:end]
            if len(told) != es.popsize:
                raise StateError(f"{name}: generations[{i}]: holds {len(told)} evaluations, the "
                                 f"population is {es.popsize}")
            if (g.get("stage") == "grouped") != grouped:
                raise StateError(f"{name}: generations[{i}].stage: must be "
                                 f"{'grouped' if grouped else 'absent (the full search)'}")
            es.ask()
            if grouped:
                es.tell([stage.phi(e["theta"]) for e in told], [float(e["J"]) for e in told])
                if end >= stage.end:
                    es = full_search(cma, evaluations[:end], stage, options)
                    grouped = False
                start = end
                continue
            es.tell([np.asarray(e["theta"], dtype=float) for e in told],
                    [float(e["J"]) for e in told])
            if end in restarts:
                k, r = restarts[end]
                es = cma.CMAEvolutionStrategy(
                    np.asarray(evaluations[r["from_index"]]["theta"], dtype=float),
                    r["sigma"], options(k + 1))
            start = end
    except StateError:
        raise
    except (ValueError, ArithmeticError, IndexError, TypeError) as exc:
        raise StateError(f"{name}: the recorded search does not replay in cma "
                         f"{getattr(cma, '__version__', '?')} ({type(exc).__name__}: "
                         f"{exc})") from None
    return es
