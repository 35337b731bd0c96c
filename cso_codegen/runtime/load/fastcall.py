"""One C entry point per call from Python: a tiny CPython extension, built once (cached).

A ctypes call of a generated ``<robot>_<fn>_eval`` costs about 0.2 µs, copying each
numpy input into a prebound buffer another 0.25 µs (numpy's assignment machinery), and
``out.copy()`` of the result 0.35 µs, so a single call of H or of C q̇ + g cost more than
Pinocchio's. ``Eval(fn, staging, sizes, rows, cols, fallback, fail)`` is a callable object
that does all of it in C (vectorcall, no argument tuple):

- each input must be a float64 numpy array, C-contiguous, aligned, native byte order,
  with ``sizes[i]`` elements (any shape); its numbers are copied into the staging
  buffer at address ``staging``;
- the result is a new float64 array, shape ``(rows,)`` or, for ``cols > 1``,
  ``(rows, cols)`` in column-major order (as CasADi stores matrices), which the eval at
  address ``fn`` (``int fn(const double *in, double *out)``) writes into directly: one
  allocation per call;
- any other argument (a list, a scalar, float32, a strided view, a wrong count or a
  keyword) goes to ``fallback(*args)``, the numpy path, which converts or raises;
- a non-zero status of the eval calls ``fail(status)``, which raises.

Without Python's or numpy's headers or a compiler, :func:`load` gives None and the loader
keeps its numpy path.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from .artifacts import ArtifactError, Artifacts
from .compiled import compiler, shared_library

MODULE = "cso_fastcall"

SOURCE = r"""
#define PY_SSIZE_T_CLEAN
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <Python.h>
#include <stddef.h>
#include <string.h>
#include <numpy/arrayobject.h>

#define MAX_INPUTS 3

typedef int (*eval_fn)(const double *, double *);

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    eval_fn fn;
    char *staging;
    Py_ssize_t n_inputs;
    Py_ssize_t sizes[MAX_INPUTS];
    npy_intp dims[2];
    int ndim;
    PyObject *fallback;
    PyObject *fail;
} EvalObject;

static int usable(PyObject *x, Py_ssize_t size)
{
    PyArrayObject *a;
    if (!PyArray_Check(x)) {
        return 0;
    }
    a = (PyArrayObject *)x;
    return PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISCARRAY_RO(a) && PyArray_ISNOTSWAPPED(a)
           && PyArray_SIZE(a) == size;
}

static PyObject *eval_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf,
                                 PyObject *kwnames)
{
    EvalObject *self = (EvalObject *)callable;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf), k, offset = 0;
    PyObject *result, *status_obj;
    int status;
    if (nargs != self->n_inputs || (kwnames != NULL && PyTuple_GET_SIZE(kwnames) != 0)) {
        return PyObject_Vectorcall(self->fallback, args, nargsf, kwnames);
    }
    for (k = 0; k < nargs; ++k) {
        if (!usable(args[k], self->sizes[k])) {
            return PyObject_Vectorcall(self->fallback, args, nargsf, kwnames);
        }
    }
    for (k = 0; k < nargs; ++k) {
        size_t bytes = (size_t)self->sizes[k] * sizeof(double);
        memcpy(self->staging + offset, PyArray_DATA((PyArrayObject *)args[k]), bytes);
        offset += (Py_ssize_t)bytes;
    }
    result = PyArray_EMPTY(self->ndim, self->dims, NPY_DOUBLE, self->ndim == 2);
    if (result == NULL) {
        return NULL;
    }
    status = self->fn((const double *)self->staging,
                      (double *)PyArray_DATA((PyArrayObject *)result));
    if (status == 0) {
        return result;
    }
    Py_DECREF(result);
    status_obj = PyObject_CallFunction(self->fail, "i", status);
    Py_XDECREF(status_obj);
    if (!PyErr_Occurred()) {
        PyErr_Format(PyExc_RuntimeError, "eval returned %d", status);
    }
    return NULL;
}

static PyObject *eval_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    PyObject *fn, *staging, *sizes, *fallback, *fail;
    Py_ssize_t rows, cols, k;
    EvalObject *self;
    static char *names[] = {"fn", "staging", "sizes", "rows", "cols", "fallback", "fail",
                            NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOO!nnOO", names, &fn, &staging,
                                     &PyTuple_Type, &sizes, &rows, &cols, &fallback, &fail)) {
        return NULL;
    }
    if (PyTuple_GET_SIZE(sizes) < 1 || PyTuple_GET_SIZE(sizes) > MAX_INPUTS || rows < 1
            || cols < 1 || !PyCallable_Check(fallback) || !PyCallable_Check(fail)) {
        PyErr_SetString(PyExc_ValueError,
                        "Eval: 1 to 3 input sizes, rows and cols >= 1, callables");
        return NULL;
    }
    self = (EvalObject *)type->tp_alloc(type, 0);
    if (self == NULL) {
        return NULL;
    }
    self->vectorcall = eval_vectorcall;
    self->fn = (eval_fn)PyLong_AsVoidPtr(fn);
    self->staging = (char *)PyLong_AsVoidPtr(staging);
    self->n_inputs = PyTuple_GET_SIZE(sizes);
    for (k = 0; k < self->n_inputs; ++k) {
        self->sizes[k] = PyLong_AsSsize_t(PyTuple_GET_ITEM(sizes, k));
    }
    if (PyErr_Occurred()) {
        Py_DECREF(self);
        return NULL;
    }
    self->ndim = cols > 1 ? 2 : 1;
    self->dims[0] = (npy_intp)rows;
    self->dims[1] = (npy_intp)cols;
    Py_INCREF(fallback);
    self->fallback = fallback;
    Py_INCREF(fail);
    self->fail = fail;
    return (PyObject *)self;
}

static void eval_dealloc(EvalObject *self)
{
    Py_XDECREF(self->fallback);
    Py_XDECREF(self->fail);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyTypeObject EvalType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "cso_fastcall.Eval",
    .tp_basicsize = sizeof(EvalObject),
    .tp_dealloc = (destructor)eval_dealloc,
    .tp_vectorcall_offset = offsetof(EvalObject, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_doc = "Eval(fn, staging, sizes, rows, cols, fallback, fail): one generated eval",
    .tp_new = eval_new,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "cso_fastcall", NULL, -1, NULL,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_cso_fastcall(void)
{
    PyObject *m;
    import_array();
    if (PyType_Ready(&EvalType) < 0) {
        return NULL;
    }
    m = PyModule_Create(&module);
    if (m == NULL) {
        return NULL;
    }
    Py_INCREF(&EvalType);
    if (PyModule_AddObject(m, "Eval", (PyObject *)&EvalType) < 0) {
        Py_DECREF(&EvalType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
"""

_LOADED: dict[str, object] = {}


def load():
    """The extension module (built on first use, cached by content), or None."""
    if "module" in _LOADED:
        return _LOADED["module"]
    module = None
    include = sysconfig.get_paths().get("include")
    numpy_include = np.get_include()
    if (compiler() is not None and include and (Path(include) / "Python.h").is_file()
            and (Path(numpy_include) / "numpy" / "arrayobject.h").is_file()):
        # numpy's version is in the flags, so the cache key changes with its ABI.
        flags = ("-I", include, "-I", numpy_include,
                 "-DCSO_NUMPY_" + np.__version__.replace(".", "_").replace("+", "_"))
        try:
            with tempfile.TemporaryDirectory() as folder:
                (Path(folder) / f"{MODULE}.c").write_text(SOURCE)
                path = shared_library(Artifacts(Path(folder), {"robot": MODULE}), flags)
            loader = importlib.machinery.ExtensionFileLoader(MODULE, str(path))
            spec = importlib.util.spec_from_file_location(MODULE, str(path), loader=loader)
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
        except (ArtifactError, ImportError, OSError):
            module = None
    _LOADED["module"] = module
    return module
