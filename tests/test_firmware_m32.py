"""The float firmware on a 32-bit x86 host (``gcc -m32`` / ``clang -m32``: x87 arithmetic,
FLT_EVAL_METHOD = 2, every float expression evaluated in 80-bit registers).

The replay harness of the target tests (``target_replay.c.j2``) runs ``<robot>_cso_step``
over the paper's experiment (a465_planar, the x86-64 float demo's measured q) and the
six-axis move (a465): every step must return OK with the gains init accepted, at -O0
and -O2 under gcc, at -O2 under clang (which keeps floats in 80-bit registers across
statements; clang -O0 stores them). With SSE arithmetic (``-msse2 -mfpmath=sse``, evaluation
method 0) tau is also the x86-64 build's, bit for bit; with x87 arithmetic it is within
the float-vs-double tolerance of it (measured: at most 0.0105 V). Skips, saying why, where the
multilib runtime (``apt-get install gcc-multilib``) is absent.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from test_firmware import FLOAT_U_TOL, ROBOT, build_demo, generated_root, manifest, need, run_demo
from test_target import paper_replay, six_axis_replay

from cso_codegen.codegen import target_m4f

X87_BUILDS = (("gcc", "-O0"), ("gcc", "-O2"), ("clang", "-O2"))
PROBE = """#include <float.h>
#include <math.h>
#include <stdio.h>
int main(void) { printf("%d\\n", (int)FLT_EVAL_METHOD); return sqrtf(4.0f) != 2.0f; }
"""


def evaluation_method(cc: str, tmp_path, *flags: str) -> int | str:
    """FLT_EVAL_METHOD of ``cc -m32 flags``, or why such a program cannot be built here."""
    src = tmp_path / "probe.c"
    src.write_text(PROBE)
    exe = tmp_path / "probe"
    built = subprocess.run([cc, "-m32", "-std=c99", *flags, "-o", str(exe), str(src), "-lm"],
                           capture_output=True, text=True)
    if built.returncode != 0:
        return (f"{cc} -m32 cannot build a program here (apt-get install gcc-multilib): "
                f"{built.stderr.strip()[:200]}")
    return int(subprocess.run([str(exe)], capture_output=True, text=True,
                              check=True).stdout)


@pytest.fixture(scope="module")
def gen():
    return generated_root()


@pytest.fixture(scope="module")
def replays(gen, tmp_path_factory):
    build = tmp_path_factory.mktemp("m32_demo")
    demo = run_demo(build_demo(gen / ROBOT, need("gcc"), "single", build / "demo"))
    return {ROBOT: paper_replay(demo), "a465": six_axis_replay(gen)}


def replay(folder, data, harness, cc, opt, name, samples, extra) -> list[str]:
    exe = target_m4f.build_host(harness.parent, folder, data, harness, cc, opt, name,
                                extra=extra)
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and "failed" not in run.stdout, (
        f"{name}: {run.stdout[-300:]}{run.stderr[-300:]}")
    return target_m4f.parse_replay(run.stdout, samples).tau


def values(tau: list[str]) -> np.ndarray:
    return np.array([[int(v, 16) for v in line.split()] for line in tau],
                    dtype=np.uint32).view(np.float32)


@pytest.mark.parametrize("robot", [ROBOT, "a465"])
def test_32bit_x86_steps_every_sample_with_the_gains_init_accepted(gen, replays, robot,
                                                                    tmp_path):
    """Before the step rounded k * T through a volatile, it compared the product under
    excess precision with the float init stored, which is never equal: init returned OK
    and every step _ERR_GAINS, at every optimisation level. And before sin_cos and exp
    rounded x * 2/pi + magic through memory under excess precision, clang -O2 (which keeps
    floats in 80-bit registers across statements) computed k as a non-integer: the a465's
    init saw a conditioning of 1.1e-8 and refused."""
    gcc = need("gcc")
    method = evaluation_method(gcc, tmp_path)
    if isinstance(method, str):
        pytest.skip(method)
    assert method == 2                     # x87: the case this test is about
    folder, data = gen / robot, manifest(gen / robot)
    rep = replays[robot]
    harness = target_m4f.write_replay(tmp_path, data, rep)
    samples = len(rep.q)
    x86_64 = replay(folder, data, harness, gcc, "-O2", "x86_64", samples, ())
    ran = 0
    for cc, opt in X87_BUILDS:
        if shutil.which(cc) is None or isinstance(evaluation_method(cc, tmp_path), str):
            continue
        tau = replay(folder, data, harness, cc, opt, f"x87_{cc}{opt}", samples, ("-m32",))
        assert len(tau) == samples and len(set(tau)) > 0.9 * samples
        assert np.abs(values(tau) - values(x86_64)).max() <= FLOAT_U_TOL, (cc, opt)
        ran += 1
    assert ran >= 2
    # SSE arithmetic on the same 32-bit host: the x86-64 tau, bit for bit.
    assert evaluation_method(gcc, tmp_path, "-msse2", "-mfpmath=sse") == 0
    sse = replay(folder, data, harness, gcc, "-O2", "sse32", samples,
                 ("-m32", "-msse2", "-mfpmath=sse"))
    assert sse == x86_64
