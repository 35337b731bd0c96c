"""What runs: the control-observer (eqs. (5)–(18)) and its baseline, the plant simulator, the
reference loop in Python (run), the compiled and batch loops, the MuJoCo plant and the
diagnosis of a diverged run.

Imports ``runtime.experiment`` and ``runtime.load``, never ``runtime.show``.
"""
