"""The single-call path of compiled functions: one C entry point per call (fastcall),
the numpy fallback for other inputs, and the same numbers as the serialized backend."""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path

import numpy as np
import pytest
from generated_robots import load_shipped
from toolchain import needs_compiler

from cso_codegen.runtime.load import fastcall
from cso_codegen.runtime.load.artifacts import Artifacts
from cso_codegen.runtime.load.compiled import shared_library

#: the fast path is a C extension built with the compiler, over the compiled backend
pytestmark = needs_compiler


@pytest.fixture(scope="module")
def robots():
    return load_shipped("a465")[1], load_shipped("a465", backend="serialized")[1]


def test_extension_builds_here():
    assert fastcall.load() is not None


def test_fast_path_equals_the_serialized_functions(robots, rng):
    compiled, serialized = robots
    for _ in range(5):
        q, qd, qdd = rng.normal(size=(3, 6))
        for name, args in (("inertia", (q,)), ("nonlinear_effects", (q, qd)),
                           ("inverse_dynamics", (q, qd, qdd)), ("jacobian_inv", (q,))):
            ours = getattr(compiled, name)(*args)
            np.testing.assert_allclose(ours, getattr(serialized, name)(*args),
                                       rtol=1e-12, atol=1e-12)
    H = compiled.inertia(q)
    assert H.shape == (6, 6) and H is not compiled.inertia(q)  # a fresh array per call
    J, Ji = compiled.jacobian(q), compiled.jacobian_inv(q)
    np.testing.assert_allclose(J @ Ji, np.eye(6), atol=1e-10)  # column-major kept


def test_other_inputs_take_the_numpy_path(robots, rng):
    compiled, _ = robots
    q = rng.normal(size=6)
    ref = compiled.inertia(q)
    np.testing.assert_array_equal(compiled.inertia(list(q)), ref)          # a list
    np.testing.assert_array_equal(compiled.inertia(q.astype(np.float32).astype(float)),
                                  compiled.inertia(q.astype(np.float32)))  # float32
    wide = np.zeros(12)
    wide[::2] = q
    np.testing.assert_array_equal(compiled.inertia(wide[::2]), ref)       # strided
    with pytest.raises(ValueError):
        compiled.inertia(np.zeros(5))
    with pytest.raises(TypeError):
        compiled.inertia(q, q)


def test_the_extension_copies_the_inputs_and_calls_the_eval(robots, rng):
    """The C of fastcall itself (the loader falls back to numpy for other inputs, so the
    comparisons above would pass even if the fast path never ran): H of a465 through an
    ``Eval`` on the library's own eval, its fallback for other inputs, and its refusals."""
    compiled, serialized = robots
    ext = fastcall.load()
    entry = ctypes.cast(compiled.library.a465_inertia_eval, ctypes.c_void_p).value
    staging = np.zeros(6)
    fallen, failures = [], []

    def fallback(*args, **kwargs):
        fallen.append(args or kwargs)
        return "fallback"

    H = ext.Eval(entry, staging.ctypes.data, (6,), 6, 6, fallback, failures.append)
    q = rng.normal(size=6)
    out = H(q)
    np.testing.assert_array_equal(staging, q)
    assert out.shape == (6, 6) and out.flags.f_contiguous and out is not H(q)
    np.testing.assert_allclose(out, serialized.inertia(q), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(H(q.reshape(2, 3)), out)  # any C-contiguous shape
    assert not fallen and not failures
    wide = np.zeros(12)
    wide[::2] = q
    for bad in ((q[:5],), (q.astype(np.float32),), ([float(v) for v in q],), (wide[::2],),
                (q, q), (), (q.astype(">f8"),)):
        assert H(*bad) == "fallback"
    assert len(fallen) == 7 and fallen[1][0].dtype == np.float32
    assert H(q=q) == "fallback" and fallen[-1] == {"q": q}  # keywords too


def test_a_failing_eval_calls_fail_with_its_status(rng):
    """A non-zero status reaches ``fail``; the result is dropped. The eval here is a C
    function of the test's own that returns 7 (built with the project's compiler)."""
    ext = fastcall.load()
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "seven.c").write_text(
            "int seven_eval(const double *in, double *out) "
            "{ out[0] = in[0]; return 7; }\n")
        lib = ctypes.CDLL(str(shared_library(Artifacts(Path(folder), {"robot": "seven"}))))
    entry = ctypes.cast(lib.seven_eval, ctypes.c_void_p).value
    staging, statuses = np.zeros(1), []

    def fail(status):
        statuses.append(status)
        raise RuntimeError(f"status {status}")

    f = ext.Eval(entry, staging.ctypes.data, (1,), 1, 1, lambda *a: None, fail)
    with pytest.raises(RuntimeError, match="status 7"):
        f(np.array([2.5]))
    assert statuses == [7] and staging[0] == 2.5
    with pytest.raises(ValueError):
        ext.Eval(entry, staging.ctypes.data, (), 1, 1, fail, fail)  # no input
