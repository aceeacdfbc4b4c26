"""Fixed-step co-simulation master, plant adapter over fmpy, and the `cosim` command."""
