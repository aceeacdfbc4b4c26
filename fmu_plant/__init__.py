"""The DubinsPlant FMU: C sources, model descriptions and the build step."""
