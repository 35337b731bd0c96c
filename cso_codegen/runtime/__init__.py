"""Run time: loads ``generated/`` and closes the loop (never imports SymPy or the build side).

Four sub-packages, one idea each; imports go one way only, down this list::

    show        the commands and what they show: simulate, plots, animate
      ↓
    loop        what runs: the controller (eqs. (5)–(18)), the plant, the Python, compiled
      ↓         and batch loops, the MuJoCo plant, divergence diagnosis
    experiment  what a run is: experiment files, gains, trajectories, task coordinates,
      ↓         scenarios, the singularity pre-flight, the default experiment and
      ↓         first-guess gains
    load        the generated artifacts: manifest and files (artifacts), the C compiler
                and its cache (compiled), `load_robot` (loader), the ctypes calls
                (fastcall) and the SIMD lanes of the batch (lanes)

``tests/test_project.py`` checks the direction on every import of the package.
"""
