"""Typed fields out of parsed TOML, and the rigid-body checks every reader shares.

:class:`FieldReader` raises :class:`~derive.description_types.DescriptionError` naming
the file and the field path (``joints[2].limits``); the TOML reader and the URDF
import's ``[[joints]]`` overrides both use it.
"""

from __future__ import annotations

import math
from typing import Any

from .description_types import DescriptionError, Matrix3

NAME_RULE = "must be a lower-case identifier (letters, digits, '_'; starting with a letter)"
#: a robot's name prefixes every generated file (``<name>_controller_f32.c``), cache entry
#: (``lib<name>-<key>.json``) and C symbol; a file name holds at most 255 bytes
MAX_ROBOT_NAME = 64
#: what a joint's actuator may reach: the float firmware holds ±V and τ = k·V in single
#: precision (FLT_MAX 3.4e38), and k·V must be a finite torque (1e308 V overflowed)
MAX_VOLTAGE = 1e6
MAX_TORQUE_PER_VOLT = 1e6
#: robot names that would make a generated ``<name>.h`` shadow a C or POSIX header (or
#: CasADi's) under ``-I.``; a folder of the same name is the output writer's concern
#: robot names refused: CasADi's own C helpers are casadi_<name>, so a robot "casadi"
#: would emit symbols that clash with them. C headers need no list: every generated header
#: is <robot>_<suffix>.h, a name no system header has (codegen/emit.py, HEADER_SUFFIXES).
RESERVED_NAMES = frozenset({"casadi"})
#: characters a title (or a description's file name) may hold: it is pasted into C
#: comments, Markdown and JSON, where none of them starts or ends anything
TEXT_CHARACTERS = frozenset(
    "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 .,:;()+-_/'&%=@!")
TEXT_RULE = ("may hold only ASCII letters, digits, spaces and . , : ; ( ) + - _ / ' & % = @ ! "
             "(it is pasted into C comments, Markdown and JSON)")


def identifier(text: str) -> str:
    """``text`` made a robot name: lower case, runs of other characters as one '_', a
    leading letter, never a reserved name."""
    out, gap = [], False
    for c in text.lower():
        if c.isascii() and c.isalnum():
            if gap and out:
                out.append("_")
            out.append(c)
            gap = False
        else:
            gap = True
    name = "".join(out) or "robot"
    if not name[0].isalpha():
        name = "robot_" + name
    name = name[:MAX_ROBOT_NAME].rstrip("_")
    return name + "_robot" if name in RESERVED_NAMES else name


def is_name(value: str) -> bool:
    """A lower-case ASCII identifier: the robot's name prefixes every emitted symbol."""
    return (value.isascii() and value[:1].isalpha() and value.replace("_", "").isalnum()
            and value == value.lower())


class FieldReader:
    """Reads typed fields out of parsed TOML, raising DescriptionError by field path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, rule: str) -> DescriptionError:
        return DescriptionError(self.source, field, rule)

    def keys(self, table: Any, spec: dict[str, str], where: str) -> None:
        if not isinstance(table, dict):
            raise self.fail(where, "must be a table")
        for key in sorted(table):
            if key not in spec:
                allowed = ", ".join(sorted(spec))
                raise self.fail(f"{where}.{key}", f"unknown key (allowed: {allowed})")
        for key, need in spec.items():
            if need == "required" and key not in table:
                raise self.fail(f"{where}.{key}", "missing required key")

    def number(self, value: Any, field: str, *, positive: bool = False,
               nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(field, f"must be a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(field, "must be finite (no nan or inf)")
        if positive and not value > 0.0:
            raise self.fail(field, f"must be > 0, got {value!r}")
        if nonnegative and value < 0.0:
            raise self.fail(field, f"must be >= 0, got {value!r}")
        return value

    def vector(self, value: Any, field: str, length: int) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(field, f"must be a list of {length} numbers")
        if len(value) != length:
            raise self.fail(field, f"must have {length} entries, got {len(value)}")
        return tuple(self.number(v, f"{field}[{i}]") for i, v in enumerate(value))

    def text(self, value: Any, field: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(field, "must be a non-empty string")
        return value

    def name(self, value: Any, field: str) -> str:
        value = self.text(value, field)
        if not is_name(value):
            raise self.fail(field, NAME_RULE + f", got {value!r}")
        return value

    def robot_name(self, value: Any, field: str) -> str:
        """A joint-free identifier that is no reserved name (:data:`RESERVED_NAMES`)."""
        value = self.name(value, field)
        if len(value) > MAX_ROBOT_NAME:
            raise self.fail(field, f"at most {MAX_ROBOT_NAME} characters (the name prefixes "
                            f"every generated file and C symbol), got {len(value)}")
        if value in RESERVED_NAMES:
            raise self.fail(field, f"{value!r} is reserved: CasADi's C helpers are named "
                            f"{value}_<name>, and the robot's symbols would clash with them")
        return value

    def safe_text(self, value: Any, field: str) -> str:
        """Text for generated files: :data:`TEXT_CHARACTERS` only, at most 200 of them."""
        value = self.text(value, field)
        bad = sorted({c for c in value if c not in TEXT_CHARACTERS})
        if bad or len(value) > 200:
            got = f"got {''.join(bad)!r}" if bad else f"got {len(value)} characters (max 200)"
            raise self.fail(field, f"{TEXT_RULE}; {got}")
        return value

    def choice(self, value: Any, field: str, options: tuple[str, ...]) -> str:
        if value not in options:
            raise self.fail(field, f"must be one of {', '.join(options)}; got {value!r}")
        return value

    def counts(self, value: Any, field: str, revolute: bool = True) -> int:
        """Encoder counts: per revolution (revolute joint) or per metre (prismatic)."""
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise self.fail(field, "must be a positive integer ("
                            + ("counts/rev)" if revolute else "counts/m for a prismatic joint)"))
        return value

    def sources(self, value: Any, field: str, allowed: dict[str, str]) -> tuple:
        if not isinstance(value, dict):
            raise self.fail(field, "must be a table of field = provenance text")
        out = []
        for key in sorted(value):
            if key not in allowed or key == "sources":
                raise self.fail(f"{field}.{key}", "names no field of this table")
            out.append((key, self.text(value[key], f"{field}.{key}")))
        return tuple(out)


def check_inertia(inertia: Matrix3, fail, field: str) -> None:
    """An inertia tensor about the COM: symmetric and positive definite."""
    for r in range(3):
        for k in range(3):
            if not math.isfinite(inertia[r][k]):
                raise fail(field, "must be finite (no nan or inf)")
            if abs(inertia[r][k] - inertia[k][r]) > 1e-12 * (1.0 + abs(inertia[r][k])):
                raise fail(field, "must be symmetric")
    # Sylvester's criterion: the leading principal minors are positive.
    a = inertia
    m1 = a[0][0]
    m2 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    m3 = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
          - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
          + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    if not (m1 > 0.0 and m2 > 0.0 and m3 > 0.0):
        raise fail(field, f"inertia tensor about the COM must be positive definite, got {a}")
