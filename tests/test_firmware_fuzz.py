"""Fuzzed equivalence: the compiled C against the CasADi functions it was generated from.

Hypothesis draws states, measurements, references and gains; the generated C — the model
functions through the runtime's compiled backend, the firmware API's init and step
through ctypes — must agree with the CasADi functions to 1e-12 in double precision, and
report exactly the status the CasADi outputs imply. The float build is held to float
accuracy on the same draws.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from test_firmware import ROBOT, generated_root, need, shared_api

TOL = 1e-12
FUZZ = settings(max_examples=250, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])
OK, ERR_SINGULAR, ERR_RESULT = 0, 5, 6
START_CODES = {0: 0.0, 1: 1.0}   # MEASURED, DESIRED -> manifest["controller"]["observer_start"]


@pytest.fixture(scope="module")
def folder():
    need("cc")
    return generated_root() / ROBOT


@pytest.fixture(scope="module")
def compiled(folder):
    from cso_codegen import load_robot

    return load_robot(ROBOT, backend="compiled", root=folder.parent)


@pytest.fixture(scope="module")
def apis(folder, tmp_path_factory):
    build = tmp_path_factory.mktemp("fuzz")
    return {p: shared_api(folder, p, build) for p in ("double", "single")}


def vectors(n, lo, hi):
    return st.lists(st.floats(lo, hi, allow_nan=False, allow_infinity=False), min_size=n,
                    max_size=n).map(np.array)


def joints(n=3, away=0.05):
    """q with the elbow at least ``away`` rad from the straight-arm singularity."""
    elbow = st.floats(away, np.pi - away).flatmap(
        lambda a: st.sampled_from([a, -a]))
    return st.tuples(st.floats(-np.pi, np.pi), elbow, vectors(n - 2, -np.pi, np.pi)).map(
        lambda t: np.concatenate(([t[0], t[1]], t[2])))


PORTS = {"q": joints(), "qd": vectors(3, -5.0, 5.0), "qdd": vectors(3, -50.0, 50.0),
         "tau": vectors(3, -60.0, 60.0)}


@FUZZ
@given(data=st.data())
def test_model_functions_match_casadi(compiled, a465_fns, data):
    name = data.draw(st.sampled_from(sorted(n for n in a465_fns
                                            if not n.startswith("cso_"))))
    entry = compiled.artifacts.function(name)
    args = [data.draw(PORTS[p["name"]]) for p in entry["inputs"]]
    got = compiled.functions[name](*args)
    got = got if isinstance(got, tuple) else (got,)
    want = [np.array(r) for r in a465_fns[name].call(args)]
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.reshape(g, w.shape), w, rtol=TOL, atol=TOL, err_msg=name)


def gain_vectors():
    """[Kp, Lambda_x, Lambda_z, K_beta, K_gamma (3 each), k_d, k, sign_eps], all > 0."""
    return st.tuples(vectors(17, 0.01, 50.0),
                     st.one_of(st.just(0.0), st.floats(1e-3, 1.0))).map(
        lambda t: np.concatenate((t[0], [t[1]])))


def draw_case(data, away=0.05):
    return {
        "q": data.draw(joints(away=away)), "x_d": data.draw(vectors(3, -1.0, 1.0)),
        "xd_dot": data.draw(vectors(3, -1.0, 1.0)), "xd_ddot": data.draw(vectors(3, -5.0, 5.0)),
        "gains": data.draw(gain_vectors()), "T": data.draw(st.floats(1e-4, 1e-2)),
        "state": data.draw(vectors(12, -1.0, 1.0)), "samples": data.draw(st.integers(0, 10**6)),
        "start": data.draw(st.sampled_from(sorted(START_CODES))),
    }


def start_api(api, case, min_conditioning):
    """A state initialised through the API, then set to the drawn state and sample count."""
    g = api.gains(case["gains"], case["T"], 0.0)
    state = api.State()
    ref = api.reference(case["x_d"], case["xd_dot"], case["xd_ddot"])
    status = api.init(state, g, api.vec(case["q"]), ref, case["start"])
    g.min_conditioning = min_conditioning
    return g, state, ref, status


@FUZZ
@given(data=st.data())
def test_api_init_matches_cso_law_init(apis, a465_fns, data):
    api, case = apis["double"], draw_case(data)
    g, state, _, status = start_api(api, case, 0.0)
    assert status == OK
    want = np.array(a465_fns["cso_law_init"](case["q"], case["x_d"], case["xd_dot"], case["gains"],
                                         START_CODES[case["start"]])).ravel()
    np.testing.assert_allclose(np.array(state.x), want, rtol=TOL, atol=TOL)
    assert state.samples == 0


@FUZZ
@given(data=st.data(), min_conditioning=st.floats(0.0, 0.6))
def test_api_step_matches_cso_law_step_and_reports_its_status(apis, a465_fns, data,
                                                          min_conditioning):
    api, case = apis["double"], draw_case(data, away=0.002)
    g, state, ref, status = start_api(api, case, min_conditioning)
    assert status == OK                             # init tests conditioning at threshold 0
    t = case["samples"] * case["T"]
    state.x = (api.real * api.state_size)(*case["state"])
    state.samples = case["samples"]
    state.decay = math.exp(-case["gains"][16] * t)   # the s_d decay after `samples` steps
    before = bytes(state)
    out = api.Output()
    status = api.step(state, g, api.vec(case["q"]), ref, out)
    want = dict(zip(a465_fns["cso_law_step"].name_out(), (np.array(r).ravel() for r in
                a465_fns["cso_law_step"].call([case["q"], t, case["state"], case["x_d"],
                                           case["xd_dot"], case["xd_ddot"], case["gains"],
                                           case["T"]]))))
    event(f"status {status}")
    if want["conditioning"][0] < min_conditioning:
        assert status == ERR_SINGULAR and bytes(state) == before
        assert not np.array(out.tau).any()
        return
    finite = np.isfinite(want["tau"]).all() and np.isfinite(want["state_next"]).all()
    assert status == (OK if finite else ERR_RESULT)
    if not finite:
        assert bytes(state) == before
        return
    np.testing.assert_allclose(np.array(state.x), want["state_next"], rtol=TOL, atol=TOL)
    assert state.samples == case["samples"] + 1
    decay = math.exp(-case["gains"][16] * t) * math.exp(-case["gains"][16] * case["T"])
    assert state.decay == pytest.approx(decay, rel=1e-15, abs=np.finfo(float).tiny)
    for name, value in api.outputs(out).items():
        np.testing.assert_allclose(value, want[name], rtol=TOL, atol=TOL, err_msg=name)


@FUZZ
@given(data=st.data())
def test_single_precision_step_matches_cso_law_step_to_float_accuracy(apis, a465_fns, data):
    """Away from singularities (|sin q2| >= 0.3) and with the float kernel's inputs (the
    draws rounded to float), every output but the sign()-driven sigma agrees to float
    accuracy relative to the outputs' size."""
    api, case = apis["single"], draw_case(data, away=0.3)
    g, state, ref, status = start_api(api, case, 0.0)
    assert status == OK
    state.x = (api.real * api.state_size)(*case["state"])
    t = case["samples"] * case["T"]
    state.decay = math.exp(-case["gains"][16] * t)   # rounded to float by ctypes
    out = api.Output()
    assert api.step(state, g, api.vec(case["q"]), ref, out) == OK
    rounded = {k: np.asarray(v, dtype=np.float32).astype(float) for k, v in case.items()
               if k not in ("samples", "start")}
    fn = a465_fns["cso_law_step"]
    want = dict(zip(fn.name_out(), (np.array(r).ravel() for r in fn.call(
        [rounded["q"], t, rounded["state"], rounded["x_d"], rounded["xd_dot"],
         rounded["xd_ddot"], rounded["gains"], rounded["T"]]))))
    got = api.outputs(out)
    got["state_next"] = np.array(state.x, dtype=float)
    keep = np.r_[0:6, 9:12]                        # [xhat, xhat_dot_o, s0], not sigma
    want["state_next"], got["state_next"] = want["state_next"][keep], got["state_next"][keep]
    for name, value in got.items():
        scale = 1.0 + np.abs(want[name]).max()
        np.testing.assert_allclose(value, want[name], rtol=0, atol=2e-4 * scale, err_msg=name)
