"""`load_robot`: the generated functions of a robot as numpy-in, numpy-out callables.

Two backends behind one interface:

- ``"compiled"``: the generated C built into a shared library (cached) and called through
  ctypes with preallocated buffers — the hot path (sub-microsecond per call);
- ``"serialized"``: the CasADi serialization, no compiler needed (~70 µs per call).

``"auto"`` takes the compiled one when it can be had, and otherwise says once why it
uses the serialized one (no compiler, a failing one, an unwritable cache). Either way the
files used are checked against the sha256 of the manifest, and the compiled library's
port shapes (CasADi's ``_n_in``/``_n_out``/``_sparsity_*``) against the manifest's, so
a manifest that disagrees with the C is refused before any buffer is sized from it.
"""

from __future__ import annotations

import ctypes

import numpy as np

from .artifacts import ArtifactError, Artifacts, find_artifacts
from .compiled import CompilerUnavailable, load_library, notice

BACKENDS = ("auto", "compiled", "serialized")


def _shape(value) -> tuple[int, int]:
    rows, cols = (int(v) for v in value)
    if rows < 0 or cols < 0:
        raise ValueError(f"negative shape {value!r}")
    return rows, cols


def _sparsity(lib: ctypes.CDLL, symbol: str, side: str, i: int) -> tuple[int, int]:
    """(rows, cols) of port ``i`` from CasADi's compact sparsity; dense ports only."""
    fn = getattr(lib, f"{symbol}_sparsity_{side}")
    fn.argtypes, fn.restype = (ctypes.c_longlong,), ctypes.POINTER(ctypes.c_longlong)
    sp = fn(i)
    if not sp:
        raise ArtifactError(f"{symbol}: no sparsity for {side}put {i}")
    rows, cols = int(sp[0]), int(sp[1])
    if int(sp[2]) != 1 and rows * cols:  # compact dense form: [rows, cols, 1]
        raise ArtifactError(f"{symbol}: {side}put {i} is sparse; only dense ports are "
                            f"supported")
    return rows, cols


def check_ports(lib: ctypes.CDLL, ports: _Ports, folder) -> None:
    """The manifest's ports of one function against the compiled library's own."""
    where = f"{folder}/manifest.json: function {ports.name}"
    for side, layout in (("in", ports.inputs), ("out", ports.outputs)):
        try:
            count = getattr(lib, f"{ports.symbol}_n_{side}")
        except AttributeError:
            raise ArtifactError(f"{where}: symbol {ports.symbol} is not in the compiled "
                                f"library") from None
        count.argtypes, count.restype = (), ctypes.c_longlong
        if int(count()) != len(layout):
            raise ArtifactError(f"{where}: lists {len(layout)} {side}puts, the compiled C "
                                f"has {int(count())}; regenerate with `python -m derive`")
        for i, (name, shape) in enumerate(layout):
            real = _sparsity(lib, ports.symbol, side, i)
            if real != shape:
                raise ArtifactError(f"{where}: {side}put {name} has shape {list(shape)}, "
                                    f"the compiled C {list(real)}; regenerate with "
                                    f"`python -m derive`")


class _Ports:
    """Input/output layout of one function, from the manifest."""

    def __init__(self, entry: dict):
        try:
            self.name = str(entry["name"])
            self.symbol = str(entry["symbol"])
            self.inputs = [(str(p["name"]), _shape(p["shape"])) for p in entry["inputs"]]
            self.outputs = [(str(p["name"]), _shape(p["shape"])) for p in entry["outputs"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"manifest.json: functions: entry {entry!r:.80}: malformed "
                                f"({type(exc).__name__}: {exc})") from None
        self.in_sizes = [r * c for _, (r, c) in self.inputs]
        self.out_sizes = [r * c for _, (r, c) in self.outputs]
        self.in_offsets = np.concatenate(([0], np.cumsum(self.in_sizes))).astype(int)
        self.out_offsets = np.concatenate(([0], np.cumsum(self.out_sizes))).astype(int)

    def check_args(self, args) -> None:
        if len(args) != len(self.inputs):
            names = ", ".join(n for n, _ in self.inputs)
            raise TypeError(f"{self.name}() takes {len(self.inputs)} arguments ({names}), "
                            f"got {len(args)}")

    def unpack(self, flat: np.ndarray):
        """Flat output (…, out_size) → one array per output, column-major matrices.

        The arrays are views of ``flat``, which every caller allocates afresh per call:
        no copy (for a batch of 10k six-axis H, the copy cost more than the C).
        """
        outs = []
        for (_, (rows, cols)), lo, hi in zip(self.outputs, self.out_offsets[:-1],
                                             self.out_offsets[1:]):
            part = flat[..., lo:hi]
            if cols == 1:
                outs.append(part)
            else:
                shape = part.shape[:-1] + (cols, rows)
                outs.append(np.swapaxes(part.reshape(shape), -1, -2))
        return outs[0] if len(outs) == 1 else tuple(outs)

    def pack_batch(self, args) -> np.ndarray:
        """Inputs of a batch → (N, in_size) C-order, every input checked by `batch_rows`
        (both backends take this path, so a wrong shape is refused the same way)."""
        self.check_args(args)
        arrays = []
        count = None
        for (name, (rows, cols)), arg in zip(self.inputs, args):
            a = batch_rows(self.name, name, rows, cols, arg)
            if count is not None and a.shape[0] != count:
                raise InputShapeError(f"{self.name}.batch: input {name} has {a.shape[0]} "
                                      f"states, the first input {count}")
            count = a.shape[0]
            arrays.append(a)
        return np.ascontiguousarray(np.hstack(arrays))


class InputShapeError(ValueError):
    """A batch input whose shape is not the manifest's; the message names the function,
    the input, the shapes it may have and the one it had."""


def batch_rows(function: str, name: str, rows: int, cols: int, arg) -> np.ndarray:
    """One batch input as (N, rows·cols), column-major per state, or `InputShapeError`.

    The rule: (N, size) or, for a matrix port, (N, rows, cols) for N ≥ 1 states, or one
    state as (size,) (a matrix port also as (rows, cols)); size = rows·cols; a scalar
    port also takes (N,). Anything
    else is refused before any C reads it: the C reads N·size numbers (an (1,) array
    for a 3-vector port once read past its buffer)."""
    a = np.asarray(arg, dtype=float)
    size = rows * cols
    shape = tuple(a.shape)
    if a.ndim == 1 and (shape == (size,) or (size == 1 and shape[0] >= 1)):
        return a.reshape(-1, size)
    if cols > 1 and shape == (rows, cols):
        return np.swapaxes(a, -1, -2).reshape(1, size)
    if a.ndim == 2 and shape[1] == size and shape[0] >= 1:
        return a
    if cols > 1 and a.ndim == 3 and shape[1:] == (rows, cols) and shape[0] >= 1:
        return np.swapaxes(a, -1, -2).reshape(shape[0], size)
    allowed = (f"(N, {size}) or (N, {rows}, {cols}), N >= 1, or one state as ({size},) or "
               f"({rows}, {cols})" if cols > 1 else
               f"(N, {size}) with N >= 1, or one state as ({size},)"
               + (" or (N,)" if size == 1 else ""))
    raise InputShapeError(f"{function}.batch: input {name}: must have shape {allowed}; "
                          f"got {shape}")


class Binding:
    """Buffers of one user of a compiled function, so that a call copies numbers only.

    ``inputs``/``outputs`` are views (shaped as the manifest says, matrices column-major)
    into the flat ``input``/``output`` arrays; `call()` evaluates input → output. Each
    binding owns its buffers: two controllers on one robot never share numbers.
    """

    def __init__(self, fn: CompiledFunction):
        ports = fn.ports
        self.ports = ports
        self.input = np.zeros(int(ports.in_offsets[-1]))
        self.output = np.zeros(int(ports.out_offsets[-1]))
        self.inputs = self._views(self.input, ports.inputs, ports.in_offsets)
        self.outputs = self._views(self.output, ports.outputs, ports.out_offsets)
        self.output_slices = tuple(slice(int(lo), int(hi)) for lo, hi in
                                   zip(ports.out_offsets[:-1], ports.out_offsets[1:]))
        # The pointers as ctypes objects, made once: a call converts nothing.
        self._args = (ctypes.c_void_p(self.input.ctypes.data),
                      ctypes.c_void_p(self.output.ctypes.data))
        self._eval = fn._eval

    @staticmethod
    def _views(flat: np.ndarray, layout, offsets) -> tuple[np.ndarray, ...]:
        views = []
        for (_, (rows, cols)), lo, hi in zip(layout, offsets[:-1], offsets[1:]):
            view = flat[lo:hi]
            views.append(view if cols == 1 else view.reshape(cols, rows).T)
        return tuple(views)

    def call(self) -> None:
        """Evaluate into the bound output arrays; `ArtifactError` on a non-zero status."""
        status = self._eval(*self._args)
        if status != 0:
            raise ArtifactError(f"{self.ports.symbol}_eval returned {status}")


def _single_call(binding: Binding, install):
    """f(*inputs) for a function with one to three vector inputs and one output, or None
    for other shapes (the generic ``__call__`` serves them).

    At the first call with a numpy array the :mod:`fastcall` extension is loaded (built
    once per machine) and its ``Eval`` object, which copies the inputs into the binding's
    buffer, allocates the result and calls the eval in C, is passed to ``install`` to
    replace this function. Other inputs (lists, scalars, other dtypes, strided views)
    and a machine without the extension take the numpy path: copies into the buffer,
    one ctypes call on prepared pointers and a copy of the result (F-ordered for
    matrices, as CasADi stores them)."""
    ports = binding.ports
    if len(ports.outputs) != 1 or not 1 <= len(ports.inputs) <= 3:
        return None
    if any(cols != 1 for _, (_, cols) in ports.inputs):
        return None
    from . import fastcall

    ins, (out,) = binding.inputs, binding.outputs
    entry, (a_in, a_out) = binding._eval, binding._args
    copy = np.copyto

    def failed(status):
        raise ArtifactError(f"{ports.symbol}_eval returned {status}")

    def slow(*xs):
        if len(xs) != len(ins):
            ports.check_args(xs)
        for view, x in zip(ins, xs):
            copy(view, x)
        status = entry(a_in, a_out)
        if status:
            failed(status)
        return out.copy(order="K")

    def first(*xs):
        if not any(isinstance(x, np.ndarray) for x in xs):
            return slow(*xs)  # builds nothing for a user of lists
        ext = fastcall.load()
        if ext is None:
            install(slow)
            return slow(*xs)
        rows, cols = ports.outputs[0][1]
        fast = ext.Eval(ctypes.cast(entry, ctypes.c_void_p).value, binding.input.ctypes.data,
                        tuple(ports.in_sizes), rows, cols, slow, failed)
        install(fast)
        return fast(*xs)

    return first


class CompiledFunction:
    """One generated function called through ctypes on the flat `_eval`/`_batch` API."""

    backend = "compiled"

    def __init__(self, lib: ctypes.CDLL, ports: _Ports):
        self.ports = ports
        self.__name__ = ports.name
        self._eval = getattr(lib, f"{ports.symbol}_eval")
        self._eval.argtypes = None  # called with prepared ctypes.c_void_p objects only
        self._eval.restype = ctypes.c_int
        self._batch = getattr(lib, f"{ports.symbol}_batch")
        self._batch.argtypes = (ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p)
        self._batch.restype = ctypes.c_int
        binding = Binding(self)
        self._call = binding.call
        self._in_views = binding.inputs
        self._out_views = binding.outputs
        self._single = len(self._out_views) == 1
        own = type("CompiledFunction", (CompiledFunction,), {})

        def install(call):
            own.__call__ = staticmethod(call)

        fast = _single_call(binding, install)
        if fast is not None:
            # Looked up on the type: a class of its own per function makes f(q) the
            # callable itself, with no generic __call__ in between.
            install(fast)
            self.__class__ = own

    def bind(self) -> Binding:
        """Buffers of one's own for a hot loop (see `Binding`)."""
        return Binding(self)

    def __call__(self, *args):
        views = self._in_views
        if len(args) != len(views):
            self.ports.check_args(args)
        for view, arg in zip(views, args):
            view[...] = arg
        self._call()
        if self._single:
            return self._out_views[0].copy()
        return tuple(v.copy() for v in self._out_views)

    def batch(self, *args):
        """Evaluate N states at once: each argument (N, size); outputs (N, …)."""
        packed = self.ports.pack_batch(args)
        out = np.empty((packed.shape[0], int(self.ports.out_offsets[-1])))
        status = self._batch(packed.shape[0], packed.ctypes.data, out.ctypes.data)
        if status != 0:
            raise ArtifactError(f"{self.ports.symbol}_batch returned {status}")
        return self.ports.unpack(out)


class SerializedFunction:
    """One generated function evaluated by CasADi from its serialized form."""

    backend = "serialized"

    def __init__(self, fn, ports: _Ports):
        self.ports = ports
        self.function = fn
        self.__name__ = ports.name

    def __call__(self, *args):
        self.ports.check_args(args)
        res = self.function.call([np.asarray(a, dtype=float) for a in args])
        flat = np.concatenate([np.asarray(r).ravel(order="F") for r in res])
        return self.ports.unpack(flat)

    def batch(self, *args):
        """Evaluate N states at once through CasADi's map: each argument (N, size);
        outputs (N, …)."""
        packed = self.ports.pack_batch(args)
        count = packed.shape[0]
        mapped = self.function.map(count)
        ins = [packed[:, lo:hi].T for lo, hi in zip(self.ports.in_offsets[:-1],
                                                     self.ports.in_offsets[1:])]
        res = mapped.call(ins)
        parts = []
        for (_, (rows, cols)), r in zip(self.ports.outputs, res):
            # map() concatenates outputs horizontally: [Y_1 Y_2 …], shape (rows, N cols)
            a = np.asarray(r).reshape(rows, cols, count, order="F")
            parts.append(np.transpose(a, (2, 1, 0)).reshape(count, rows * cols))
        return self.ports.unpack(np.hstack(parts))


class Robot:
    """The generated functions of one robot, one attribute per function name."""

    def __init__(self, artifacts: Artifacts, backend: str):
        self.artifacts = artifacts
        self.manifest = artifacts.manifest
        self.name = artifacts.robot
        self.dof = int(self.manifest["dof"])
        self.backend = backend
        self.functions: dict[str, CompiledFunction | SerializedFunction] = {}
        entries = self.manifest["functions"]
        if backend == "compiled":
            artifacts.check_files(".casadi")  # the plant and the closed loop build on it
            lib = load_library(artifacts)
            self.library = lib
            for entry in entries:
                ports = _Ports(entry)
                check_ports(lib, ports, artifacts.folder)
                self.functions[ports.name] = CompiledFunction(lib, ports)
        else:
            import casadi as ca

            artifacts.check_files(".casadi")
            reader = ca.FileDeserializer(str(artifacts.path("functions.casadi")))
            by_symbol = {fn.name(): fn for fn in reader.unpack()}
            for entry in entries:
                ports = _Ports(entry)
                fn = by_symbol.get(ports.symbol)
                if fn is None:
                    raise ArtifactError(f"{self.name}: {ports.symbol} not serialized")
                real = ([tuple(fn.size_in(i)) for i in range(fn.n_in())],
                        [tuple(fn.size_out(i)) for i in range(fn.n_out())])
                if real != ([s for _, s in ports.inputs], [s for _, s in ports.outputs]):
                    raise ArtifactError(f"{artifacts.folder}/manifest.json: function "
                                        f"{ports.name}: ports {ports.inputs} -> "
                                        f"{ports.outputs} disagree with functions.casadi "
                                        f"{real}; regenerate with `python -m derive`")
                self.functions[ports.name] = SerializedFunction(fn, ports)

        # As instance attributes: robot.inertia is then a plain lookup (a __getattr__
        # fallback costs about as much as the C call of H).
        for name, fn in self.functions.items():
            self.__dict__.setdefault(name, fn)

    def __getattr__(self, name: str):
        functions = self.__dict__.get("functions", {})
        if name in functions:
            return functions[name]
        raise AttributeError(f"robot {self.__dict__.get('name')!r} has no function {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self.functions))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, dof={self.dof}, backend={self.backend!r})"


def load_robot(name: str, backend: str = "auto", root=None) -> Robot:
    """Load ``generated/<name>/``; ``backend`` is "auto", "compiled" or "serialized"."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    artifacts = find_artifacts(name, root)
    if backend != "auto":
        return Robot(artifacts, backend)
    try:
        return Robot(artifacts, "compiled")
    except CompilerUnavailable as exc:
        notice(f"{exc}\n  -> using the serialized backend (CasADi's virtual machine, "
               f"no compiler needed; slower per call)")
        return Robot(artifacts, "serialized")
