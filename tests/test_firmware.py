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
            _fields_ = [("x", R * state_size), ("decay", R), ("decay_factor", R), ("kT", R),
                        ("samples", ctypes.c_uint64), ("ready", ctypes.c_uint)]

        class Reference(ctypes.Structure):
            _fields_ = [("x_d", R * n), ("xd_dot", R * n), ("xd_ddot", R * n)]

        class Output(ctypes.Structure):
            _fields_ = [field(p["name"], p["shape"][0]) for p in outputs]

        class Quintic(ctypes.Structure):
            _fields_ = [("start", R * n), ("delta", R * n), ("t_final", R)]

        self.Gains, self.State, self.Reference, self.Output = Gains, State, Reference, Output
        self.Quintic = Quintic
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
        self.time = getattr(lib, f"{self.robot}_cso_time")
        self.time.argtypes = (ctypes.POINTER(State), ctypes.POINTER(Gains), ctypes.c_uint64,
                              ctypes.POINTER(R))
        self.quintic_init = getattr(lib, f"{self.robot}_cso_quintic_init")
        self.quintic_init.argtypes = (ctypes.POINTER(Quintic), ctypes.POINTER(R * n),
                                      ctypes.POINTER(R * n), R)
        self.quintic_eval = getattr(lib, f"{self.robot}_cso_quintic_eval")
        self.quintic_eval.argtypes = (ctypes.POINTER(Quintic), R, ctypes.POINTER(Reference))
        for fn in (self.time, self.quintic_init, self.quintic_eval):
            fn.restype = ctypes.c_int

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

STATUS_TEST_C = Path(__file__).parent / "fixtures" / "firmware_status_test.c"


def status_test_source(robot: str) -> str:
    return STATUS_TEST_C.read_text().replace("@robot@", robot).replace("@R@", robot.upper())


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
                 "quintic holds the goal at and after t_final", "step rejects Kp = -8",
                 "step rejects k_d = 0", "step rejects sample_period < 0",
                 "step rejects k changed since init", "time rejects NULL t",
                 "quintic_eval rejects NULL reference",
                 "quintic_eval rejects a zeroed trajectory",
                 "quintic_eval rejects a t_final whose square underflows",
                 "time is exact however far the count has gone", "time past 2^32 samples",
                 "time up to the count limit", "time refuses a count beyond the limit"):
        assert case in passed, case
    assert result.stderr == ""


# --- the clock ------------------------------------------------------------------------------

DAY = 86400 * 1000   # samples at 1 kHz
CLOCK_STARTS = (2**32 - 40, 30 * DAY, 2**40)   # across 2^32, 30 days in, 35 years in


def clock_run(api: Api, start: int, steps: int = 200) -> bytes:
    """tau of ``steps`` samples of a move from the observer's measured start (s(0) != 0, so
    s_d decays), with the sample count set to ``start`` after init and the move timed from
    there; the bytes of every tau."""
    vector = np.array([6.0, 8.0, 11.0, 19.0, 24.0, 30.0, 21.0, 26.0, 31.0, 8.0, 9.0, 10.0,
                       0.08, 0.09, 0.1, 30.0, 0.5, 0.0])
    g = api.gains(vector, 1e-3, 0.05)
    q0 = np.array([1.5707963, -1.5707963, 0.1])
    traj = api.Quintic()
    assert api.quintic_init(traj, api.vec([0.40, 0.30, 0.1]), api.vec([0.45, 0.25, 0.3]),
                            0.15) == 0
    st, ref, out, t = api.State(), api.Reference(), api.Output(), api.real()
    assert api.quintic_eval(traj, 0.0, ref) == 0
    assert api.init(st, g, api.vec(q0), ref, 0) == 0
    st.samples = start
    taus = []
    for k in range(steps):
        q = q0 + 1e-3 * np.array([np.sin(0.03 * k), 0.5 * k / steps, -0.2 * k / steps])
        assert api.time(st, g, start, ctypes.byref(t)) == 0
        assert api.quintic_eval(traj, t, ref) == 0
        assert api.step(st, g, api.vec(q), ref, out) == 0
        taus.append(bytes(out)[:api.n * ctypes.sizeof(api.real)])
    assert st.samples == (start + steps) % 2**64
    return b"".join(taus)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_a_controller_started_late_matches_one_started_at_zero(folder, precision, tmp_path):
    """The step needs no absolute time and the reference is timed from the move's start:
    a count started near 2^32, 30 days or 35 years in gives the tau of a count from 0, bit
    for bit (with the old (float)samples * T, 30 days in t moves in steps of 0.25 s)."""
    api = shared_api(folder, precision, tmp_path)
    first = clock_run(api, 0)
    assert len(set(first)) > 1
    for start in CLOCK_STARTS:
        assert clock_run(api, start) == first, start


ERR_CLOCK = 9
COUNT_MAX = {"single": 2**23 - 1, "double": 2**52 - 1}


@pytest.mark.parametrize("precision", PRECISIONS)
def test_the_clock_grows_every_sample_or_says_it_cannot(folder, precision, tmp_path):
    """Timed from since = 0, the float clock stalled after 4.66 h at 1 kHz: of 16,000 steps
    past 2^24 samples, 8,000 returned the time of the one before. Now up to
    TIME_COUNT_MAX samples t grows with every sample (for any T), and beyond the call
    returns _ERR_CLOCK, t untouched."""
    api = shared_api(folder, precision, tmp_path)
    limit = COUNT_MAX[precision]
    vector = np.linspace(1.0, 2.0, api.layout[-1]["offset"] + 1)
    t = api.real()
    for period in (1e-3, 2.5e-4, 1.0 / 3.0, 0.01):
        g, st = api.gains(vector, period), api.State()
        times = []
        for count in range(limit - 16000, limit + 1):
            st.samples = count
            assert api.time(st, g, 0, ctypes.byref(t)) == 0, count
            times.append(t.value)
        assert np.all(np.diff(times) > 0), period
        beyond = (limit + 1, limit + 16000, 2**24, 2**24 + 16000, 2**53 + 3, 2**64 - 1)
        for count in [c for c in beyond if c > limit]:
            st.samples, t.value = count, -7.0
            assert api.time(st, g, 0, ctypes.byref(t)) == ERR_CLOCK and t.value == -7.0
            assert api.time(st, g, count - 5, ctypes.byref(t)) == 0
            assert t.value == api.real(5 * api.real(period).value).value


FAKE_KERNEL_C = Path(__file__).parent / "fixtures" / "fake_step_kernel.c"


def test_conditioning_that_is_not_a_number_at_most_one_is_refused(folder, tmp_path):
    """n/(|J|_F |J^-1|_F) <= 1: inf (a structurally singular J), NaN and 1.5 stop the arm;
    1 and 1 + 2^-11 (rounding) run. The kernel is a stand-in (fake_step_kernel.c) whose
    conditioning is q[0]/q[1]; min_conditioning is 0.05."""
    cc = need("cc")
    data = manifest(folder)
    step = next(f for f in data["functions"] if f["name"] == "cso_step_kernel")
    names = [p["name"] for p in step["outputs"]]
    kernels = data["firmware"]["kernels"]["double"]
    evolving = next(p for p in step["outputs"] if p["name"] == "state_next")["shape"][0]
    lib = tmp_path / "libfake.so"
    compile_c(cc, lib, [folder / f"{ROBOT}_cso.c", FAKE_KERNEL_C],
              ["-std=c99", "-O2", "-fPIC", "-shared", "-I", str(folder),
               f"-DFAKE_HEADER=\"{ROBOT}_controller.h\"",
               f"-DFAKE_INIT={kernels['init']['symbol']}",
               f"-DFAKE_STEP={kernels['step']['symbol']}", f"-DFAKE_N={data['dof']}",
               f"-DFAKE_STATE={4 * data['dof']}", f"-DFAKE_EVOLVING={evolving}",
               f"-DFAKE_CONDITIONING={names.index('conditioning')}",
               f"-DFAKE_OUTPUTS={len(names)}"])
    api = Api(lib, folder, "double")
    g = api.gains(np.linspace(1.0, 2.0, data["controller"]["gain_layout"][-1]["offset"] + 1),
                  1e-3, 0.05)
    ref = api.reference([0.1] * 3, [0.0] * 3, [0.0] * 3)
    ERR_SINGULAR = 5
    for q01, want in (((1.0, 0.0), ERR_SINGULAR), ((0.0, 0.0), ERR_SINGULAR),
                      ((1.5, 1.0), ERR_SINGULAR), ((-1.0, 0.0), ERR_SINGULAR),
                      ((0.01, 1.0), ERR_SINGULAR), ((1.0, 1.0), 0),
                      ((1.0 + 2.0**-11, 1.0), 0), ((0.5, 1.0), 0)):
        q = api.vec([*q01, 0.3])
        st = api.State()
        assert api.init(st, g, q, ref, 1) == want, q01
        good = api.State()
        assert api.init(good, g, api.vec([0.5, 1.0, 0.3]), ref, 1) == 0
        before, out = bytes(good), api.Output()
        assert api.step(good, g, q, ref, out) == want, q01
        if want != 0:
            assert bytes(good) == before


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


def casadi_mx_suppressions(files) -> list[str]:
    """cppcheck suppressions, line by line, for two patterns of CasADi's MX printing in the
    double controller unit (cso_law_step calls the kernel): a scalar result the callee
    wrote through a pointer (``res1[k]=(&w25)``), read afterwards, which cppcheck takes for
    uninitialised; and the C89 loop counter of CasADi's ``casadi_copy`` helper."""
    out = []
    for path in files:
        lines = Path(path).read_text().splitlines()
        for number, line in enumerate(lines, 1):
            if re.fullmatch(r"\s*if \(res\[\d+\]\) res\[\d+\]\[0\] = w\d+;", line):
                out.append(f"--suppress=uninitvar:{path}:{number}")
            if (line.strip() == "casadi_int i;" and number > 1
                    and lines[number - 2].startswith("void casadi_copy(")):
                out.append(f"--suppress=variableScope:{path}:{number}")
    return out


def test_cppcheck_finds_nothing(folder):
    cppcheck = need("cppcheck")
    files = sorted({*sources(folder, "double"), *sources(folder, "single"),
                    folder / "demo" / f"{ROBOT}_demo.c"})
    target = sorted((folder / "target").glob("*.c"))   # the bare-metal example, its startup
    assert len(target) == 3
    result = subprocess.run([cppcheck, "--std=c99", "--enable=warning,style,performance,"
                             "portability", "--error-exitcode=1", "--quiet", "-I", str(folder),
                             "-I", str(folder / "target"), *defines(ROBOT, "single"),
                             "-D__arm__", *map(str, target)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stderr.strip() == "", result.stderr
    for extra in ([], defines(ROBOT, "single")):
        result = subprocess.run([cppcheck, "--std=c99", "--enable=warning,style,performance,"
                                 "portability", "--error-exitcode=1", "--quiet",
                                 "--inline-suppr", *casadi_mx_suppressions(files), "-I",
                                 str(folder), *extra, *map(str, files)],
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


def test_float_kernel_has_no_null_tests_and_the_rewrite_is_exact(folder):
    from cso_codegen.codegen.firmware import FirmwareError, without_null_tests

    text = (folder / f"{ROBOT}_controller_f32.c").read_text()
    assert "NULL tests of arg[i] and res[i] are removed" in text
    assert not re.search(r"(?:arg|res)\[\d+\]\s*(?:\?|!=\s*0)", text)
    assert "arg[4][0]" in text and "res[0][0]=" in text
    casadi = ("/* CasADi */\n  a0=arg[4]? arg[4][3] : 0;\n  if (res[1]!=0) res[1][2]=a0;\n"
              "  if (res[12]!=0) res[12][0]=a17;\n")
    assert without_null_tests(casadi).split("*/\n", 2)[-1] == (
        "  a0=arg[4][3];\n  res[1][2]=a0;\n  res[12][0]=a17;\n")
    # The double unit: only the step kernel's function lost the tests of its inputs (the
    # firmware and cso_law_step give every input; cso_law_step leaves the probe NULL, so
    # the output tests stay); cso_law_init, which the runtime calls, keeps CasADi's.
    double = (folder / f"{ROBOT}_controller.c").read_text()
    note = double.index("NULL tests of arg[i] are removed")
    kernel = double[note:double.index("\n}\n", note)]
    assert f"({ROBOT}_cso_step_kernel)" in kernel and "? arg" not in kernel
    assert kernel.count("if (res[") == double.count("if (res[") - double[:note].count(
        "if (res[") - double[note + len(kernel):].count("if (res[") > 0
    assert double.count("? arg[") > 5
    with pytest.raises(FirmwareError, match="NULL tests of another form"):
        without_null_tests("/* x */\n  if (arg[0]!=0) casadi_copy(arg[0], 3, w);\n")


def test_single_precision_rebuild_is_exact_apart_from_the_constants(a465_fns):
    """With constants left alone, the rewrites (!c, c ? x : 0) change no value."""
    from cso_codegen.codegen.firmware import single_precision

    step = a465_fns["cso_law_step"].expand()  # the kernel called on sin q, cos q, exp(-kt)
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
    from cso_codegen.runtime.loop.run import run_experiment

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
    from cso_codegen.runtime.experiment.definition import paper_experiment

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
    # Both runs meet the paper's error bands after the first 2 s: below 1 mm and 0.5 deg
    # (measured: double 0.40 / 0.79 mm, 0.19 deg; float 0.40 / 0.78 mm, 0.21 deg).
    x_d = python_reference.series["x_d"]
    settled = d["t"] >= 2.0
    for x in (x_double, x_single):
        error = np.abs(x - x_d)[settled].max(axis=0)
        assert (error <= np.array([1e-3, 1e-3, math.radians(0.5)])).all(), error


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

@pytest.fixture(scope="module")
def bench_results(gen):
    need("cc")
    from cso_codegen.bench.firmware import run

    return run(ROBOT, root=gen, steps=500, repeats=3, callgrind_steps=200, target=False)


def test_bench_firmware_reports_time(bench_results, gen):
    for precision in PRECISIONS:
        assert bench_results[precision]["ns_per_step"] > 0
    assert Path(bench_results["artifacts"]).resolve() == (gen / ROBOT).resolve()


def test_bench_firmware_states_why_it_regenerates(tmp_path):
    from cso_codegen.bench.firmware import _artifacts

    art, source = _artifacts("two_link_planar", tmp_path / "empty", tmp_path)
    assert "firmware" in art.manifest and art.folder.is_relative_to(tmp_path)
    assert source.startswith("regenerated in a temporary folder (") and "empty" in source


def test_bench_firmware_counts_instructions_under_callgrind(bench_results):
    need("valgrind")
    for precision in PRECISIONS:
        assert 500 < bench_results[precision]["instructions_per_step"] <= 2000
        assert bench_results[precision]["breakdown"]
    from cso_codegen.bench.firmware import X86_GUARD

    # the regression guard of the x86-64 double step (measured 979 with gcc 12 -O2)
    assert bench_results["double"]["instructions_per_step"] <= X86_GUARD[
        "instructions_per_step"]


def test_bench_firmware_reports_cortex_m4f_sizes(bench_results):
    need("arm-none-eabi-gcc")
    need("arm-none-eabi-size")
    sizes = bench_results["cortex_m4f"]
    assert 0 < sizes["total"]["text"] <= sizes["guard"]["text"] == 9216
    assert sizes["total"]["data"] == sizes["total"]["bss"] == 0
