"""The firmware on every common MCU core, in emulation: the replay harness of
``target_m4f.py`` (``target_replay.c.j2``) built for each core of :data:`CORES` and run
under QEMU, so tau can be compared byte for byte with the x86-64 build.

- Cortex-M3 (QEMU ``mps2-an385``): no FPU, the float firmware in soft float;
- Cortex-M4F (``mps2-an386``, FPv4-SP): the core ``target_m4f.py`` describes;
- Cortex-M7 (``mps2-an500``, FPv5 with double precision): the float build and the double
  build, which must link no soft-float helper;
- Cortex-M33 (``mps2-an505``, FPv5-SP, secure state);
- RV32IMAFC (``qemu-system-riscv32 -M virt -bios none``, picolibc, ilp32f): machine
  mode, semihosting, ``minstret`` for the instructions of a step; RV32IMAFDC (ilp32d)
  on the same machine for the double build.

Instructions per step: on the Arm cores, SysTick under ``-icount shift=0`` calibrated
against a loop of known length (``target_m4f``); on RV32, ``minstret``, which QEMU counts
exactly under ``-icount``. The exact count and the instruction mix come from a
``-singlestep -d exec`` trace of a few steps, and :func:`cycle_estimate` turns the mix
into cycles with a per-core model (stated in its result).
"""

from __future__ import annotations

import re
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path

from . import target_m4f
from .target_m4f import TargetError, _run, parse_replay


@dataclass(frozen=True)
class Core:
    name: str
    arch: str                        # "arm" or "riscv"
    cflags: tuple[str, ...]
    machine: tuple[str, ...]         # qemu machine arguments
    precisions: tuple[str, ...] = ("single",)
    code_origin: str = "0x00000000"
    ram_origin: str = "0x20000000"
    fpu: str = ""                    # what the FPU computes in hardware: "", "single", "double"
    extra: dict = field(default_factory=dict)

    @property
    def prefix(self) -> str:
        return "arm-none-eabi-" if self.arch == "arm" else "riscv64-unknown-elf-"

    @property
    def qemu(self) -> str:
        return "qemu-system-arm" if self.arch == "arm" else "qemu-system-riscv32"


_ARM_QEMU = ("-nographic", "-monitor", "none", "-serial", "none",
             "-semihosting-config", "enable=on,target=native")
CORES = {
    "cortex-m3": Core("cortex-m3", "arm", ("-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft"),
                      ("-M", "mps2-an385", *_ARM_QEMU)),
    "cortex-m4f": Core("cortex-m4f", "arm", tuple(target_m4f.ARM_CFLAGS[1:5]),
                       ("-M", "mps2-an386", *_ARM_QEMU), fpu="single"),
    "cortex-m7": Core("cortex-m7", "arm", ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16",
                                           "-mfloat-abi=hard"),
                      ("-M", "mps2-an500", *_ARM_QEMU), precisions=("single", "double"),
                      fpu="double"),
    # Secure state: SSRAM1's secure alias for code (the reset VTOR), SSRAM2/3's for data.
    "cortex-m33": Core("cortex-m33", "arm", ("-mcpu=cortex-m33", "-mthumb",
                                             "-mfpu=fpv5-sp-d16", "-mfloat-abi=hard"),
                       ("-M", "mps2-an505", *_ARM_QEMU), code_origin="0x10000000",
                       ram_origin="0x38000000", fpu="single"),
    "rv32imafc": Core("rv32imafc", "riscv", ("-march=rv32imafc", "-mabi=ilp32f",
                                             "-mcmodel=medany", "--specs=picolibc.specs"),
                      ("-M", "virt", "-bios", "none", "-nographic", "-monitor", "none",
                       "-serial", "none", "-semihosting-config", "enable=on,target=native"),
                      fpu="single"),
    # The same machine with the D extension (QEMU's rv32 has it), for the double build.
    "rv32imafdc": Core("rv32imafdc", "riscv", ("-march=rv32imafdc", "-mabi=ilp32d",
                                               "-mcmodel=medany", "--specs=picolibc.specs"),
                       ("-M", "virt", "-bios", "none", "-nographic", "-monitor", "none",
                        "-serial", "none", "-semihosting-config", "enable=on,target=native"),
                       precisions=("double",), fpu="double"),
}
PACKAGES = {"arm": "gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm",
            "riscv": "gcc-riscv64-unknown-elf picolibc-riscv64-unknown-elf qemu-system-misc"}


def missing_tools(core: Core) -> str | None:
    """Why ``core`` cannot be used here, or None."""
    for tool in (core.prefix + "gcc", core.qemu):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (apt-get install {PACKAGES[core.arch]})"
    if core.arch == "riscv":
        probe = _run([core.prefix + "gcc", "-print-file-name=picolibc.specs"],
                     "riscv gcc").stdout.strip()
        if not Path(probe).is_file():
            return "picolibc for riscv64-unknown-elf is not installed " \
                   "(apt-get install picolibc-riscv64-unknown-elf)"
    return None


def write_support(folder: Path, manifest: dict, core: Core) -> None:
    """startup.c, semihosting.c/.h and target.ld of ``core`` into ``folder``."""
    env = target_m4f._environment()
    names = {"startup.c": "target_startup.c.j2", "semihosting.c": "target_semihosting.c.j2",
             "semihosting.h": "target_semihosting.h.j2", "target.ld": "target.ld.j2"}
    if core.arch == "riscv":
        names.update({"startup.c": "target_riscv_startup.c.j2",
                      "target.ld": "target_riscv.ld.j2"})
    for name, template in names.items():
        (folder / name).write_text(env.get_template(template).render(
            robot=manifest["robot"], versions=target_m4f._versions(manifest),
            code_origin=core.code_origin, ram_origin=core.ram_origin))


def bits(value: float, precision: str) -> str:
    if precision == "double":
        return f"0x{struct.unpack('<Q', struct.pack('<d', value))[0]:016x}ull"
    return target_m4f.bits(value)


def write_replay(folder: Path, manifest: dict, replay: target_m4f.Replay,
                 precision: str = "single") -> Path:
    """The harness source of ``replay`` in ``precision`` into ``folder``; its path."""
    path = folder / f"replay_{precision}.c"

    def b(v):
        return bits(v, precision)

    path.write_text(target_m4f._environment().get_template("target_replay.c.j2").render(
        robot=manifest["robot"], versions=target_m4f._versions(manifest),
        dof=int(manifest["dof"]), gains=manifest["controller"]["gain_layout"],
        q=[[b(v) for v in row] for row in replay.q],
        gain_values=[b(v) for v in replay.gains], sample_period=b(replay.sample_period),
        min_conditioning=b(replay.min_conditioning), start=[b(v) for v in replay.start],
        goal=[b(v) for v in replay.goal], t_final=b(replay.t_final),
        observer_start=replay.observer_start, clock_start=int(replay.clock_start),
        calibration=target_m4f.CALIBRATION, precision=precision))
    return path


def firmware_sources(art_folder: Path, manifest: dict, precision: str) -> list[Path]:
    if precision == "single":
        return target_m4f.firmware_sources(art_folder, manifest)
    return [art_folder / s for s in manifest["firmware"]["sources"]["double"]]


def _define(manifest: dict, precision: str) -> list[str]:
    """The firmware build's macros: <ROBOT>_CSO_SINGLE, or for double the one that puts
    <robot>_double_math.h's atan2, sin, cos and exp in place of libm's (the same bits on
    every core; the manifest's ``firmware.double_define``, absent from robots generated
    before it: their double build calls libm)."""
    if precision == "single":
        return [f"-D{manifest['robot'].upper()}_CSO_SINGLE"]
    define = manifest["firmware"].get("double_define")
    return [f"-D{define}"] if define else []


def build_image(core: Core, folder: Path, art_folder: Path, manifest: dict, harness: Path,
                opt: str, name: str, precision: str = "single", extra=()) -> Path:
    """A bare-metal ELF of ``harness`` + the firmware of ``precision`` for ``core``."""
    elf = folder / f"{name}.elf"
    cmd = [core.prefix + "gcc", "-std=c99", *core.cflags, "-fno-math-errno", opt, *extra,
           *_define(manifest, precision), "-I", str(art_folder), "-I", str(folder),
           "-nostartfiles", "-T", str(folder / "target.ld"), "-Wl,--gc-sections",
           "-ffunction-sections", "-o", str(elf), str(folder / "startup.c"),
           str(folder / "semihosting.c"), str(harness),
           *map(str, firmware_sources(art_folder, manifest, precision)), "-lm"]
    _run(cmd, core.prefix + "gcc")
    return elf


def build_host(folder: Path, art_folder: Path, manifest: dict, harness: Path, cc: str,
               opt: str, name: str, precision: str = "single") -> Path:
    exe = folder / name
    _run([cc, "-std=c99", opt, *_define(manifest, precision), "-I", str(art_folder), "-o",
          str(exe), str(harness), *map(str, firmware_sources(art_folder, manifest, precision)),
          "-lm"], cc)
    return exe


def run_image(core: Core, elf: Path, timeout: float = 600) -> str:
    """stdout of the image under QEMU ``-icount shift=0``; exit status 0 required."""
    return _run([core.qemu, *core.machine, "-icount", "shift=0", "-kernel", str(elf)],
                core.qemu, timeout).stdout


# Soft-float helpers of libgcc: the Arm EABI names and the generic ones (add, sub, mul,
# div, neg, compare, convert) of double (df) and float (sf).
_GENERIC = r"__(add|sub|mul|div|neg|cmp|eq|ne|lt|le|gt|ge|unord|pow[i]?)({t})[23]|" \
           r"__float(un)?[sdt]i{t}|__fix(uns)?{t}[sdt]i"
_DOUBLE_HELPER = re.compile(r"^(__aeabi_(dadd|dsub|drsub|dmul|ddiv|dneg|dcmp\w+|cdcmp\w+|"
                            r"cdrcmp\w+|d2\w+|[iul]+2d|f2d)|__extendsfdf2|__truncdfsf2|"
                            + _GENERIC.format(t="df") + r")$")
_FLOAT_HELPER = re.compile(r"^(__aeabi_(fadd|fsub|frsub|fmul|fdiv|fneg|fcmp\w+|cfcmp\w+|"
                           r"cfrcmp\w+|f2[iul]\w*|[iul]+2f)|" + _GENERIC.format(t="sf")
                           + r")$")


def soft_float_helpers(core: Core, elf: Path) -> dict[str, list[str]]:
    """The libgcc soft-float helpers defined in ``elf`` (linked in), double and float."""
    text = _run([core.prefix + "nm", str(elf)], "nm").stdout
    names = [line.split()[-1] for line in text.splitlines() if line.split()]
    return {"double": sorted(n for n in names if _DOUBLE_HELPER.match(n)),
            "float": sorted(n for n in names if _FLOAT_HELPER.match(n))}


def sizes(core: Core, objects: list[Path]) -> dict:
    rows = _run([core.prefix + "size", *map(str, objects)], "size").stdout.splitlines()[1:]
    return {k: sum(int(r.split()[i]) for r in rows) for i, k in enumerate(("text", "data",
                                                                              "bss"))}


# --- exact count, instruction mix, cycles ------------------------------------------------

def _symbols(core: Core, elf: Path) -> list[tuple[int, int, str]]:
    text = _run([core.prefix + "nm", "-n", "-S", str(elf)], "nm").stdout
    out = []
    for line in text.splitlines():
        part = line.split()
        if len(part) == 4 and part[2] in "tTW":
            out.append((int(part[0], 16), int(part[1], 16), part[3]))
    return sorted(out)


def exact_steps(core: Core, elf: Path, step_symbol: str, folder: Path) -> list[list[int]]:
    """The pcs executed by every call of ``step_symbol``, from a -singlestep trace."""
    log = folder / "trace.log"
    _run([core.qemu, *core.machine, "-singlestep", "-d", "exec,nochain", "-D", str(log),
          "-kernel", str(elf)], f"{core.qemu} (trace)")
    symbols = _symbols(core, elf)
    entry = next(a for a, _, n in symbols if n == step_symbol)
    main = next((a, a + s) for a, s, n in symbols if n == "main")
    steps, current = [], None
    with log.open() as handle:
        for line in handle:
            match = target_m4f._TRACE_PC.search(line)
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


def _disassembly(core: Core, elf: Path) -> dict[int, tuple[str, str, int]]:
    text = _run([core.prefix + "objdump", "-d", "--no-show-raw-insn", str(elf)],
                "objdump").stdout
    rows = {}
    for line in text.splitlines():
        match = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if match and not line.rstrip().endswith(":"):
            rows[int(match.group(1), 16)] = (match.group(2), match.group(3).split("#")[0]
                                             .split(";")[0].split("@")[0].strip(), 0)
    pcs = sorted(rows)
    for a, b in zip(pcs, pcs[1:]):
        m, o, _ = rows[a]
        rows[a] = (m, o, min(b - a, 4))
    return rows


# RV32 cycle model of a simple in-order single-issue core (e.g. SiFive E31/E76-class):
# 1 cycle an instruction, loads 2, taken branches and jumps 3 (2-cycle refill), mul 1,
# div/rem 33, fdiv.s/fsqrt.s 20, fmadd.s & co 1 (pipelined), other fp 1.
_RV_BRANCH = ("beq", "bne", "blt", "bge", "bltu", "bgeu", "beqz", "bnez", "blez", "bgez",
              "bltz", "bgtz", "bgt", "ble", "bgtu", "bleu", "j", "jal", "jr", "jalr", "ret",
              "call", "tail")


def _riscv_class(mnemonic: str) -> str:
    m = mnemonic.split(".")[0] if not mnemonic.startswith("c.") else mnemonic[2:].split(".")[0]
    if m in _RV_BRANCH:
        return "branch"
    if m in ("fdiv", "fsqrt"):
        return "fp divide/sqrt"
    if m in ("flw", "fsw", "fld", "fsd"):
        return "fp load/store"
    if m.startswith("f"):
        return "fp arithmetic/move"
    if m in ("lw", "lh", "lhu", "lb", "lbu", "sw", "sh", "sb", "lwsp", "swsp"):
        return "load/store"
    if m in ("div", "divu", "rem", "remu"):
        return "divide"
    if m in ("mul", "mulh", "mulhu", "mulhsu"):
        return "multiply"
    return "data processing"


def cycle_estimate(core: Core, steps: list[list[int]], elf: Path) -> dict:
    """Instruction mix and estimated cycles per step (means over ``steps``)."""
    if core.arch == "arm":
        code = _disassembly(core, elf)
        saved = target_m4f._disassembly
        target_m4f._disassembly = lambda _elf: code
        try:
            out = target_m4f.cycle_estimate(steps, elf)
        finally:
            target_m4f._disassembly = saved
        out["model"] = ("the Cortex-M4 TRM's timings (" + out["model"].split(": ", 1)[1]
                        + ")" + ("; the M7 issues two instructions a cycle at best, so it "
                                 "is an upper bound there" if core.name == "cortex-m7"
                                 else ""))
        return out
    from collections import Counter

    code = _disassembly(core, elf)
    mix: Counter = Counter()
    low = high = 0
    for pcs in steps:
        for i, pc in enumerate(pcs):
            mnemonic, _operands, size = code.get(pc, ("?", "", 4))
            kind = _riscv_class(mnemonic)
            mix[kind] += 1
            nxt = pcs[i + 1] if i + 1 < len(pcs) else None
            taken = nxt is not None and nxt != pc + size
            c = {"branch": (3, 3) if taken else (1, 1), "fp divide/sqrt": (20, 20),
                 "fp load/store": (2, 2), "load/store": (2, 2), "divide": (33, 33)}.get(
                     kind, (1, 1))
            low += c[0]
            high += c[1]
    count = max(len(steps), 1)
    return {"instructions": sum(len(p) for p in steps) / count,
            "mix": {k: v / count for k, v in sorted(mix.items(), key=lambda kv: -kv[1])},
            "cycles": [low / count, high / count],
            "model": "in-order single-issue RV32: 1 cycle an instruction, loads/stores 2, "
                     "taken branch/jump 3, div/rem 33, fdiv.s/fsqrt.s 20"}


def temp_folder():
    return target_m4f.temp_folder()


__all__ = ["CORES", "Core", "TargetError", "build_host", "build_image", "cycle_estimate",
           "exact_steps", "missing_tools", "parse_replay", "run_image", "sizes",
           "soft_float_helpers", "write_replay", "write_support"]
