"""The float firmware on its target: a Cortex-M4F, emulated (QEMU ``-M mps2-an386``).

A bare-metal image (startup, linker script, semihosting: templates ``target_*.j2``)
replays recorded joint measurements through ``<robot>_cso_step`` and writes tau of every
sample as float bits; the same harness built for x86-64 writes the same bits:

- a465_planar: the whole paper experiment, fed the measured q of the x86 float demo's
  run, whose tau it must also reproduce;
- a465 (six axes): 2 s of a joint move;
- the clock: a count started near 2^32 or 30 days in (32-bit ``long`` on this core)
  gives the tau of a count started at 0;
- the bench's target figures stay within their guards;
- the bare-metal example (SysTick interrupt, fake encoder, safe state) behaves.

Everything skips, saying why, where arm-none-eabi-gcc or qemu-system-arm is absent.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from test_firmware import ROBOT, build_demo, columns, generated_root, manifest, need, run_demo

from cso_codegen.codegen import target_m4f
from cso_codegen.thresholds import SINGULARITY_THRESHOLD

HOST_BUILDS = (("gcc", "-O0"), ("gcc", "-O2"), ("gcc", "-Os"), ("clang", "-O2"))
ARM_OPTS = ("-Os", "-O2")


def tools() -> None:
    why = target_m4f.missing_tools()
    if why:
        pytest.skip(why)


@pytest.fixture(scope="module")
def gen():
    tools()
    return generated_root()


def replay_everywhere(folder, replay: target_m4f.Replay, tmp_path, sources=(),
                      hosts=HOST_BUILDS, opts=ARM_OPTS) -> dict:
    """tau lines of ``replay`` from every host build and every Cortex-M4F build."""
    data = manifest(folder)
    tmp_path.mkdir(parents=True, exist_ok=True)
    target_m4f.write_support(tmp_path, data)
    harness = target_m4f.write_replay(tmp_path, data, replay)
    runs = {}
    for cc, opt in hosts:
        if shutil.which(cc) is None:
            continue
        exe = target_m4f.build_host(tmp_path, folder, data, harness, cc, opt, f"host_{cc}{opt}",
                                    sources)
        text = target_m4f._run([str(exe)], "host replay").stdout
        runs[f"x86-64 {cc} {opt}"] = target_m4f.parse_replay(text, len(replay.q))
    for opt in opts:
        elf = target_m4f.build_image(tmp_path, folder, data, harness, opt, f"m4f{opt}",
                                     sources=sources)
        runs[f"cortex-m4f {opt}"] = target_m4f.parse_replay(
            target_m4f.run_image(elf, "-icount", "shift=0"), len(replay.q))
    assert any(k.startswith("x86") for k in runs), "no host compiler"
    return runs


def assert_all_equal(runs: dict) -> list[str]:
    labels = list(runs)
    first = runs[labels[0]].tau
    for label in labels[1:]:
        other = runs[label].tau
        assert len(other) == len(first), label
        differ = [k for k, (a, b) in enumerate(zip(first, other)) if a != b]
        assert not differ, (f"{label} differs from {labels[0]} at {len(differ)} samples, "
                            f"first {differ[0]}: {other[differ[0]]} vs {first[differ[0]]}")
    return first


def float_bits(values: np.ndarray) -> list[str]:
    return [" ".join(f"{int(b):08x}" for b in row)
            for row in np.asarray(values, dtype=np.float32).view(np.uint32)]


def paper_replay(demo: np.ndarray, samples: int | None = None, **changes) -> target_m4f.Replay:
    from cso_codegen.runtime.experiment.definition import paper_experiment

    experiment = paper_experiment()
    layout = manifest(generated_root() / ROBOT)["controller"]["gain_layout"]
    q = columns(demo, "q_measured")[:samples]
    fields = dict(q=q.tolist(), gains=[float(v) for v in experiment.gains().vector(3, layout)],
                  sample_period=experiment.sample_period, min_conditioning=SINGULARITY_THRESHOLD,
                  start=list(experiment.trajectory.start), goal=list(experiment.trajectory.goal),
                  t_final=experiment.trajectory.t_final,
                  observer_start=experiment.observer_start)
    fields.update(changes)
    return target_m4f.Replay(**fields)


@pytest.fixture(scope="module")
def float_demo(gen, tmp_path_factory):
    """The x86 float demo's whole run (gcc -O2): q_measured and tau of every sample."""
    build = tmp_path_factory.mktemp("float_demo")
    return run_demo(build_demo(gen / ROBOT, need("gcc"), "single", build / "demo"))


def test_paper_experiment_on_the_m4f_is_bit_identical_to_x86(gen, float_demo, tmp_path):
    runs = replay_everywhere(gen / ROBOT, paper_replay(float_demo), tmp_path)
    tau = assert_all_equal(runs)
    assert len(tau) == 16001
    # ... and it is the tau the x86 float demo applied in its closed loop.
    assert tau == float_bits(columns(float_demo, "tau"))
    assert len(set(tau)) > 15000                   # a run in motion, not a constant


@pytest.fixture(scope="module")
def six_axis_move(gen):
    return six_axis_replay(gen)


def six_axis_replay(gen: Path) -> target_m4f.Replay:
    """2 s at 1 kHz of a465 joints on a smooth path, read through the encoders."""
    from cso_codegen import load_robot

    data = manifest(gen / "a465")
    joints = data["plant"]["joints"]
    lo, hi = (np.array([j[k] for j in joints]) for k in ("lower", "upper"))
    sign = np.array([1, -1, 1, -1, 1, -1])
    q0 = 0.5 * (lo + hi) + 0.15 * (hi - lo) * sign
    t = np.arange(2001) * 1e-3
    s = np.clip(t / 1.5, 0.0, 1.0)
    shape = s**3 * (10 - 15 * s + 6 * s**2)
    q = q0 + np.outer(shape, 0.2 * sign) + 0.002 * np.sin(7.0 * t)[:, None]
    resolution = np.array([2 * math.pi / j["encoder_counts"] for j in joints])
    q = np.round(q / resolution) * resolution
    fk = load_robot("a465", backend="compiled", root=gen).fk
    n = 6
    layout = data["controller"]["gain_layout"]
    values = {"Kp": np.linspace(6, 11, n), "Lambda_x": np.linspace(19, 30, n),
              "Lambda_z": np.linspace(21, 31, n), "K_beta": np.linspace(8, 10, n),
              "K_gamma": np.linspace(0.08, 0.1, n), "k_d": [30.0], "k": [0.01],
              "sign_eps": [0.0]}
    gains = [float(v) for e in layout for v in values[e["name"]]]
    return target_m4f.Replay(q=q.tolist(), gains=gains, sample_period=1e-3,
                             min_conditioning=0.02, start=[float(v) for v in fk(q[0])],
                             goal=[float(v) for v in fk(q[-1])], t_final=1.5,
                             observer_start="measured")


def test_six_axis_move_on_the_m4f_is_bit_identical_to_x86(gen, six_axis_move, tmp_path):
    """The six-axis float firmware calls libm only beyond its own routines' ranges: the
    step's atan2 and the init's sin, cos (x(0) = f(q(0))) and exp (the decay factor) are
    the firmware's own (<robot>_float_math.h, <robot>_cso.c), so with each machine's own
    libm (glibc on x86-64, newlib on the M4F) tau is bit-identical at every sample of
    every build. Before those routines, glibc's and newlib's sinf, cosf and expf made tau
    differ by up to 0.011 V."""
    tau = assert_all_equal(replay_everywhere(gen / "a465", six_axis_move, tmp_path))
    assert len(tau) == 2001 and len(set(tau)) > 1900


@pytest.mark.parametrize("clock_start", [2**32 - 40, 30 * 86400 * 1000])
def test_clock_started_late_on_the_m4f_matches_a_start_at_zero(gen, float_demo, tmp_path,
                                                               clock_start):
    """The first 1.5 s of the experiment, observer started at x(0) (so s_d decays)."""
    runs = {}
    for start in (0, clock_start):
        folder = tmp_path / str(start)
        folder.mkdir()
        replay = paper_replay(float_demo, 1500, observer_start="measured", clock_start=start)
        data = manifest(gen / ROBOT)
        target_m4f.write_support(folder, data)
        harness = target_m4f.write_replay(folder, data, replay)
        elf = target_m4f.build_image(folder, gen / ROBOT, data, harness, "-Os", "clock")
        runs[start] = target_m4f.parse_replay(target_m4f.run_image(elf, "-icount", "shift=0"),
                                              1500).tau
    assert runs[clock_start] == runs[0]
    assert len(set(runs[0])) > 1400


@pytest.mark.parametrize("robot", ["a465_planar", "a465"])
def test_target_figures_are_within_their_guards(gen, robot):
    from cso_codegen.bench.firmware import TARGET_GUARDS, target_figures
    from cso_codegen.runtime.load.artifacts import find_artifacts

    figures = target_figures(find_artifacts(robot, gen), steps=100, traced=3)
    guard = TARGET_GUARDS[robot]
    for opt in ARM_OPTS:
        f = figures[opt]
        assert 0.5 * guard["instructions"] < f["instructions_exact"] <= guard["instructions"]
        # the two methods agree: the calibrated one also counts the call (~7 instructions)
        assert 0 <= f["instructions_calibrated"] - f["instructions_exact"] <= 20, f
        assert f["instructions_per_tick"] == pytest.approx(40.0, rel=1e-3)
        assert 100 < f["stack_painted"] <= guard["stack"], f
        assert f["stack_usage_step_frame"] <= f["stack_painted"]
        assert 0 < f["sizes"]["text"] <= guard["text"] and f["sizes"]["data"] == 0
        assert f["sizes"]["bss"] == 0
        assert sum(f["mix"].values()) == pytest.approx(f["instructions_exact"])
        low, high = f["cycles"]
        assert f["instructions_exact"] < low <= high < 4 * f["instructions_exact"]


def build_baremetal(folder: Path, build: Path, *definitions: str) -> Path:
    cmake = need("cmake")
    target = folder / "target"
    for cmd in ([cmake, "-S", str(target), "-B", str(build),
                 f"-DCMAKE_TOOLCHAIN_FILE={target / 'arm-none-eabi.cmake'}",
                 "-DCMAKE_BUILD_TYPE=Release", "-DCMAKE_C_FLAGS_RELEASE=-Os -Werror",
                 *definitions],
                [cmake, "--build", str(build), "-j", "2"]):
        target_m4f._run(cmd, "cmake")
    return build / f"{ROBOT}_baremetal.elf"


def run_baremetal(elf: Path) -> tuple[int, str]:
    import subprocess

    result = subprocess.run(["qemu-system-arm", *target_m4f.QEMU_MACHINE, "-icount",
                             "shift=0,sleep=off", "-kernel", str(elf)], capture_output=True,
                            text=True, timeout=300)
    return result.returncode, result.stdout


def test_baremetal_example_tracks_under_its_timer_interrupt(gen, tmp_path):
    """SysTick at T runs the step on the fake encoders; after 2 s the pose error (the
    controller's own x, encoder-resolution) is within the paper's 1 mm / 0.5 deg."""
    code, text = run_baremetal(build_baremetal(gen / ROBOT, tmp_path / "ok",
                                               "-DBAREMETAL_SECONDS=2.2"))
    assert code == 0, text
    lines = dict(line.rsplit(" ", 1) for line in text.splitlines() if " " in line
                 and not line.startswith("max"))
    assert lines["samples"] == "2200" and text.rstrip().endswith("ok"), text
    assert "amplifiers driven" in text
    assert int(lines["control (interrupt to amplifiers) at most [1e-3 T]"]) <= 10
    error = [int(v) for v in next(line for line in text.splitlines()
                                  if line.startswith("max")).split("]")[1].split()]
    assert 0 < error[0] <= 1000 and 0 < error[1] <= 1000, error          # µm
    assert 0 < error[2] <= math.radians(0.5) * 1e6, error                  # µrad


def test_baremetal_example_goes_to_a_safe_state_on_a_bad_status(gen, tmp_path):
    code, text = run_baremetal(build_baremetal(gen / ROBOT, tmp_path / "fault",
                                               "-DBAREMETAL_SECONDS=1", "-DBAREMETAL_FAULT_AT=500"))
    assert code == 4, text
    assert "safe state at sample 500: joint measurement q is not finite" in text, text
    assert "amplifiers at 0 V" in text and "samples 500" in text
