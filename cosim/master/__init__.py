"""The co-simulation master: blocks, connections, observers and the fixed-step algorithm. It
knows nothing of FMI, logs or controllers."""
