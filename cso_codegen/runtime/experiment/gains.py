"""Gains of the control-observer (5)–(18), read from TOML and validated.

A gain file has one ``[gains]`` table::

    [gains]
    Kp = 8.0                       # K_p = 8 I              (a scalar s means s I)
    Lambda_x = [19.0, 30.0, 24.0]  # diag{19, 30, 24}       (a list is the diagonal)
    Lambda_z = [19.0, 30.0, 24.0]
    K_beta = [8.0, 14.0, 10.0]
    K_gamma = 0.08
    k_d = 30.0
    k = 0.01
    sign_eps = 0.0                 # optional, default 0: exact sign() with sign(0) = 0

The theorem asks for diagonal positive definite Λ_x, Λ_z, K_β, K_γ, positive definite K_p
and positive k, k_d: every entry must be a finite number > 0 (``sign_eps`` ≥ 0). A bad
file raises `GainsError` naming the file, the field and the rule broken.

`Gains.vector` lays the gains out as the generated ``cso_law_step`` takes them, by the
layout the manifest records (``manifest["controller"]["gain_layout"]``, written by
cso_codegen/codegen/law.py: the one definition of the layout). The names below are the
same blocks (tests/test_project.py checks that they match the manifests).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent / "data"
PAPER_GAINS = DATA / "paper_gains.toml"

MATRIX_GAINS = ("Kp", "Lambda_x", "Lambda_z", "K_beta", "K_gamma")
SCALAR_GAINS = ("k_d", "k", "sign_eps")
OPTIONAL = {"sign_eps": 0.0}


class GainsError(ValueError):
    """A gain set breaks a rule; the message names the file, the field and the rule."""


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GainsError(f"{where}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise GainsError(f"{where}: must be finite, got {value!r}")
    return value


@dataclass(frozen=True)
class Gains:
    """One gain set; matrix gains are a scalar (times I) or a tuple (the diagonal)."""

    Kp: float | tuple[float, ...]
    Lambda_x: float | tuple[float, ...]
    Lambda_z: float | tuple[float, ...]
    K_beta: float | tuple[float, ...]
    K_gamma: float | tuple[float, ...]
    k_d: float
    k: float
    sign_eps: float = 0.0
    source: str = field(default="<gains>", compare=False)

    def __post_init__(self) -> None:
        lengths = {}
        for name in MATRIX_GAINS:
            raw = getattr(self, name)
            where = f"{self.source}: gains.{name}"
            if isinstance(raw, (list, tuple, np.ndarray)):
                if len(raw) == 0:
                    raise GainsError(f"{where}: a diagonal must have at least one entry")
                value = tuple(_number(v, f"{where}[{i}]") for i, v in enumerate(raw))
                for i, v in enumerate(value):
                    if v <= 0:
                        raise GainsError(f"{where}[{i}]: must be > 0 (diagonal positive "
                                         f"definite gain), got {v!r}")
                lengths[name] = len(value)
            else:
                value = _number(raw, where)
                if value <= 0:
                    raise GainsError(f"{where}: must be > 0 (positive definite gain), "
                                     f"got {value!r}")
            object.__setattr__(self, name, value)
        if len(set(lengths.values())) > 1:
            listed = ", ".join(f"{k} has {v}" for k, v in lengths.items())
            raise GainsError(f"{self.source}: gains: diagonal gains must all have the same "
                             f"length ({listed})")
        for name in SCALAR_GAINS:
            where = f"{self.source}: gains.{name}"
            value = _number(getattr(self, name), where)
            if name == "sign_eps":
                if value < 0:
                    raise GainsError(f"{where}: must be >= 0 (0 = exact sign), got {value!r}")
            elif value <= 0:
                raise GainsError(f"{where}: must be > 0, got {value!r}")
            object.__setattr__(self, name, value)

    @classmethod
    def from_mapping(cls, data: dict, source: str = "<gains>") -> Gains:
        """Gains from the contents of a ``[gains]`` table (unknown or missing keys fail)."""
        if not isinstance(data, dict):
            raise GainsError(f"{source}: gains: must be a table, got {type(data).__name__}")
        known = MATRIX_GAINS + SCALAR_GAINS
        for key in data:
            if key not in known:
                raise GainsError(f"{source}: gains.{key}: unknown gain (known: "
                                 f"{', '.join(known)})")
        for key in known:
            if key not in data and key not in OPTIONAL:
                raise GainsError(f"{source}: gains.{key}: missing (required)")
        values = {**OPTIONAL, **data}
        return cls(**{k: values[k] for k in known}, source=source)

    def diagonal(self, name: str, n: int) -> np.ndarray:
        """The diagonal of matrix gain ``name`` for n task coordinates."""
        value = getattr(self, name)
        if isinstance(value, tuple):
            if len(value) != n:
                raise GainsError(f"{self.source}: gains.{name}: has {len(value)} entries, the "
                                 f"robot has {n} task coordinates (give {n} or a scalar)")
            return np.array(value)
        return np.full(n, value)

    def vector(self, n: int, layout: list[dict]) -> np.ndarray:
        """The flat gain vector for ``cso_law_step`` (n task coordinates) by the manifest's
        ``layout``."""
        size = max(e["offset"] + e["size"] for e in layout)
        out = np.full(size, np.nan)
        names = {f.name for f in fields(self)} - {"source"}
        for entry in layout:
            name, lo, size_e = entry["name"], entry["offset"], entry["size"]
            if name not in names:
                raise GainsError(f"{self.source}: the gain layout asks for {name!r}, which "
                                 f"this gain set does not have")
            if name in MATRIX_GAINS:
                if size_e != n:
                    raise GainsError(f"the gain layout gives {name} {size_e} entries, the "
                                     f"robot has {n} task coordinates")
                out[lo:lo + size_e] = self.diagonal(name, n)
            else:
                out[lo] = getattr(self, name)
        if np.isnan(out).any():
            raise GainsError(f"{self.source}: the gain layout leaves entries unset")
        return out


MAX_TOML_BYTES = 1 << 20


def read_toml_text(path: Path, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of a TOML input file of at most MAX_TOML_BYTES (so that /dev/zero
    or a FIFO cannot make a read endless); ``error`` names the file and the rule."""
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror})") from None
    if len(data) > MAX_TOML_BYTES:
        raise error(f"{path}: larger than {MAX_TOML_BYTES >> 20} MiB; not a {what}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {data[exc.start]:#04x} at offset "
                    f"{exc.start}; TOML files are UTF-8)") from None


def load_gains(path: str | Path) -> Gains:
    """Read and validate a gain file (see the module docstring for the format)."""
    path = Path(path)
    text = read_toml_text(path, "gain file", GainsError)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise GainsError(f"{path}: not valid TOML ({exc})") from None
    for key in doc:
        if key != "gains":
            raise GainsError(f"{path}: {key}: unknown table or key (a gain file has one "
                             f"[gains] table)")
    if "gains" not in doc:
        raise GainsError(f"{path}: gains: missing (a gain file has one [gains] table)")
    return Gains.from_mapping(doc["gains"], source=str(path))


def paper_gains() -> Gains:
    """The gains of the paper's Section 4 (shipped ``data/paper_gains.toml``)."""
    return load_gains(PAPER_GAINS)
