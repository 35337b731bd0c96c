"""The firmware on every common MCU core, emulated (``cso_codegen/codegen/targets.py``).

The replay harness of ``test_target.py`` (the Cortex-M4F's) built for a Cortex-M3 (soft
float, QEMU ``mps2-an385``), a Cortex-M7 (``mps2-an500``, float and double builds), a
Cortex-M33 (``mps2-an505``) and an RV32IMAFC (``virt``, picolibc): at -Os and -O2, tau
of every sample of the paper's experiment (a465_planar, 16,001 samples) and of the
six-axis move (a465, 2,001 samples) is the x86-64 float build's, bit for bit; the M7's
double build's is the x86-64 double build's, bit for bit, for both robots (its atan2,
sin, cos and exp are the firmware's own), and links no soft-float helper, and so is an
RV32IMAFDC's (ilp32d, picolibc); the float builds of every core (the M7's too) link
no soft-float double helper. The bench's per-core figures stay within their guards.
Everything skips, saying why, where a cross-compiler or QEMU is absent.
"""

from __future__ import annotations

import subprocess

import pytest
from test_firmware import ROBOT, build_demo, generated_root, manifest, need, run_demo
from test_target import paper_replay, six_axis_replay

from cso_codegen.codegen import targets

OPTS = ("-Os", "-O2")
CORES = ("cortex-m3", "cortex-m7", "cortex-m33", "rv32imafc")


def core_or_skip(name: str) -> targets.Core:
    core = targets.CORES[name]
    why = targets.missing_tools(core)
    if why:
        pytest.skip(why)
    return core


@pytest.fixture(scope="module")
def gen():
    return generated_root()


@pytest.fixture(scope="module")
def replays(gen, tmp_path_factory):
    build = tmp_path_factory.mktemp("cores_demo")
    demo = run_demo(build_demo(gen / ROBOT, need("gcc"), "single", build / "demo"))
    return {ROBOT: paper_replay(demo), "a465": six_axis_replay(gen)}


@pytest.fixture(scope="module")
def harnesses(gen, replays, tmp_path_factory):
    """(folder, harness) per robot and precision, and the x86-64 gcc -O2 tau of each."""
    out = {}
    for robot, replay in replays.items():
        data = manifest(gen / robot)
        for precision in ("single", "double"):
            folder = tmp_path_factory.mktemp(f"{robot}_{precision}")
            harness = targets.write_replay(folder, data, replay, precision)
            exe = targets.build_host(folder, gen / robot, data, harness, need("gcc"), "-O2",
                                     "host", precision)
            text = subprocess.run([str(exe)], capture_output=True, text=True,
                                  check=True).stdout
            out[robot, precision] = (folder, harness,
                                     targets.parse_replay(text, len(replay.q)).tau)
    return out


def run_core(core, gen, robot, harnesses, opt, precision="single"):
    folder, harness, host = harnesses[robot, precision]
    data = manifest(gen / robot)
    sub = folder / f"{core.name}{opt}"
    sub.mkdir(exist_ok=True)
    targets.write_support(sub, data, core)
    elf = targets.build_image(core, sub, gen / robot, data, harness, opt, "replay", precision)
    run = targets.parse_replay(targets.run_image(core, elf), len(host))
    return elf, run, host


@pytest.mark.parametrize("robot", [ROBOT, "a465"])
@pytest.mark.parametrize("name", CORES)
def test_the_whole_replay_on_the_core_is_bit_identical_to_x86(gen, harnesses, name, robot):
    core = core_or_skip(name)
    for opt in OPTS:
        elf, run, host = run_core(core, gen, robot, harnesses, opt)
        differ = [k for k, (a, b) in enumerate(zip(run.tau, host)) if a != b]
        assert len(run.tau) == len(host) and not differ, (
            f"{name} {opt}: {len(differ)} samples differ, first {differ[:1]}")
        assert len(set(run.tau)) > 0.9 * len(host)
        helpers = targets.soft_float_helpers(core, elf)
        # every core, the M7 too: sin_cos has no libm fallback beyond its range any more
        # (newlib's cosf of the M7 multilib pulled in __aeabi_l2d)
        assert helpers["double"] == [], (name, opt, helpers["double"])
        if core.fpu:
            assert helpers["float"] == [], (name, opt, helpers["float"])
        else:
            assert "__aeabi_fmul" in helpers["float"]   # soft float: the helpers do the work


@pytest.mark.parametrize("robot", [ROBOT, "a465"])
@pytest.mark.parametrize("name", ["cortex-m7", "rv32imafdc"])
def test_the_double_build_runs_on_a_double_fpu(gen, harnesses, robot, name):
    """The M7 (newlib) and an RV32 with the D extension (picolibc): no soft-float helper
    linked; the paper's experiment and the six-axis move in double are the x86-64 double
    build's, bit for bit: the double kernel's atan2 (the a465's Euler angles), sin and
    cos (the init's) and the wrapper's exp are the firmware's own (<robot>_double_math.h
    with <ROBOT>_CSO_OWN_MATH, which the harness defines), not the C libraries', which
    differ in the last bit (with newlib's, every one of the a465's samples differed)."""
    core = core_or_skip(name)
    for opt in OPTS:
        elf, run, host = run_core(core, gen, robot, harnesses, opt, "double")
        assert targets.soft_float_helpers(core, elf) == {"double": [], "float": []}
        assert len(run.tau) == len(host)
        differ = [k for k, (a, b) in enumerate(zip(run.tau, host)) if a != b]
        assert not differ, f"{robot} {opt}: {len(differ)} samples differ, first {differ[:1]}"
        assert len(set(run.tau)) > 0.9 * len(host)
        libm = {n for n in subprocess.run([core.prefix + "nm", str(elf)], capture_output=True,
                                          text=True, check=True).stdout.split()
                if n in ("atan2", "exp", "sin", "cos")}
        assert libm <= {"sin", "cos"}, libm   # sin_cos's fallback beyond 4e5 only
        text = subprocess.run([core.prefix + "objdump", "-d", str(elf)],
                              capture_output=True, text=True, check=True).stdout
        assert (".f64" if core.arch == "arm" else "fmul.d") in text


@pytest.mark.parametrize("robot", [ROBOT, "a465"])
def test_core_figures_are_within_their_guards(gen, robot):
    from cso_codegen.bench.firmware import CORE_GUARDS, core_figures
    from cso_codegen.runtime.load.artifacts import find_artifacts

    art = find_artifacts(robot, gen)
    ran = 0
    for name in (*CORES, "cortex-m7 double", "rv32imafdc double"):   # the M4F: test_target.py
        core = targets.CORES[name.split()[0]]
        if targets.missing_tools(core):
            continue
        precision = "double" if name.endswith("double") else "single"
        # -Os only (the bench measures -O2 too; test_target.py guards the M4F at both),
        # the same 3 steps traced and counted
        figures = core_figures(art, core, precision, steps=3, traced=3, opts=("-Os",))
        guard = CORE_GUARDS[name][robot]
        for opt in ("-Os",):
            f = figures[opt]
            assert 0.5 * guard["instructions"] < f["instructions_exact"] <= guard[
                "instructions"], (name, opt, f["instructions_exact"])
            # the SysTick count (a tick: 40 or 50 instructions, over 3 steps) or minstret
            # also counts the call
            assert -20 <= f["instructions_calibrated"] - f["instructions_exact"] <= 40, (
                name, f)
            assert 100 < f["stack_painted"] <= guard["stack"], (name, opt, f["stack_painted"])
            assert 0 < f["sizes"]["text"] <= guard["text"], (name, opt, f["sizes"])
            assert f["sizes"]["data"] == f["sizes"]["bss"] == 0
            low, high = f["cycles"]
            assert f["instructions_exact"] <= low <= high < 4 * f["instructions_exact"]
        ran += 1
    if not ran:
        pytest.skip("no cross-compiler or QEMU for any core")
