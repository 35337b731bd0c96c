"""Emission: CasADi's C, template-rendered API/build files, manifest, serialized functions.

Compute, print and write are separate steps (docs/DESIGN.md): :func:`render_robot`
returns the artifact as ``{file name: bytes}`` without touching the disk, and
:func:`write_tree` (``tree.py``) puts a finished set of artifacts in place all or nothing,
so a failed or killed run never leaves a half-written ``generated/``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import casadi as ca
import jinja2
import sympy as sp

from derive.model import RobotModel
from derive.report import model_report
from derive.task import task_of

from .casadi_c import casadi_sources
from .firmware import (
    manifest_section,
    own_math_routes,
    render_firmware,
    step_kernel_without_null_tests,
)
from .functions import FunctionSpec, function_specs, trig_variant
from .law import OBSERVER_START, gain_layout, law_specs
from .tree import diff_tree, write_files, write_tree  # noqa: F401  (re-exported)
from .trig import sincos_constants

TOOLKIT_VERSION = "0.1.0"
# Every generated header is <robot>_<suffix>.h, and no system header's name ends in one of
# these suffixes (tests/test_generated_c.py scans the compilers' include folders): a
# robot named "features" or "math" cannot shadow <features.h> or <math.h>.
FLAT_SUFFIX = "_flat"  # <robot>_flat.h/.c: the flat <name>_eval / <name>_batch API
HEADER_SUFFIXES = (FLAT_SUFFIX, "_model", "_controller", "_controller_f32", "_cso",
                   "_float_math", "_double_math")
SERIALIZED_NAME = "functions.casadi"
TRIG_CHUNK = 32  # states of a batch whose joint sines the flat API computes together

def templates_dir() -> Path:
    """`templates/` of the source tree, or its copy inside an installed wheel."""
    packaged = Path(__file__).resolve().parent.parent / "templates"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "templates"


def _bytecode_cache() -> jinja2.BytecodeCache | None:
    """The compiled templates, kept in ``<compile cache>/jinja`` (``$CSO_CACHE_DIR``, as
    the runtime's libraries): compiling the templates is a fifth of a three-axis derive.
    jinja2 keys each entry by the template's source, so an edited template is compiled
    afresh. None (compile every time) where that folder cannot be made."""
    from cso_codegen.runtime.load.compiled import cache_dir

    folder = cache_dir() / "jinja"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return jinja2.FileSystemBytecodeCache(str(folder)) if os.access(folder, os.W_OK) else None


@functools.lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    """One environment per process: each template is compiled once for all robots."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        bytecode_cache=_bytecode_cache(),
    )


def _work_sizes(fn: ca.Function) -> dict[str, int]:
    return {"arg": int(fn.sz_arg()), "res": int(fn.sz_res()), "iw": int(fn.sz_iw()),
            "w": int(fn.sz_w())}


def _port_json(port) -> dict:
    return {"name": port.name, "shape": [port.rows, port.cols], "unit": port.unit,
            "meaning": port.meaning}


def _function_json(spec: FunctionSpec, fn: ca.Function, unit: str) -> dict:
    return {
        "name": spec.name,
        "symbol": fn.name(),
        "unit": unit,
        "doc": spec.doc,
        "inputs": [_port_json(p) for p in spec.inputs],
        "outputs": [_port_json(p) for p in spec.outputs],
        "work": _work_sizes(fn),
    }


def _trig_json(fn: ca.Function) -> dict | None:
    """The function of ``fn``'s ports plus sin q, cos q that the flat API calls with its
    own sin/cos (functions.trig_variant): symbol and work sizes; None if there is none."""
    inner = trig_variant(fn)
    return None if inner is None else {"symbol": inner.name(), "work": _work_sizes(inner)}


def _parameter_json(params) -> list[dict]:
    return [{"symbol": str(p.symbol), "value": p.value, "meaning": p.meaning} for p in params]


def _units(model: RobotModel) -> list[tuple[str, tuple[FunctionSpec, ...]]]:
    """Translation units: the model (plant, tests) and the model-free controller."""
    name = model.description.name
    return [(f"{name}_model", function_specs(model)), (f"{name}_controller", law_specs(model))]


def manifest(model: RobotModel, functions: Mapping[str, ca.Function],
             files: Mapping[str, bytes], firmware: dict | None = None) -> dict:
    """The machine-readable contract of one generated robot (sorted keys when dumped)."""
    desc = model.description
    data = {
        "robot": desc.name,
        "title": desc.title,
        "dof": desc.dof,
        "task": desc.task,
        "task_coordinates": task_of(desc.task).describe(desc.joints),
        "description": {"file": Path(desc.path).name, "sha256": desc.sha256},
        "generator": {"toolkit": TOOLKIT_VERSION, "sympy": sp.__version__,
                      "casadi": ca.__version__},
        "functions": [_function_json(s, functions[s.name], unit)
                      for unit, specs in _units(model) for s in specs],
        "controller": {"gain_layout": gain_layout(desc.dof),
                       "observer_start": OBSERVER_START,
                       "state_layout": ["xhat", "xhat_dot_o", "sigma", "s0"]},
        "parameters": {
            "kinematic": _parameter_json(model.symbols.kinematic),
            "gravity": _parameter_json(model.symbols.dynamic),
            "theta": _parameter_json(model.theta),
        },
        "plant": {
            "gravity_direction": list(desc.gravity_direction),
            "joints": [
                {"name": j.name, "type": j.type, "coulomb_friction": j.coulomb_friction,
                 "viscous_friction": j.viscous_friction, "rotor_inertia": j.rotor_inertia,
                 "torque_per_volt": j.torque_per_volt, "voltage_limit": j.voltage_limit,
                 "encoder_counts": j.encoder_counts,
                 "encoder_resolution": j.encoder_resolution,
                 "lower": j.lower, "upper": j.upper,
                 "velocity_limit": j.velocity_limit, "sources": dict(j.sources)}
                for j in desc.joints
            ],
        },
        "files": {k: hashlib.sha256(v).hexdigest() for k, v in sorted(files.items())},
    }
    if firmware is not None:
        data["firmware"] = firmware
    return data


def serialize(functions: Mapping[str, ca.Function]) -> bytes:
    """All functions in one CasADi serialization (loadable without a C compiler)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, SERIALIZED_NAME)
        writer = ca.FileSerializer(path)
        writer.pack(list(functions.values()))
        del writer
        return Path(path).read_bytes()


def render_robot(model: RobotModel, functions: Mapping[str, ca.Function]) -> dict[str, bytes]:
    """Every file of ``generated/<robot>/`` as bytes; nothing is written."""
    name = model.description.name
    env = _environment()
    units = _units(model)
    context = {
        "robot": name,
        "title": model.description.title,
        "dof": model.description.dof,
        "task": model.description.task,
        "functions": [
            {"spec": s, "symbol": functions[s.name].name(), "work": _work_sizes(functions[s.name]),
             "in_size": sum(p.size for p in s.inputs),
             "out_size": sum(p.size for p in s.outputs),
             "trig": _trig_json(functions[s.name])}
            for _, specs in units for s in specs
        ],
        "units": [unit for unit, _ in units],
        "versions": {"sympy": sp.__version__, "casadi": ca.__version__,
                     "toolkit": TOOLKIT_VERSION},
        "report": model_report(model),
        "description_file": Path(model.description.path).name,
        "description_sha256": model.description.sha256,
        "sources": [f"{unit}.c" for unit, _ in units] + [f"{name}{FLAT_SUFFIX}.c"],
        "sincos": sincos_constants("double"),
        "trig_chunk": TRIG_CHUNK,
    }
    files: dict[str, bytes] = {}
    for unit, specs in units:
        callees = {trig_variant(functions[s.name]).name(): functions[s.name].name()
                   for s in specs if trig_variant(functions[s.name]) is not None}
        files.update(casadi_sources(unit, {s.name: functions[s.name] for s in specs},
                                    hoist=unit.endswith("_model"), callees=callees))
    controller = f"{name}_controller.c"   # the firmware's double kernel: no NULL tests
    files[controller] = step_kernel_without_null_tests(files[controller],
                                                       functions["cso_step_kernel"].name())
    files[controller], context["own_double"] = own_math_routes(files[controller], name)
    firmware_files, firmware = render_firmware(model, dict(functions), env, context)
    files.update(firmware_files)
    context["firmware"] = firmware
    for template, target in (("api.h.j2", f"{name}{FLAT_SUFFIX}.h"),
                             ("api.c.j2", f"{name}{FLAT_SUFFIX}.c"),
                             ("CMakeLists.txt.j2", "CMakeLists.txt"),
                             ("MODEL.md.j2", "MODEL.md"), ("README.md.j2", "README.md")):
        files[target] = env.get_template(template).render(**context).encode()
    files[SERIALIZED_NAME] = serialize(functions)
    data = manifest(model, functions, files, manifest_section(firmware))
    files["manifest.json"] = (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()
    return files
