"""The firmware controller library, checked like firmware.

Everything runs on a fresh `python -m derive` into a temporary folder (never on
``generated/``): the API's status codes and re-entrancy from a C program, strict C99
under gcc and clang in double and single precision, cppcheck, the C demo against the
Python experiment and under ASan/UBSan and valgrind, the Cortex-M4F object, CMake.
A test that needs a missing tool skips and says which.
"""

from __future__ import annotations

import atexit
import ctypes
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROBOT = "a465_planar"       # the robot of the paper's experiment (the one with a demo)
PLANAR = ["a465_planar", "two_link_planar"]   # where "all joints at 0" is singular


def shipped() -> list[str]:
    from derive import shipped_descriptions

    return sorted(shipped_descriptions())


STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
FLOAT_STRICT = ("-Wdouble-promotion", "-Wfloat-conversion")
ARM = ("-std=c99", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-Os")
PRECISIONS = ("double", "single")

_GENERATED: dict[str, Path] = {}


def generated_root() -> Path:
    """One fresh generation of every shipped robot per test session, in a temp folder."""
    if "root" not in _GENERATED:
        tmp = Path(tempfile.mkdtemp(prefix="cso-firmware-"))
        atexit.register(shutil.rmtree, tmp, True)
        subprocess.run([sys.executable, "-m", "derive", "--out", str(tmp), "--quiet"],
                       cwd=ROOT, check=True, capture_output=True, timeout=300)
        _GENERATED["root"] = tmp
    return _GENERATED["root"]


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        pytest.skip(f"{tool} is not installed (apt-get install it to run this check)")
    return path


def manifest(folder: Path) -> dict:
    return json.loads((folder / "manifest.json").read_text())


def sources(folder: Path, precision: str) -> list[Path]:
    """The two files a firmware build compiles, from the manifest."""
    return [folder / s for s in manifest(folder)["firmware"]["sources"][precision]]


def defines(robot: str, precision: str) -> list[str]:
    return [f"-D{robot.upper()}_CSO_SINGLE"] if precision == "single" else []


def flags(robot: str, precision: str) -> list[str]:
    return [*STRICT, *(FLOAT_STRICT if precision == "single" else ()),
            *defines(robot, precision)]


def compile_c(cc: str, out: Path, files, extra=(), link=True) -> None:
    cmd = [cc, *extra, "-o", str(out), *map(str, files)] + (["-lm"] if link else [])
    result = subprocess.run(cmd, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(cmd)}\n{result.stderr}"


@pytest.fixture(scope="module")
def gen() -> Path:
    return generated_root()


@pytest.fixture(scope="module")
def folder(gen) -> Path:
    return gen / ROBOT


# --- ctypes view of the API (also used by test_firmware_fuzz.py) ---------------------------

class Api:
    """The firmware API of one compiled library, with structs laid out from the manifest."""

    def __init__(self, lib_path: Path, folder: Path, precision: str):
        data = manifest(folder)
        self.robot = data["robot"]
        self.n = n = int(data["dof"])
        self.real = R = ctypes.c_float if precision == "single" else ctypes.c_double
        self.dtype = np.float32 if precision == "single" else np.float64
        layout = data["controller"]["gain_layout"]
        step = next(f for f in data["functions"] if f["name"] == "cso_law_step")
        state_size = next(p for p in step["outputs"] if p["name"] == "state_next")["shape"][0]
        outputs = [p for p in step["outputs"] if p["name"] != "state_next"]

        def field(name, size):
            return (name, R * size if size > 1 else R)

        class Gains(ctypes.Structure):
            _fields_ = ([field(e["name"], e["size"]) for e in layout]
                        + [("sample_period", R), ("min_conditioning", R)])

        class State(ctypes.Structure):
            _fields_ = [("x", R * state_size), ("samples", ctypes.c_long),
                        ("ready", ctypes.c_uint)]

        class Reference(ctypes.Structure):
            _fields_ = [("x_d", R * n), ("xd_dot", R * n), ("xd_ddot", R * n)]

        class Output(ctypes.Structure):
            _fields_ = [field(p["name"], p["shape"][0]) for p in outputs]

        self.Gains, self.State, self.Reference, self.Output = Gains, State, Reference, Output
        self.layout, self.state_size = layout, state_size
        self.output_names = [p["name"] for p in outputs]
        self.lib = lib = ctypes.CDLL(str(lib_path))
        api = data["firmware"]["api"]
        self.init = getattr(lib, api["init"])
        self.init.argtypes = (ctypes.POINTER(State), ctypes.POINTER(Gains),
                              ctypes.POINTER(R * n), ctypes.POINTER(Reference), ctypes.c_int)
        self.step = getattr(lib, api["step"])
        self.step.argtypes = (ctypes.POINTER(State), ctypes.POINTER(Gains),
                              ctypes.POINTER(R * n), ctypes.POINTER(Reference),
                              ctypes.POINTER(Output))
        self.init.restype = self.step.restype = ctypes.c_int

    def gains(self, vector, T: float, min_conditioning: float = 0.0):
        g = self.Gains()
        for e in self.layout:
            values = vector[e["offset"]:e["offset"] + e["size"]]
            if e["size"] > 1:
                setattr(g, e["name"], (self.real * e["size"])(*values))
            else:
                setattr(g, e["name"], float(values[0]))
        g.sample_period, g.min_conditioning = T, min_conditioning
        return g

    def vec(self, values):
        return (self.real * self.n)(*np.asarray(values, dtype=float))

    def reference(self, x_d, xd_dot, xd_ddot):
        return self.Reference(self.vec(x_d), self.vec(xd_dot), self.vec(xd_ddot))

    def outputs(self, out) -> dict:
        return {name: np.array(getattr(out, name), dtype=float).reshape(-1)
                for name in self.output_names}


def shared_api(folder: Path, precision: str, build: Path) -> Api:
    """The API of ``<robot>_cso.c`` + its kernel built as a shared library."""
    cc = need("cc")
    lib = build / f"lib{folder.name}_cso_{precision}.so"
    if not lib.exists():
        compile_c(cc, lib, sources(folder, precision),
                  ["-std=c99", "-O2", "-fPIC", "-shared", "-I", str(folder),
                   *defines(folder.name, precision)])
    return Api(lib, folder, precision)


# --- generation ----------------------------------------------------------------------------

def test_generation_adds_the_firmware_files_and_manifest_entry(gen):
    from cso_codegen.codegen.firmware import LIBM_NAMES

    for robot in shipped():
        folder = gen / robot
        fw = manifest(folder)["firmware"]
        assert fw["api"] == {"init": f"{robot}_cso_init",
                             "step": f"{robot}_cso_step"}
        for precision in PRECISIONS:
            assert all(p.is_file() for p in sources(folder, precision)), precision
        assert (folder / fw["header"]).is_file()
        assert fw["single_precision"] is True, fw["single_precision"]
        assert fw["libm_single"] and set(fw["libm_single"]) <= {f"{n}f" for n in LIBM_NAMES}
        assert fw["demo"] == (f"demo/{ROBOT}_demo.c" if robot == ROBOT else None)


def test_check_covers_the_demo_subfolder(gen, tmp_path):
    out = tmp_path / "gen"
    shutil.copytree(gen, out)
    run = [sys.executable, "-m", "derive", "--robot", ROBOT, "--out", str(out), "--check"]
    assert subprocess.run(run, cwd=ROOT, capture_output=True).returncode == 0
    (out / ROBOT / "demo" / f"{ROBOT}_demo.c").write_text("edited\n")
    result = subprocess.run(run, cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 1
    assert f"{ROBOT}/demo/{ROBOT}_demo.c (differs)" in result.stdout


# --- strict C99, every precision, every compiler -------------------------------------------

@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("robot", shipped())
def test_firmware_library_is_strict_c99(gen, robot, cc, precision, tmp_path):
    cc = need(cc)
    folder = gen / robot
    for src in sources(folder, precision):
        compile_c(cc, tmp_path / (src.stem + ".o"), [src],
                  [*flags(robot, precision), "-O2", "-I", str(folder), "-c"], link=False)


# --- status codes and re-entrancy, driven from C -------------------------------------------

STATUS_TEST_C = r"""
/* Drives every status code of the firmware API and two interleaved controllers. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "@robot@_cso.h"

#define N @R@_CSO_DOF
#define R(v) @R@_CSO_REAL(v)
typedef @robot@_real real;
#ifdef @R@_CSO_SINGLE
#define BIG (FLT_MAX / R(2.0))
#else
#define BIG (DBL_MAX / 2.0)
#endif

static int failures;
#define CHECK(name, cond) do { if (cond) { printf("PASS %s\n", name); } \
    else { printf("FAIL %s\n", name); ++failures; } } while (0)

static void good_gains(@robot@_cso_gains *g, real scale)
{
    int i;
    for (i = 0; i < N; ++i) {
        g->Kp[i] = R(8.0) * scale;
        g->Lambda_x[i] = R(19.0) + (real)(5 * i);
        g->Lambda_z[i] = R(19.0) + (real)(5 * i);
        g->K_beta[i] = R(8.0) + (real)(3 * i);
        g->K_gamma[i] = R(0.08) * scale;
    }
    g->k_d = R(30.0);
    g->k = R(0.01);
    g->sign_eps = R(0.0);
    g->sample_period = R(0.001);
    g->min_conditioning = R(0.05);
}

static void good_q(real q[N], real wiggle)
{
    int i;
    for (i = 0; i < N; ++i) {
        q[i] = i == 0 ? R(1.5707963) : i == 1 ? R(-1.5707963) : R(0.1);
    }
    q[0] += wiggle;
}

static void good_ref(@robot@_cso_reference *ref)
{
    int i;
    for (i = 0; i < N; ++i) {
        ref->x_d[i] = R(0.1) * (real)(i + 1);
        ref->xd_dot[i] = R(0.01);
        ref->xd_ddot[i] = R(0.0);
    }
}

static int tau_zero(const @robot@_cso_output *out)
{
    int i;
    for (i = 0; i < N; ++i) {
        if (out->tau[i] != R(0.0)) {
            return 0;
        }
    }
    return 1;
}

/* A failing init must not touch the state: prefilled bytes stay. */
static void init_fails(const char *name, const @robot@_cso_gains *g, const real q0[N],
                       const @robot@_cso_reference *ref, int start, @robot@_cso_status want)
{
    @robot@_cso_state st, pattern;
    @robot@_cso_status got;
    memset(&st, 0xA5, sizeof st);
    memcpy(&pattern, &st, sizeof st);
    got = @robot@_cso_init(&st, g, q0, ref, (@robot@_cso_start)start);
    CHECK(name, got == want && memcmp(&st, &pattern, sizeof st) == 0);
}

/* A failing step must not touch the state and must zero tau. */
static void step_fails(const char *name, @robot@_cso_state *st, const @robot@_cso_gains *g,
                       const real q[N], const @robot@_cso_reference *ref,
                       @robot@_cso_status want)
{
    @robot@_cso_state before;
    @robot@_cso_output out;
    @robot@_cso_status got;
    int i;
    memcpy(&before, st, sizeof before);
    for (i = 0; i < N; ++i) {
        out.tau[i] = R(7.0);
    }
    got = @robot@_cso_step(st, g, q, ref, &out);
    CHECK(name, got == want && memcmp(&before, st, sizeof before) == 0 && tau_zero(&out));
    if (got != want) {
        printf("  got %d (%s), want %d\n", (int)got, @robot@_cso_status_text(got), (int)want);
    }
}

static void bad_gains(void)
{
    @robot@_cso_gains g;
    @robot@_cso_reference ref;
    real q[N];
    good_q(q, R(0.0));
    good_ref(&ref);
#define BAD(label, field, value) do { good_gains(&g, R(1.0)); g.field = value; \
        init_fails("init rejects " label, &g, q, &ref, @R@_CSO_START_DESIRED, @R@_CSO_ERR_GAINS); \
        CHECK("check_gains rejects " label, @robot@_cso_check_gains(&g) == @R@_CSO_ERR_GAINS); \
    } while (0)
    BAD("Kp = 0", Kp[0], R(0.0));
    BAD("Kp < 0", Kp[N - 1], R(-1.0));
    BAD("Lambda_x = NaN", Lambda_x[0], NAN);
    BAD("Lambda_z = inf", Lambda_z[N - 1], INFINITY);
    BAD("K_beta = 0", K_beta[1], R(0.0));
    BAD("K_gamma = -inf", K_gamma[0], -INFINITY);
    BAD("k_d = 0", k_d, R(0.0));
    BAD("k = NaN", k, NAN);
    BAD("k < 0", k, R(-0.01));
    BAD("sign_eps < 0", sign_eps, R(-1.0));
    BAD("sign_eps = inf", sign_eps, INFINITY);
    BAD("sample_period = 0", sample_period, R(0.0));
    BAD("sample_period = NaN", sample_period, NAN);
    BAD("min_conditioning = 1", min_conditioning, R(1.0));
    BAD("min_conditioning < 0", min_conditioning, R(-0.1));
    BAD("min_conditioning = NaN", min_conditioning, NAN);
#undef BAD
    good_gains(&g, R(1.0));
    CHECK("check_gains accepts the good gains", @robot@_cso_check_gains(&g) == @R@_CSO_OK);
    g.sign_eps = R(0.01);
    CHECK("check_gains accepts sign_eps > 0", @robot@_cso_check_gains(&g) == @R@_CSO_OK);
    CHECK("check_gains rejects NULL", @robot@_cso_check_gains(0) == @R@_CSO_ERR_ARGUMENT);
}

static void bad_init(void)
{
    @robot@_cso_gains g;
    @robot@_cso_reference ref;
    @robot@_cso_state st;
    real q[N], zero[N];
    int i;
    good_gains(&g, R(1.0));
    good_ref(&ref);
    for (i = 0; i < N; ++i) {
        zero[i] = R(0.0);
    }
    good_q(q, R(0.0));
    q[1] = NAN;
    init_fails("init rejects NaN q0", &g, q, &ref, @R@_CSO_START_DESIRED, @R@_CSO_ERR_MEASUREMENT);
    good_q(q, R(0.0));
    ref.xd_dot[0] = INFINITY;
    init_fails("init rejects inf xd_dot(0)", &g, q, &ref, @R@_CSO_START_MEASURED,
               @R@_CSO_ERR_REFERENCE);
    good_ref(&ref);
    init_fails("init rejects a singular q0", &g, zero, &ref, @R@_CSO_START_DESIRED,
               @R@_CSO_ERR_SINGULAR);
    init_fails("init rejects an unknown start", &g, q, &ref, 7, @R@_CSO_ERR_ARGUMENT);
    init_fails("init rejects NULL gains", 0, q, &ref, @R@_CSO_START_DESIRED, @R@_CSO_ERR_ARGUMENT);
    CHECK("init rejects NULL state", @robot@_cso_init(0, &g, q, &ref, @R@_CSO_START_DESIRED)
          == @R@_CSO_ERR_ARGUMENT);
    CHECK("init succeeds (desired)",
          @robot@_cso_init(&st, &g, q, &ref, @R@_CSO_START_DESIRED) == @R@_CSO_OK
          && st.samples == 0);
    CHECK("init succeeds (measured)",
          @robot@_cso_init(&st, &g, q, &ref, @R@_CSO_START_MEASURED) == @R@_CSO_OK);
}

static void bad_steps(void)
{
    @robot@_cso_gains g, g_bad;
    @robot@_cso_reference ref, ref_bad;
    @robot@_cso_state st, control, fresh;
    @robot@_cso_output out, out_control;
    real q[N], q_bad[N];
    int k, i;
    long samples;
    good_gains(&g, R(1.0));
    good_ref(&ref);
    good_q(q, R(0.0));
    memset(&fresh, 0, sizeof fresh);
    step_fails("step before init", &fresh, &g, q, &ref, @R@_CSO_ERR_NOT_INITIALIZED);
    CHECK("init", @robot@_cso_init(&st, &g, q, &ref, @R@_CSO_START_DESIRED) == @R@_CSO_OK);
    for (k = 0; k < 10; ++k) {
        good_q(q, R(1e-4) * (real)k);
        CHECK("good step", @robot@_cso_step(&st, &g, q, &ref, &out) == @R@_CSO_OK);
    }
    CHECK("samples count the good steps", st.samples == 10);
    memcpy(&control, &st, sizeof st);
    samples = st.samples;

    memcpy(q_bad, q, sizeof q);
    q_bad[1] = NAN;
    step_fails("step rejects NaN q", &st, &g, q_bad, &ref, @R@_CSO_ERR_MEASUREMENT);
    memcpy(q_bad, q, sizeof q);
    q_bad[0] = INFINITY;
    step_fails("step rejects inf q", &st, &g, q_bad, &ref, @R@_CSO_ERR_MEASUREMENT);
    ref_bad = ref;
    ref_bad.x_d[0] = NAN;
    step_fails("step rejects NaN x_d", &st, &g, q, &ref_bad, @R@_CSO_ERR_REFERENCE);
    ref_bad = ref;
    ref_bad.xd_dot[N - 1] = INFINITY;
    step_fails("step rejects inf xd_dot", &st, &g, q, &ref_bad, @R@_CSO_ERR_REFERENCE);
    ref_bad = ref;
    ref_bad.xd_ddot[0] = -INFINITY;
    step_fails("step rejects -inf xd_ddot", &st, &g, q, &ref_bad, @R@_CSO_ERR_REFERENCE);
    g_bad = g;
    g_bad.Kp[1] = NAN;
    step_fails("step rejects NaN Kp", &st, &g_bad, q, &ref, @R@_CSO_ERR_GAINS);
    g_bad = g;
    g_bad.k = INFINITY;
    step_fails("step rejects inf k", &st, &g_bad, q, &ref, @R@_CSO_ERR_GAINS);
    g_bad = g;
    g_bad.sample_period = INFINITY;
    step_fails("step rejects inf sample_period", &st, &g_bad, q, &ref, @R@_CSO_ERR_GAINS);
    g_bad = g;
    g_bad.min_conditioning = NAN;
    step_fails("step rejects NaN min_conditioning", &st, &g_bad, q, &ref, @R@_CSO_ERR_GAINS);
    g_bad = g;
    g_bad.sign_eps = NAN;
    step_fails("step rejects NaN sign_eps", &st, &g_bad, q, &ref, @R@_CSO_ERR_GAINS);
    for (i = 0; i < N; ++i) {
        q_bad[i] = R(0.0);
    }
    step_fails("step rejects a singular q", &st, &g, q_bad, &ref, @R@_CSO_ERR_SINGULAR);
    memcpy(q_bad, q, sizeof q);
    q_bad[1] = R(2e-3);
    step_fails("step rejects q near a singularity", &st, &g, q_bad, &ref, @R@_CSO_ERR_SINGULAR);
    g_bad = g;
    g_bad.min_conditioning = R(0.999);
    step_fails("the singularity threshold is the gains' min_conditioning", &st, &g_bad, q, &ref,
               @R@_CSO_ERR_SINGULAR);
    ref_bad = ref;
    ref_bad.x_d[0] = BIG;
    step_fails("step rejects a result that overflows", &st, &g, q, &ref_bad, @R@_CSO_ERR_RESULT);
    step_fails("step rejects NULL q", &st, &g, 0, &ref, @R@_CSO_ERR_ARGUMENT);
    CHECK("step rejects NULL out",
          @robot@_cso_step(&st, &g, q, &ref, 0) == @R@_CSO_ERR_ARGUMENT);
    CHECK("failed steps do not count", st.samples == samples);

    /* Nothing lost: the next good step is the one that would have come without them. */
    CHECK("step after failures", @robot@_cso_step(&st, &g, q, &ref, &out) == @R@_CSO_OK);
    CHECK("control step",
          @robot@_cso_step(&control, &g, q, &ref, &out_control) == @R@_CSO_OK);
    CHECK("failures leave no trace", memcmp(&st, &control, sizeof st) == 0
          && memcmp(out.tau, out_control.tau, sizeof out.tau) == 0);

    /* Far from the threshold but below a configurable one of 0: accepted. */
    g_bad = g;
    g_bad.min_conditioning = R(0.0);
    memcpy(q_bad, q, sizeof q);
    q_bad[1] = R(2e-3);
    CHECK("min_conditioning = 0 accepts q near a singularity",
          @robot@_cso_step(&control, &g_bad, q_bad, &ref, &out) == @R@_CSO_OK);
}

#define STEPS 300
static void two_controllers(void)
{
    static real alone[2][STEPS][N], together[2][STEPS][N];
    @robot@_cso_gains g[2];
    @robot@_cso_state st[2];
    @robot@_cso_reference ref;
    @robot@_cso_quintic traj;
    @robot@_cso_output out;
    real q[N], start[N], goal[N];
    int c, k, ok = 1;
    for (k = 0; k < N; ++k) {
        start[k] = R(0.1) * (real)(k + 1);
        goal[k] = start[k] + R(0.05);
    }
    ok &= @robot@_cso_quintic_init(&traj, start, goal, R(0.2)) == @R@_CSO_OK;
    good_gains(&g[0], R(1.0));
    good_gains(&g[1], R(1.5));
    g[1].sign_eps = R(0.02);
    for (c = 0; c < 2; ++c) {           /* each alone */
        good_q(q, R(0.0));
        @robot@_cso_quintic_eval(&traj, R(0.0), &ref);
        ok &= @robot@_cso_init(&st[c], &g[c], q, &ref, c == 0 ? @R@_CSO_START_DESIRED
                                       : @R@_CSO_START_MEASURED) == @R@_CSO_OK;
        for (k = 0; k < STEPS; ++k) {
            good_q(q, R(1e-4) * (real)k);
            @robot@_cso_quintic_eval(&traj, @robot@_cso_time(&st[c], &g[c]), &ref);
            ok &= @robot@_cso_step(&st[c], &g[c], q, &ref, &out) == @R@_CSO_OK;
            memcpy(alone[c][k], out.tau, sizeof out.tau);
        }
    }
    for (c = 0; c < 2; ++c) {           /* both, interleaved */
        good_q(q, R(0.0));
        @robot@_cso_quintic_eval(&traj, R(0.0), &ref);
        ok &= @robot@_cso_init(&st[c], &g[c], q, &ref, c == 0 ? @R@_CSO_START_DESIRED
                                       : @R@_CSO_START_MEASURED) == @R@_CSO_OK;
    }
    for (k = 0; k < STEPS; ++k) {
        for (c = 1; c >= 0; --c) {
            good_q(q, R(1e-4) * (real)k);
            @robot@_cso_quintic_eval(&traj, @robot@_cso_time(&st[c], &g[c]), &ref);
            ok &= @robot@_cso_step(&st[c], &g[c], q, &ref, &out) == @R@_CSO_OK;
            memcpy(together[c][k], out.tau, sizeof out.tau);
        }
    }
    CHECK("two controllers run", ok);
    CHECK("two controllers differ", memcmp(alone[0], alone[1], sizeof alone[0]) != 0);
    CHECK("two interleaved controllers do not interfere",
          memcmp(alone, together, sizeof alone) == 0);
}

static void quintic(void)
{
    @robot@_cso_quintic traj;
    @robot@_cso_reference a, b;
    real start[N], goal[N], bad[N];
    int i, ok;
    for (i = 0; i < N; ++i) {
        start[i] = R(0.25) * (real)(i + 1);
        goal[i] = start[i] + R(0.5);
        bad[i] = start[i];
    }
    CHECK("quintic rejects t_final = 0", @robot@_cso_quintic_init(&traj, start, goal, R(0.0))
          == @R@_CSO_ERR_REFERENCE);
    CHECK("quintic rejects t_final = NaN", @robot@_cso_quintic_init(&traj, start, goal, NAN)
          == @R@_CSO_ERR_REFERENCE);
    bad[0] = INFINITY;
    CHECK("quintic rejects an infinite goal", @robot@_cso_quintic_init(&traj, start, bad, R(2.0))
          == @R@_CSO_ERR_REFERENCE);
    CHECK("quintic init", @robot@_cso_quintic_init(&traj, start, goal, R(2.0)) == @R@_CSO_OK);
    ok = 1;
    @robot@_cso_quintic_eval(&traj, R(-1.0), &a);
    @robot@_cso_quintic_eval(&traj, R(0.0), &b);
    for (i = 0; i < N; ++i) {
        ok &= a.x_d[i] == start[i] && b.x_d[i] == start[i];
        ok &= a.xd_dot[i] == R(0.0) && a.xd_ddot[i] == R(0.0);
        ok &= b.xd_dot[i] == R(0.0) && b.xd_ddot[i] == R(0.0);
    }
    CHECK("quintic rests at start before and at t = 0", ok);
    @robot@_cso_quintic_eval(&traj, R(1.0), &a);
    ok = 1;
    for (i = 0; i < N; ++i) {
        ok &= a.x_d[i] == start[i] + R(0.25);                      /* half of delta = 0.5 */
        ok &= a.xd_dot[i] == R(0.5) * R(1.875) / R(2.0);            /* peak velocity */
        ok &= a.xd_ddot[i] == R(0.0);                               /* inflection */
    }
    CHECK("quintic midpoint", ok);
    @robot@_cso_quintic_eval(&traj, R(2.0), &a);
    @robot@_cso_quintic_eval(&traj, R(50.0), &b);
    ok = memcmp(&a, &b, sizeof a) == 0;
    for (i = 0; i < N; ++i) {
        ok &= a.x_d[i] == goal[i] && a.xd_dot[i] == R(0.0) && a.xd_ddot[i] == R(0.0);
    }
    CHECK("quintic holds the goal at and after t_final", ok);
}

int main(void)
{
    int code;
    bad_gains();
    bad_init();
    bad_steps();
    two_controllers();
    quintic();
    for (code = 0; code <= 8; ++code) {
        CHECK("status text", strcmp(@robot@_cso_status_text((@robot@_cso_status)code),
                                    "unknown status") != 0);
    }
    CHECK("unknown status text", strcmp(@robot@_cso_status_text((@robot@_cso_status)99),
                                        "unknown status") == 0);
    printf("%d failure(s)\n", failures);
    return failures != 0;
}
"""


def status_test_source(robot: str) -> str:
    return STATUS_TEST_C.replace("@robot@", robot).replace("@R@", robot.upper())


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("robot", PLANAR)
def test_status_codes_and_reentrancy_from_c(gen, robot, cc, precision, tmp_path):
    cc = need(cc)
    folder = gen / robot
    main = tmp_path / "status_test.c"
    main.write_text(status_test_source(robot))
    exe = tmp_path / "status_test"
    sanitize = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"] if cc.endswith(
        "gcc") else []
    compile_c(cc, exe, [main, *sources(folder, precision)],
              [*flags(robot, precision), "-O1", "-g", *sanitize, "-I", str(folder)])
    result = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    failed = [line for line in result.stdout.splitlines() if line.startswith("FAIL")]
    assert result.returncode == 0 and not failed, result.stdout + result.stderr
    passed = {line[5:] for line in result.stdout.splitlines() if line.startswith("PASS")}
    for case in ("init rejects Kp = 0", "init rejects sample_period = NaN",
                 "step rejects NaN q", "step rejects inf xd_dot", "step rejects NaN Kp",
                 "step rejects a singular q", "step rejects a result that overflows",
                 "the singularity threshold is the gains' min_conditioning",
                 "failures leave no trace", "two interleaved controllers do not interfere",
                 "quintic holds the goal at and after t_final"):
        assert case in passed, case
    assert result.stderr == ""


def test_exported_symbols_carry_the_robot_prefix(folder, tmp_path):
    nm, cc = need("nm"), need("cc")
    for precision in PRECISIONS:
        for src in sources(folder, precision):
            obj = tmp_path / f"{src.stem}.{precision}.o"
            compile_c(cc, obj, [src], ["-std=c99", "-O2", "-c", "-I", str(folder),
                                       *defines(ROBOT, precision)], link=False)
            out = subprocess.run([nm, "--defined-only", "-g", str(obj)], check=True,
                                 capture_output=True, text=True).stdout
            names = [line.split()[-1] for line in out.splitlines() if line.strip()]
            assert names and all(s.startswith(f"{ROBOT}_") for s in names), names
            # No mutable globals, static or not: nothing in .data, .bss or common.
            every = subprocess.run([nm, "--defined-only", str(obj)], check=True,
                                   capture_output=True, text=True).stdout
            mutable = [line for line in every.splitlines() if line.split()[1] in "BbDdCc"]
            assert mutable == [], mutable


def test_cppcheck_finds_nothing(folder):
    cppcheck = need("cppcheck")
    files = sorted({*sources(folder, "double"), *sources(folder, "single"),
                    folder / "demo" / f"{ROBOT}_demo.c"})
    for extra in ([], defines(ROBOT, "single")):
        result = subprocess.run([cppcheck, "--std=c99", "--enable=warning,style,performance,"
                                 "portability", "--error-exitcode=1", "--quiet",
                                 "--inline-suppr", "-I", str(folder), *extra, *map(str, files)],
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0 and result.stderr.strip() == "", result.stderr


# --- single precision ----------------------------------------------------------------------

def test_float_kernel_prints_only_exact_float_literals(folder):
    from cso_codegen.codegen.firmware import float32_constant

    text = (folder / f"{ROBOT}_controller_f32.c").read_text()
    assert "#include <math.h>" not in text and f'#include "{ROBOT}_float_math.h"' in text
    body = text[text.index("static int casadi_f0"):]
    literals = re.findall(r"(?<![\w.])(\d+\.\d*(?:e[+-]\d+)?)", body)
    assert literals
    for lit in literals:
        assert float32_constant(float(lit)) == float(lit), lit
    # Every literal is a whole right-hand side (converted once, exactly), never an operand.
    for line in body.splitlines():
        if re.search(r"\d\.\d*(e[+-]\d+)?", line) and "return" not in line:
            assert re.fullmatch(r"\s*a\d+=-?\d+\.\d*(e[+-]\d+)?;", line), line
    assert not re.search(r"\(\s*!|\?\w+:0\)", body), "a float used as a truth value"


def test_single_precision_rebuild_is_exact_apart_from_the_constants(a465_fns):
    """With constants left alone, the rewrites (!c, c ? x : 0) change no value."""
    from cso_codegen.codegen.firmware import single_precision

    step = a465_fns["cso_law_step"]
    same = single_precision(step, "same", constant=float)
    rng = np.random.default_rng(7)
    for eps in (0.0, 0.02):
        for _ in range(50):
            args = [rng.uniform(-1.0, 1.0, step.size1_in(i)) for i in range(step.n_in())]
            args[6] = rng.uniform(0.05, 30.0, step.size1_in(6))
            args[6][-1] = eps
            args[0][1] = rng.choice([-1.0, 1.0]) * rng.uniform(0.3, 2.8)
            for a, b in zip(step.call(args), same.call(args)):
                assert np.array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize("robot", shipped())
def test_cortex_m4f_object_has_no_double_arithmetic(gen, robot, tmp_path):
    """Goal .text <= 8 KiB, .data + .bss <= 1 KiB, held for the paper's 3-DOF arm."""
    gcc, nm, size = need("arm-none-eabi-gcc"), need("arm-none-eabi-nm"), need("arm-none-eabi-size")
    folder = gen / robot
    fw = manifest(folder)["firmware"]
    objects = []
    for src in sources(folder, "single"):
        obj = tmp_path / f"{src.stem}.o"
        compile_c(gcc, obj, [src], [*ARM, *FLOAT_STRICT, *STRICT[1:],
                                    *defines(robot, "single"), "-I", str(folder), "-c"],
                  link=False)
        objects.append(obj)
    listing = subprocess.run([nm, "-u", *map(str, objects)], check=True,
                             capture_output=True, text=True).stdout
    undefined = {line.split()[-1] for line in listing.splitlines()
                 if line.strip() and not line.endswith(":")}
    kernels = {k["symbol"] for k in fw["kernels"]["single"].values()}
    assert not [s for s in undefined if s.startswith("__aeabi_") or s.startswith("__")]
    # Only the float libm calls the manifest lists (and the compiler's own block copies).
    assert undefined - kernels <= set(fw["libm_single"]) | {"memcpy", "memset"}, undefined
    rows = subprocess.run([size, *map(str, objects)], check=True, capture_output=True,
                          text=True).stdout.splitlines()[1:]
    text = sum(int(r.split()[0]) for r in rows)
    data_bss = sum(int(r.split()[1]) + int(r.split()[2]) for r in rows)
    assert data_bss == 0, rows                      # no mutable globals, no initialised data
    if robot == ROBOT:
        assert text <= 8 * 1024, rows
    # The double build of the same files does call the soft-float double helpers: the
    # check above is not vacuous.
    obj = tmp_path / "double.o"
    compile_c(gcc, obj, [sources(folder, "double")[1]], [*ARM, "-I", str(folder), "-c"],
              link=False)
    double_calls = subprocess.run([nm, "-u", str(obj)], check=True, capture_output=True,
                                  text=True).stdout
    assert "__aeabi_d" in double_calls and re.search(r"\bsin\b", double_calls)


# --- the C demo ----------------------------------------------------------------------------

DEMO_SERIES = {"q": "q", "qd": "qd", "q_measured": "q_measured", "u": "tau",
               "x_measured": "x", "z": "z", "xhat_dot": "xhat_dot", "s": "s", "s1": "s1"}


def build_demo(folder: Path, cc: str, precision: str, out: Path, extra=()) -> Path:
    compile_c(cc, out, [folder / "demo" / f"{ROBOT}_demo.c", *sources(folder, precision),
                        folder / f"{ROBOT}_model.c"],
              [*flags(ROBOT, precision), "-O2", *extra, "-I", str(folder)])
    return out


def run_demo(exe: Path, *args, prefix=()) -> np.ndarray:
    result = subprocess.run([*prefix, str(exe), *map(str, args)], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stderr == "", result.stderr
    lines = result.stdout.splitlines()
    return np.genfromtxt(lines, delimiter=",", names=True)


def columns(table: np.ndarray, prefix: str, n: int = 3) -> np.ndarray:
    return np.column_stack([table[f"{prefix}{i}"] for i in range(1, n + 1)])


@pytest.fixture(scope="module")
def demo_runs(folder, tmp_path_factory):
    """The demo in double and single precision (gcc -O2), whole experiment."""
    cc = need("cc")
    build = tmp_path_factory.mktemp("demo")
    return {p: run_demo(build_demo(folder, cc, p, build / f"demo_{p}")) for p in PRECISIONS}


@pytest.fixture(scope="module")
def python_reference(gen):
    from cso_codegen import load_robot
    from cso_codegen.runtime.experiment import run_experiment

    return run_experiment(robot=load_robot(ROBOT, backend="compiled", root=gen))


def test_demo_matches_the_python_experiment(demo_runs, python_reference):
    table, series = demo_runs["double"], python_reference.series
    assert len(table) == len(series["t"]) == 16001
    np.testing.assert_array_equal(table["t"], series["t"])
    for key, prefix in DEMO_SERIES.items():
        np.testing.assert_allclose(columns(table, prefix), series[key], rtol=0, atol=1e-9,
                                   err_msg=key)
    np.testing.assert_allclose(table["conditioning"], series["conditioning"], rtol=0, atol=1e-9)


# Float against double. The closed loop is discontinuous (sign(s_1), stick-slip, encoder
# counts): moving x(0) by 1e-12 m in the double run already shifts x by 0.3 mm and u by
# 0.5 V late in the run. So: (a) open loop, the float controller fed the double run's
# measurements stays within FLOAT_U_TOL of the double controller's input; (b) closed
# loop, the true poses agree to a few encoder counts (1 count = 1.6e-5 rad) in the first
# second, before the first stick-slip events, and within the experiment's own error
# bands over the whole 16 s.
FLOAT_U_TOL = 0.02           # V, open loop over the 16 s (measured: 0.011 V)
FLOAT_Z_TOL = 5e-6           # m or rad, open loop observation error (measured: 1e-6)
FLOAT_EARLY = 1.0            # s
FLOAT_EARLY_TOL = 2e-5       # m or rad, closed loop for t < 1 s (measured: 1.9e-6)
FLOAT_X_TOL = (3e-3, 3e-3, math.radians(0.5))   # closed loop, 16 s (measured 0.57/1.2 mm, 0.19 deg)


def test_float_controller_tracks_double_open_loop(folder, demo_runs, tmp_path):
    table = demo_runs["double"]
    qm = columns(table, "q_measured")
    from cso_codegen.runtime.experiment import paper_experiment

    experiment = paper_experiment()
    layout = manifest(folder)["controller"]["gain_layout"]
    vector = experiment.gains().vector(3, layout)
    T = experiment.sample_period
    t = np.arange(len(qm)) * T
    refs = experiment.trajectory.sample(t)
    results = {}
    for precision in PRECISIONS:
        api = shared_api(folder, precision, tmp_path)
        g, st, out = api.gains(vector, T, 0.05), api.State(), api.Output()
        ref0 = api.reference(refs[0][0], refs[1][0], refs[2][0])
        assert api.init(st, g, api.vec(qm[0]), ref0, 1) == 0
        taus, zs = np.empty_like(qm), np.empty_like(qm)
        for k in range(len(qm)):
            ref = api.reference(refs[0][k], refs[1][k], refs[2][k])
            assert api.step(st, g, api.vec(qm[k]), ref, out) == 0
            taus[k], zs[k] = out.tau, out.z
        results[precision] = taus, zs
    np.testing.assert_array_equal(results["double"][0], columns(table, "tau"))
    assert np.abs(results["single"][0] - results["double"][0]).max() <= FLOAT_U_TOL
    assert np.abs(results["single"][1] - results["double"][1]).max() <= FLOAT_Z_TOL


def test_float_demo_tracks_double_closed_loop(demo_runs, python_reference, gen):
    from cso_codegen import load_robot

    fk = load_robot(ROBOT, backend="compiled", root=gen).fk
    d, f = demo_runs["double"], demo_runs["single"]
    x_double, x_single = fk.batch(columns(d, "q")), fk.batch(columns(f, "q"))  # true poses
    dx = np.abs(x_double - x_single)
    early = d["t"] < FLOAT_EARLY
    assert dx[early].max() <= FLOAT_EARLY_TOL
    assert (dx.max(axis=0) <= np.array(FLOAT_X_TOL)).all(), dx.max(axis=0)
    # Both runs meet the same error bands after the first 2 s (paper: below 1 mm, 0.5 deg).
    x_d = python_reference.series["x_d"]
    settled = d["t"] >= 2.0
    for x in (x_double, x_single):
        error = np.abs(x - x_d)[settled].max(axis=0)
        assert (error <= np.array([2e-3, 2e-3, math.radians(0.5)])).all(), error


def test_demo_is_clean_under_asan_and_ubsan(folder, tmp_path):
    cc = need("gcc")
    exe = build_demo(folder, cc, "double", tmp_path / "demo_asan",
                     ["-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                      "-fno-omit-frame-pointer"])
    table = run_demo(exe)
    assert len(table) == 16001


def test_demo_is_clean_under_valgrind(folder, tmp_path):
    valgrind, cc = need("valgrind"), need("cc")
    exe = build_demo(folder, cc, "single", tmp_path / "demo_vg", ["-g"])
    table = run_demo(exe, 3.0, prefix=[valgrind, "--tool=memcheck", "--error-exitcode=3",
                                        "--leak-check=full", "--errors-for-leak-kinds=all",
                                        "-q"])
    assert len(table) == 3001


# --- CMake ---------------------------------------------------------------------------------

CMAKE_PARENT = """cmake_minimum_required(VERSION 3.13)
project(parent LANGUAGES C)
add_subdirectory({folder} {robot})
add_executable(uses_cso main.c)
target_link_libraries(uses_cso PRIVATE {robot}_cso)
"""
CMAKE_MAIN = """#include <string.h>
#include "{robot}_cso.h"
int main(void)
{{
    {robot}_cso_gains gains;
    memset(&gains, 0, sizeof gains);
    return {robot}_cso_check_gains(&gains) == {R}_CSO_ERR_GAINS ? 0 : 1;
}}
"""


@pytest.mark.parametrize("precision", PRECISIONS)
def test_cmake_builds_the_static_libraries_for_add_subdirectory(folder, precision, tmp_path):
    cmake = need("cmake")
    need("cc")
    parent = tmp_path / "parent"
    parent.mkdir()
    (parent / "CMakeLists.txt").write_text(CMAKE_PARENT.format(folder=folder, robot=ROBOT))
    (parent / "main.c").write_text(CMAKE_MAIN.format(robot=ROBOT, R=ROBOT.upper()))
    build = tmp_path / "build"
    single = "ON" if precision == "single" else "OFF"
    for cmd in ([cmake, "-S", str(parent), "-B", str(build),
                 f"-D{ROBOT.upper()}_CSO_SINGLE={single}", f"-D{ROBOT.upper()}_BUILD_DEMO=ON",
                 "-DCMAKE_C_FLAGS=-Werror", "-DCMAKE_BUILD_TYPE=Release"],
                [cmake, "--build", str(build), "-j", "2"]):
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stdout + result.stderr
    libs = {p.name for p in build.rglob("*.a")}
    assert {f"lib{ROBOT}_cso.a", f"lib{ROBOT}_controller.a", f"lib{ROBOT}.a"} <= libs, libs
    assert subprocess.run([str(build / "uses_cso")]).returncode == 0
    demo = next(build.rglob(f"{ROBOT}_demo"))
    assert len(run_demo(demo, 0.05)) == 51


# --- the benchmark module ------------------------------------------------------------------

def test_bench_firmware_reports_time_instructions_and_sizes(gen):
    need("cc")
    from cso_codegen.bench_firmware import run

    results = run(ROBOT, root=gen, steps=500, repeats=3, callgrind_steps=200)
    for precision in PRECISIONS:
        assert results[precision]["ns_per_step"] > 0
        if shutil.which("valgrind"):
            assert results[precision]["instructions_per_step"] > 100
            assert results[precision]["breakdown"]
    if shutil.which("arm-none-eabi-gcc"):
        assert results["cortex_m4f"]["total"]["text"] <= 8192
