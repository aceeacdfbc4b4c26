"""SSP in and out: SSP 1.0 archives read (fmpy) and written, a system of FMUs made an execution of the master, and its run logged to MCAP."""
