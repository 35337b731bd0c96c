"""The run-side commands and what they show: ``simulate``, the paper's figures (plots) and
the animations (animate). The top of the runtime: imports the other three.
"""
