"""The float firmware on its target: a Cortex-M4F in emulation (QEMU's MPS2 AN386 board).

Used by ``bench_firmware.py`` and the tests. A bare-metal image is built from the
templates ``target_startup.c.j2`` (vector table, reset handler), ``target.ld.j2`` (the
board's memory map) and ``target_semihosting.*.j2`` (output and exit), plus a replay
harness (``target_replay.c.j2``) that runs ``<robot>_cso_step`` over a recorded joint
measurement and writes tau of every sample as float bits. The same harness builds on the
host, so the two outputs can be compared byte for byte.

Instructions per step, two methods (they agree to within a few instructions):

- *calibrated*: QEMU ``-icount shift=0`` makes one instruction one nanosecond of virtual
  time; SysTick counts the board's 25 MHz processor clock, so one tick is 40
  instructions. The harness reads SysTick around every step and calibrates the tick
  against a loop of known length in the same run; the sum over all steps divided by their
  number is the mean, to ±40 instructions / steps.
- *exact*: QEMU ``-singlestep -d exec,nochain`` logs every instruction executed; the
  count runs from the step's first instruction until control is back in ``main``. The
  same log gives the step's instruction mix, from which :func:`cycle_estimate` estimates
  cycles with the Cortex-M4 TRM's per-class timings.
"""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

# -fno-math-errno as the generated CMakeLists.txt sets it for the float firmware library.
ARM_CFLAGS = ("-std=c99", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
              "-mfloat-abi=hard", "-fno-math-errno")
QEMU_MACHINE = ("-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                "-semihosting-config", "enable=on,target=native")
INSTRUCTIONS_PER_TICK = 40    # 1 ns per instruction (-icount shift=0), 25 MHz SysTick
CALIBRATION = 200_000         # instructions of the harness's calibration loop
SUPPORT = {"startup.c": "target_startup.c.j2", "semihosting.c": "target_semihosting.c.j2",
           "semihosting.h": "target_semihosting.h.j2", "target.ld": "target.ld.j2"}


class TargetError(RuntimeError):
    """A build or an emulated run failed."""


def missing_tools() -> str | None:
    """Why the target cannot be used here, or None."""
    for tool in ("arm-none-eabi-gcc", "qemu-system-arm"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (apt-get install gcc-arm-none-eabi " \
                   "libnewlib-arm-none-eabi qemu-system-arm)"
    return None


def _environment():
    import jinja2

    from .emit import templates_dir

    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates_dir())),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=True, lstrip_blocks=True)


def _versions(manifest: dict) -> dict:
    g = manifest["generator"]
    return {"toolkit": g["toolkit"], "sympy": g["sympy"], "casadi": g["casadi"]}


def write_support(folder: Path, manifest: dict) -> None:
    """startup.c, semihosting.c/.h and target.ld for ``manifest``'s robot into ``folder``."""
    env = _environment()
    for name, template in SUPPORT.items():
        (folder / name).write_text(env.get_template(template).render(
            robot=manifest["robot"], versions=_versions(manifest)))


def bits(value: float) -> str:
    """The binary32 bits of ``value`` (rounded to float) as a C hex literal."""
    return f"0x{struct.unpack('<I', struct.pack('<f', value))[0]:08x}u"


@dataclass(frozen=True)
class Replay:
    """What the harness replays: joint measurements, gains, a quintic move, the clock."""

    q: list[list[float]]            # one row of n joint angles per sample [rad]
    gains: list[float]              # cso_law_init's gain layout
    sample_period: float
    min_conditioning: float
    start: list[float]
    goal: list[float]
    t_final: float
    observer_start: str = "desired"
    clock_start: int = 0            # state.samples after init; the move is timed from it


def write_replay(folder: Path, manifest: dict, replay: Replay) -> Path:
    """The harness source for ``replay`` into ``folder``; its path."""
    path = folder / "replay.c"
    path.write_text(_environment().get_template("target_replay.c.j2").render(
        robot=manifest["robot"], versions=_versions(manifest), dof=int(manifest["dof"]),
        gains=manifest["controller"]["gain_layout"],
        q=[[bits(v) for v in row] for row in replay.q],
        gain_values=[bits(v) for v in replay.gains],
        sample_period=bits(replay.sample_period),
        min_conditioning=bits(replay.min_conditioning),
        start=[bits(v) for v in replay.start], goal=[bits(v) for v in replay.goal],
        t_final=bits(replay.t_final), observer_start=replay.observer_start,
        clock_start=int(replay.clock_start), calibration=CALIBRATION))
    return path


def _run(cmd, what: str, timeout: float = 600) -> subprocess.CompletedProcess:
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0:
        raise TargetError(f"{what} failed ({result.returncode}): {' '.join(map(str, cmd))}\n"
                          f"{result.stdout[-2000:]}{result.stderr[-2000:]}")
    return result


def firmware_sources(art_folder: Path, manifest: dict) -> list[Path]:
    single = manifest["firmware"]["sources"]["single"]
    if not single:
        raise TargetError(f"{manifest['robot']}: no float kernel: "
                          f"{manifest['firmware']['single_precision']}")
    return [art_folder / s for s in single]


def build_image(folder: Path, art_folder: Path, manifest: dict, harness: Path, opt: str,
                name: str, extra=(), sources=()) -> Path:
    """A bare-metal ELF of ``harness`` + the float firmware, at optimisation ``opt``."""
    elf = folder / f"{name}.elf"
    cmd = ["arm-none-eabi-gcc", *ARM_CFLAGS, opt, *extra,
           f"-D{manifest['robot'].upper()}_CSO_SINGLE", "-I", str(art_folder), "-I",
           str(folder), "-nostartfiles", "-T", str(folder / "target.ld"),
           "-Wl,--gc-sections", "-ffunction-sections", "-o", str(elf),
           str(folder / "startup.c"), str(folder / "semihosting.c"), str(harness),
           *map(str, firmware_sources(art_folder, manifest)), *map(str, sources), "-lm"]
    _run(cmd, "arm-none-eabi-gcc")
    return elf


def build_host(folder: Path, art_folder: Path, manifest: dict, harness: Path, cc: str,
               opt: str, name: str, sources=(), extra=()) -> Path:
    """The same harness for the host, float build (``extra``: more flags, e.g. -m32)."""
    exe = folder / name
    _run([cc, "-std=c99", opt, *extra, f"-D{manifest['robot'].upper()}_CSO_SINGLE", "-I",
          str(art_folder), "-o", str(exe), str(harness),
          *map(str, firmware_sources(art_folder, manifest)), *map(str, sources), "-lm"], cc)
    return exe


def run_image(elf: Path, *qemu_args, timeout: float = 600) -> str:
    """stdout of the image under QEMU (``-icount shift=0``); exit status 0 required."""
    return _run(["qemu-system-arm", *QEMU_MACHINE, *qemu_args, "-kernel", str(elf)],
                "qemu-system-arm", timeout).stdout


@dataclass(frozen=True)
class ReplayResult:
    tau: list[str]          # one line of hex float bits per sample
    instructions: float     # mean per step, calibrated SysTick method (0 on the host)
    stack: int              # deepest bytes below the caller's SP a step wrote (0 on host)
    calibration: float      # measured instructions per SysTick tick


def parse_replay(text: str, samples: int) -> ReplayResult:
    lines = text.splitlines()
    tau, summary = lines[:samples], dict(
        zip(*[iter(" ".join(lines[samples:]).split())] * 2))
    ticks, reads = int(summary["ticks"]), int(summary["reads"])
    calibration = int(summary["calibration"])
    per_tick = CALIBRATION / (calibration - reads) if calibration > reads else 0.0
    return ReplayResult(tau=tau, instructions=(ticks - samples * reads) * per_tick / samples,
                        stack=int(summary["stack"]), calibration=per_tick)


# --- exact count and instruction mix ------------------------------------------------------

_TRACE_PC = re.compile(r"\[[0-9a-f]+/([0-9a-f]+)/")


def _symbols(elf: Path) -> list[tuple[int, int, str]]:
    text = _run(["arm-none-eabi-nm", "-n", "-S", str(elf)], "nm").stdout
    out = []
    for line in text.splitlines():
        part = line.split()
        if len(part) == 4 and part[2] in "tTW":
            out.append((int(part[0], 16), int(part[1], 16), part[3]))
    return sorted(out)


def _disassembly(elf: Path) -> dict[int, tuple[str, str, int]]:
    """pc -> (mnemonic, operands, size in bytes)."""
    text = _run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", str(elf)],
                "objdump").stdout
    rows = {}
    for line in text.splitlines():
        match = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if match and not line.rstrip().endswith(":"):
            rows[int(match.group(1), 16)] = (match.group(2), match.group(3).split(";")[0]
                                             .split("@")[0].strip(), 0)
    pcs = sorted(rows)
    for a, b in zip(pcs, pcs[1:]):
        m, o, _ = rows[a]
        rows[a] = (m, o, min(b - a, 4))
    return rows


def exact_steps(elf: Path, step_symbol: str, folder: Path) -> list[list[int]]:
    """The pcs executed by every call of ``step_symbol``, from a -singlestep trace."""
    log = folder / "trace.log"
    _run(["qemu-system-arm", *QEMU_MACHINE, "-singlestep", "-d", "exec,nochain", "-D",
          str(log), "-kernel", str(elf)], "qemu-system-arm (trace)")
    symbols = _symbols(elf)
    entry = next(a for a, _, n in symbols if n == step_symbol)
    main = next((a, a + s) for a, s, n in symbols if n == "main")
    steps, current = [], None
    with log.open() as handle:
        for line in handle:
            match = _TRACE_PC.search(line)
            if not match:
                continue
            pc = int(match.group(1), 16)
            if current is None:
                if pc == entry:
                    current = [pc]
            elif main[0] <= pc < main[1]:
                steps.append(current)
                current = None
            else:
                current.append(pc)
    log.unlink()
    return steps


# Cortex-M4 Technical Reference Manual (ARM DDI 0439B, 3.3 "Instruction set summary") and
# the Cortex-M4 FPU (ibid. 7.2.3 "FPU instruction set" cycle counts). P, the pipeline
# refill of a taken branch, is 1 to 3 cycles: the estimate is given at P = 1 and P = 3.
# Loads and stores cost 2 unless the previous instruction was one too (pipelined: 1).
FP_CYCLES = {"vdiv": 14, "vsqrt": 14, "vmla": 3, "vmls": 3, "vnmla": 3, "vnmls": 3,
             "vfma": 3, "vfms": 3, "vfnma": 3, "vfnms": 3, "vldr": 2, "vstr": 2}
_BRANCHES = ("b", "bl", "blx", "bx", "cbz", "cbnz", "tbb", "tbh")


def _base(mnemonic: str) -> str:
    m = mnemonic.split(".")[0]
    conds = ("eq", "ne", "cs", "cc", "hs", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge",
             "lt", "gt", "le", "al")
    for c in conds:
        if m.endswith(c) and m[:-len(c)] in _BRANCHES + ("it",):
            return m[:-len(c)]
    return m


def _register_count(operands: str) -> int:
    inside = operands[operands.find("{") + 1:operands.find("}")]
    count = 0
    for part in inside.split(","):
        part = part.strip()
        if "-" in part:
            lo, hi = (int(re.sub(r"\D", "", p)) for p in part.split("-"))
            count += hi - lo + 1
        elif part:
            count += 1
    return count


def instruction_class(mnemonic: str, operands: str) -> str:
    base = _base(mnemonic)
    if base in _BRANCHES:
        return "branch"
    if base.startswith("v"):
        if base in ("vdiv", "vsqrt"):
            return "fp divide/sqrt"
        if base in ("vldr", "vstr", "vldm", "vstm", "vpush", "vpop") or base.startswith(
                ("vldm", "vstm")):
            return "fp load/store"
        if base in FP_CYCLES:
            return "fp multiply-accumulate"
        return "fp arithmetic/move"
    if base.startswith(("ldm", "stm", "push", "pop")):
        return "load/store multiple"
    if base.startswith(("ldr", "str")):
        return "load/store"
    if base in ("sdiv", "udiv"):
        return "divide"
    return "data processing"


def cycle_estimate(steps: list[list[int]], elf: Path) -> dict:
    """Instruction mix and estimated cycles of the traced steps (means per step)."""
    code = _disassembly(elf)
    mix: Counter = Counter()
    low = high = 0
    for pcs in steps:
        previous_ldst = False
        for i, pc in enumerate(pcs):
            mnemonic, operands, size = code.get(pc, ("?", "", 2))
            kind = instruction_class(mnemonic, operands)
            mix[kind] += 1
            base = _base(mnemonic)
            nxt = pcs[i + 1] if i + 1 < len(pcs) else None
            taken = nxt is not None and nxt != pc + size
            writes_pc = operands.split(",")[0].strip() == "pc" or (
                kind == "load/store multiple" and "pc" in operands)
            regs = _register_count(operands) if "{" in operands else 1
            if kind == "branch":
                c = (2, 4) if taken else (1, 1)
            elif kind == "fp divide/sqrt":
                c = (14, 14)
            elif kind == "fp multiply-accumulate":
                c = (FP_CYCLES.get(base, 3),) * 2
            elif kind == "fp load/store":
                n = 1 + regs if base in ("vpush", "vpop") or base.startswith(("vldm", "vstm")) \
                    else 2
                c = (n, n)
            elif kind == "load/store multiple":
                c = (1 + regs + (1 if writes_pc else 0), 1 + regs + (3 if writes_pc else 0))
            elif kind == "load/store":
                n = 1 if previous_ldst else 2
                n += 1 if base in ("ldrd", "strd") else 0
                c = (n + (1 if writes_pc else 0), n + (3 if writes_pc else 0))
            elif kind == "divide":
                c = (2, 12)
            else:
                c = (1 + (1 if writes_pc else 0), 1 + (3 if writes_pc else 0))
            previous_ldst = kind == "load/store"
            low += c[0]
            high += c[1]
    count = max(len(steps), 1)
    return {"instructions": sum(len(p) for p in steps) / count,
            "mix": {k: v / count for k, v in sorted(mix.items(), key=lambda kv: -kv[1])},
            "cycles": [low / count, high / count],
            "model": "Cortex-M4 TRM (DDI 0439B) 3.3 and 7.2.3: data processing 1, load/store "
                     "2 (1 pipelined after another), LDM/STM/PUSH/POP 1+N, taken branch "
                     "1+P with P = 1..3, VADD/VMUL/VCMP/VMOV 1, VLDR/VSTR 2, VPUSH/VPOP 1+N, "
                     "VMLA/VFMA 3, VDIV/VSQRT 14, SDIV/UDIV 2..12; zero-wait-state memory"}


def temp_folder() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="cso-m4f-")
