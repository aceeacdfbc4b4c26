"""Out of Python: the controllers as FMUs and the closed loop as an SSP archive."""
