"""FMI in: an FMU instance through fmpy, and any co-simulation FMU as a block of the master."""
