"""Studies over many closed-loop runs: the gain tuner, sweeps, and the engines that run them."""
