"""The C controllers from Python: the builder of their shared library (build.py), the table
that maps a scenario onto their configuration and is the native controller FMU's table of
variables (settings.py), a ctypes binding whose steps give records shaped like
cosim.loop.blocks.ControllerChain's (binding.py), and the native controller FMU: its
descriptions (model_description.py) and its build (fmu.py)."""
