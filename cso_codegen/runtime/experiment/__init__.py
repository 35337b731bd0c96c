"""What a run is: the experiment file, gains, the desired trajectory, the task
coordinates, scenarios, the singularity pre-flight, the default experiment of a robot and
its first-guess gains.

Imports only ``runtime.load`` (for `load_robot` and the manifest).
"""
