"""The C controllers from Python: the builder of their shared library (build.py), the table
that maps a scenario onto their configuration (settings.py), and a ctypes binding whose steps
give records shaped like cosim.loop.blocks.ControllerChain's (binding.py)."""
