"""Numbers that both sides of the data flow use, in a module that imports nothing.

``SINGULARITY_THRESHOLD``: the smallest conditioning n/(|J|_F |J⁻¹|_F) of the task
Jacobian a run may come to (the paper's Remark 1: the scheme needs J(q) invertible along
the trajectory). It is the default of the pre-flight of x_d(t) (runtime/experiment/preflight.py,
``check-trajectory --threshold`` and ``simulate --preflight-threshold``) and the
``min_conditioning`` the generated C demo and bare-metal example set (codegen/firmware.py),
so the C step refuses exactly where the pre-flight would have refused the trajectory.

It lives here, not in runtime/ or codegen/, so that neither side imports the other.
"""

SINGULARITY_THRESHOLD = 0.02
