"""Loading the generated artifacts: `load_robot` and everything beneath it.

Imports nothing else of the runtime.
"""
