"""Issue 24's structure, checked without timing anything: what keeps `python -m derive`
fast (no fit at derive time: tests/test_trig.py holds the fits' own tests; compiled
templates kept between runs) and the shape of the shipped model functions' graphs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cso_codegen.codegen import emit

ROOT = Path(__file__).resolve().parents[1]


def test_compiled_templates_are_kept(tmp_path, monkeypatch):
    """The jinja2 environment keeps compiled templates in the compile cache's ``jinja``
    folder, and the next process's environment loads them from there."""
    from cso_codegen.runtime.load import compiled

    monkeypatch.setattr(compiled, "cache_dir", lambda: tmp_path)
    emit._environment.cache_clear()
    try:
        first = emit._environment().get_template("_macros.j2")
        kept = list((tmp_path / "jinja").iterdir())
        assert len(kept) == 1, "the compiled template was not kept"
        emit._environment.cache_clear()
        env = emit._environment()
        loads = []
        load = env.bytecode_cache.load_bytecode
        monkeypatch.setattr(env.bytecode_cache, "load_bytecode",
                            lambda bucket: (load(bucket), loads.append(bucket.code))[0])
        again = env.get_template("_macros.j2")
        assert loads and loads[0] is not None  # read from the kept file, not compiled
        assert again.module.banner is not None and first.module.banner is not None
    finally:
        emit._environment.cache_clear()


def test_no_cache_where_the_folder_cannot_be_made(tmp_path, monkeypatch):
    from cso_codegen.runtime.load import compiled

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(compiled, "cache_dir", lambda: blocker)
    assert emit._bytecode_cache() is None


def _trig_calls(fn) -> int:
    """sin and cos operations one call of ``fn`` evaluates, through the functions its MX
    body calls."""
    import casadi as ca

    if fn.is_a("SXFunction"):
        return sum(fn.instruction_id(k) in (ca.OP_SIN, ca.OP_COS)
                   for k in range(fn.n_instructions()))
    return sum(_trig_calls(fn.instruction_MX(k).which_function())
               for k in range(fn.n_instructions()) if fn.instruction_id(k) == ca.OP_CALL)


@pytest.mark.parametrize("robot", ["a465", "rrp_arm"])
def test_forward_dynamics_is_one_graph(robot):
    """The shipped forward dynamics evaluates one sin/cos pair per revolute joint and the
    RNEA with q̈ = 0 folded in: no call of the RNEA helper (issue 24: it computed the
    CRBA's and the RNEA's sines apart and multiplied the zero q̈, 1.5x the work of its
    expanded graph). Its values are Pinocchio's (tests/test_pinocchio.py)."""
    import casadi as ca

    folder = ROOT / "generated" / robot
    manifest = json.loads((folder / "manifest.json").read_text())
    revolute = sum(j["type"] == "revolute" for j in manifest["plant"]["joints"])
    functions = {f.name(): f for f in ca.FileDeserializer(
        str(folder / "functions.casadi")).unpack()}
    fd = functions[f"{robot}_forward_dynamics"]
    assert _trig_calls(fd) <= 2 * revolute
    expanded = fd.expand() if not fd.is_a("SXFunction") else fd
    ops = _ops(fd)
    assert ops <= _ops(ca.Function("e", expanded.sx_in(), expanded.call(expanded.sx_in()),
                                   {"cse": True}))


def _ops(fn) -> int:
    import casadi as ca

    if not fn.is_a("SXFunction"):
        return sum(_ops(fn.instruction_MX(k).which_function())
                   for k in range(fn.n_instructions()) if fn.instruction_id(k) == ca.OP_CALL)
    skip = (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER)
    return sum(fn.instruction_id(k) not in skip for k in range(fn.n_instructions()))


SINCOS_HARNESS = """\
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
{% from "_sincos.c.j2" import sincos %}
{% from "_sincos_batch.c.j2" import sincos_batch %}
{{ sincos("one_sincos", "double", c) }}
{{ sincos_batch("many_sincos", "one_sincos", c) }}

/* argv[1]: n doubles; argv[2]: batch sin, batch cos, routine sin, routine cos, libm sin,
 * libm cos, n each; the batch in pieces of argv[3] elements (odd counts too). */
int main(int argc, char **argv)
{
    long n, k, piece;
    double *x, *v;
    FILE *f;
    if (argc != 4 || (f = fopen(argv[1], "rb")) == NULL) return 2;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / 8;
    fseek(f, 0, SEEK_SET);
    x = malloc(8 * n);
    v = malloc(6 * 8 * n);
    if (fread(x, 8, n, f) != (size_t)n) return 2;
    fclose(f);
    piece = atol(argv[3]);
    for (k = 0; k < n; k += piece) {
        long m = n - k < piece ? n - k : piece;
        many_sincos(m, x + k, v + k, v + n + k);
    }
    for (k = 0; k < n; ++k) {
        one_sincos(x[k], v + 2 * n + k, v + 3 * n + k);
        v[4 * n + k] = sin(x[k]);
        v[5 * n + k] = cos(x[k]);
    }
    f = fopen(argv[2], "wb");
    fwrite(v, 8, 6 * n, f);
    fclose(f);
    return 0;
}
"""


def _sincos_points():
    """The arguments of the sin/cos tests (a numpy array)."""
    import numpy as np

    from cso_codegen.codegen.trig import FORMATS

    rng = np.random.default_rng(24)
    bound = FORMATS["double"].bound
    k = rng.integers(-2**18 + 1, 2**18, 20_000)
    near = k * (np.pi / 2)  # the doubles nearest k·π/2 and their neighbours
    special = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 2.2250738585072014e-308, bound,
               np.nextafter(bound, np.inf), -bound, 1e6, -1e6, 1e300, np.inf, -np.inf,
               np.nan, np.pi / 4, -np.pi / 4, np.pi, 3 * np.pi / 2]
    return np.concatenate([rng.uniform(-np.pi, np.pi, 100_000), rng.uniform(-10, 10, 40_000),
                           rng.uniform(-bound, bound, 20_000), near, np.nextafter(near, np.inf),
                           np.nextafter(near, -np.inf), special, rng.permutation(special)])


def _ulps(a, b):
    """|a − b| in units in the last place (doubles ordered as integers); NaN equal NaN."""
    import numpy as np

    ia, ib = (np.asarray(v, dtype=np.float64).view(np.int64) for v in (a, b))
    oa = np.where(ia < 0, np.int64(-2**63) - ia, ia)
    ob = np.where(ib < 0, np.int64(-2**63) - ib, ib)
    both_nan = np.isnan(a) & np.isnan(b)
    return np.where(both_nan, 0, np.abs(oa - ob))


@pytest.mark.parametrize("flags", [[], ["-DCSO_SINCOS_NO_AVX2"], ["-DCSO_SCALAR_SINCOS"]],
                         ids=["dispatch", "two-lanes", "scalar"])
def test_batch_sincos_is_the_routine_and_within_one_ulp_of_libm(tmp_path, flags):
    """The flat API's sin/cos of many angles (templates/_sincos_batch.c.j2): bit for bit
    the scalar routine of templates/_sincos.c.j2 (0.77 ulp, tests/test_trig.py) in every
    lane count and piece length, and within 1 ulp of libm's sin and cos everywhere
    (measured: 1), inf and NaN included; beyond the bound it is libm."""
    import shutil
    import subprocess

    import jinja2
    import numpy as np

    from cso_codegen.codegen.trig import sincos_constants

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(ROOT / "templates")),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    source = tmp_path / "sincos.c"
    source.write_text(env.from_string(SINCOS_HARNESS).render(c=sincos_constants("double")))
    exe = tmp_path / "sincos"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                    *flags, "-o", str(exe), str(source), "-lm"], check=True)
    x = _sincos_points()
    x.tofile(tmp_path / "x.bin")
    for piece in (7, 1000, len(x)):
        subprocess.run([str(exe), str(tmp_path / "x.bin"), str(tmp_path / "v.bin"),
                        str(piece)], check=True)
        v = np.fromfile(tmp_path / "v.bin").reshape(6, len(x))
        assert (_ulps(v[0], v[2]) == 0).all() and (_ulps(v[1], v[3]) == 0).all()
        assert _ulps(v[0], v[4]).max() <= 1 and _ulps(v[1], v[5]).max() <= 1
    outside = ~(np.abs(x) <= 4e5)
    assert (_ulps(v[0][outside], v[4][outside]) == 0).all()


@pytest.mark.parametrize("robot", ["a465", "a465_planar"])
def test_model_functions_take_their_sines(robot):
    """Every model function's graph reads sin q and cos q as inputs (no sin or cos left in
    it, AD's included), and the flat C API feeds them from its own routine: single calls
    and batches give the same bits, and CasADi's own evaluation (libm's sines, the
    serialized backend) the same values to rounding."""
    import casadi as ca
    import numpy as np
    from toolchain import HAS_COMPILER, NO_COMPILER

    from cso_codegen import load_robot
    from cso_codegen.codegen.functions import trig_variant

    if not HAS_COMPILER:
        pytest.skip(NO_COMPILER)

    folder = ROOT / "generated" / robot
    functions = {f.name(): f for f in ca.FileDeserializer(
        str(folder / "functions.casadi")).unpack()}
    manifest = json.loads((folder / "manifest.json").read_text())
    model = [e for e in manifest["functions"] if e["unit"].endswith("_model")]
    for entry in model:
        inner = trig_variant(functions[entry["symbol"]])
        assert inner is not None and inner.name() == entry["symbol"] + "_trig"
        assert inner.name_in()[-2:] == ["sin_q", "cos_q"]
        assert _trig_calls(inner) == 0, entry["name"]
        if entry["name"] in ("inverse_dynamics", "forward_dynamics"):
            assert inner.is_a("SXFunction"), entry["name"]  # no MX copies around it
    compiled = load_robot(robot, backend="compiled")
    serialized = load_robot(robot, backend="serialized")
    rng = np.random.default_rng(3)
    n = manifest["dof"]
    for entry in model:
        name = entry["name"]
        args = [rng.uniform(-3, 3, (5, n)) for _ in entry["inputs"]]
        def outputs(value):
            return [np.asarray(v) for v in (value if isinstance(value, tuple) else (value,))]

        batch = outputs(getattr(compiled, name).batch(*args))
        for k in range(5):
            singles = outputs(getattr(compiled, name)(*(a[k] for a in args)))
            references = outputs(getattr(serialized, name)(*(a[k] for a in args)))
            for single, many, reference in zip(singles, batch, references, strict=True):
                assert np.array_equal(single, many[k]), name
                scale = max(1.0, float(np.abs(reference).max()))  # J⁻¹ near a singularity
                assert np.abs(single - reference).max() <= 1e-10 * scale, name


def test_export_callees_refuses_what_it_cannot_read():
    """The flat API's entry to a ``_trig`` graph is found in CasADi's C by its form: an
    exported symbol that is not there, or whose body calls no single function, is
    refused, never guessed."""
    from cso_codegen.codegen.casadi_c import CasadiPrintError, export_callees

    with pytest.raises(CasadiPrintError, match="no exported entry"):
        export_callees("int f(void);\n", "", {"g_trig": "g"})
    source = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
              "casadi_real* w, int mem) {\n  return 0;\n}\n"
              "CASADI_SYMBOL_EXPORT int g(const casadi_real** arg, casadi_real** res, "
              "casadi_int* iw, casadi_real* w, int mem){\n  return casadi_f0(arg, res, iw, w, "
              "mem);\n}\n")
    with pytest.raises(CasadiPrintError, match="calls 0 functions"):
        export_callees(source, "", {"g_trig": "g"})
