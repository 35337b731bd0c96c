"""One C entry point per call from Python: a tiny CPython extension, built once (cached).

A ctypes call of a generated ``<robot>_<fn>_eval`` costs about 0.2 µs, and copying each
numpy input into the prebound buffer another 0.25 µs (numpy's assignment machinery),
so a single call of H or of C q̇ + g cost more than Pinocchio's. ``call(fn, staging,
out, n₀, x₀[, n₁, x₁[, n₂, x₂]])`` does the copies and the call in C: each xᵢ must
expose a contiguous buffer of nᵢ doubles (a float64 numpy array); ``fn``, ``staging``
and ``out`` are addresses (of the eval function and of the binding's buffers). It
returns the eval's status; a TypeError, ValueError or BufferError means "use the numpy path"
(lists, other dtypes, strided views). Without Python's headers or a compiler,
:func:`load` gives None and the loader keeps its ctypes path.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sysconfig
import tempfile
from pathlib import Path

from .artifacts import ArtifactError, Artifacts
from .compiled import compiler, shared_library

MODULE = "cso_fastcall"

SOURCE = r"""
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

typedef int (*eval_fn)(const double *, double *);

static PyObject *call(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    eval_fn fn;
    char *staging;
    double *out;
    Py_ssize_t k, offset = 0;
    int status;
    (void)self;
    if (nargs < 5 || (nargs - 3) % 2 != 0) {
        PyErr_SetString(PyExc_TypeError, "call(fn, staging, out, n0, x0, ...)");
        return NULL;
    }
    fn = (eval_fn)PyLong_AsVoidPtr(args[0]);
    staging = (char *)PyLong_AsVoidPtr(args[1]);
    out = (double *)PyLong_AsVoidPtr(args[2]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    for (k = 3; k < nargs; k += 2) {
        Py_buffer view;
        Py_ssize_t n = PyLong_AsSsize_t(args[k]);
        if (n < 0 && PyErr_Occurred()) {
            return NULL;
        }
        if (PyObject_GetBuffer(args[k + 1], &view, PyBUF_ANY_CONTIGUOUS | PyBUF_FORMAT) != 0) {
            return NULL;
        }
        if (view.itemsize != (Py_ssize_t)sizeof(double)
                || view.len != n * (Py_ssize_t)sizeof(double)
                || (view.format != NULL && strcmp(view.format, "d") != 0)) {
            PyBuffer_Release(&view);
            PyErr_SetString(PyExc_TypeError, "input is not a vector of doubles of the right size");
            return NULL;
        }
        memcpy(staging + offset, view.buf, (size_t)view.len);
        offset += view.len;
        PyBuffer_Release(&view);
    }
    status = fn((const double *)staging, out);
    return PyLong_FromLong(status);
}

static PyMethodDef methods[] = {
    {"call", (PyCFunction)(void (*)(void))call, METH_FASTCALL, "copy the inputs, call fn"},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cso_fastcall", NULL, -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cso_fastcall(void)
{
    return PyModule_Create(&module);
}
"""

_LOADED: dict[str, object] = {}


def load():
    """The extension module (built on first use, cached by content), or None."""
    if "module" in _LOADED:
        return _LOADED["module"]
    module = None
    include = sysconfig.get_paths().get("include")
    if compiler() is not None and include and (Path(include) / "Python.h").is_file():
        try:
            with tempfile.TemporaryDirectory() as folder:
                (Path(folder) / f"{MODULE}.c").write_text(SOURCE)
                path = shared_library(Artifacts(Path(folder), {"robot": MODULE}),
                                      ("-I", include))
            loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
            spec = importlib.util.spec_from_file_location(MODULE, str(path), loader=loader)
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
        except (ArtifactError, ImportError, OSError):
            module = None
    _LOADED["module"] = module
    return module
