"""The single-call path of compiled functions: one C entry point per call (fastcall),
the numpy fallback for other inputs, and the same numbers as the serialized backend."""

from __future__ import annotations

import numpy as np
import pytest
from generated_robots import load_shipped
from toolchain import needs_compiler

from cso_codegen.runtime import fastcall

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
    """The C of fastcall itself (the loader falls back to numpy on any TypeError, so the
    comparisons above pass even when the fast path never runs): H of a465 through
    ``call`` on the library's own eval, and its refusals."""
    import ctypes

    compiled, serialized = robots
    ext = fastcall.load()
    entry = ctypes.cast(compiled.library.a465_inertia_eval, ctypes.c_void_p).value
    staging, out = np.zeros(6), np.full(36, np.nan)
    q = rng.normal(size=6)
    status = ext.call(entry, staging.ctypes.data, out.ctypes.data, 6, q)
    assert status == 0
    np.testing.assert_array_equal(staging, q)
    np.testing.assert_allclose(out.reshape(6, 6, order="F"), serialized.inertia(q),
                               rtol=1e-12, atol=1e-12)
    for bad in (q[:5], q.astype(np.float32), [float(v) for v in q]):
        with pytest.raises(TypeError):
            ext.call(entry, staging.ctypes.data, out.ctypes.data, 6, bad)
