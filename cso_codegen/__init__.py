"""CasADi side of the toolkit.

- ``cso_codegen.codegen``: SymPy → CasADi bridge, the function set, emission (build time);
- ``cso_codegen.runtime``: loads ``generated/`` and runs it (run time; never imports
  SymPy or the build side).
"""

from .runtime.loader import Robot, load_robot

__all__ = ["Robot", "load_robot"]
