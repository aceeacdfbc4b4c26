"""The DubinsPlant FMU: C sources, model descriptions and the build step.

__version__ is the version of the whole distribution (dubins-cosim): pyproject.toml reads it
from here, the FMUs' model descriptions and every log's `versions` record carry it.
"""

__version__ = "0.1.0"
