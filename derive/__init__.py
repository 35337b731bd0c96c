"""Symbolic derivation (SymPy only): robot descriptions in, a verified model out.

`python -m derive` is the orchestrator on top of this package; the modules here never
import `cso_codegen` and write no files.
"""

from .description import DescriptionError, RobotDescription, load_description, shipped_descriptions
from .model import RobotModel, derive_model

__all__ = [
    "DescriptionError",
    "RobotDescription",
    "RobotModel",
    "derive_model",
    "load_description",
    "shipped_descriptions",
]
