"""Shared fixtures: the FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

import pytest

from fmu_plant.build import build_fmus


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """{2: path of the FMI 2.0 FMU, 3: path of the FMI 3.0 FMU}, freshly built."""
    return build_fmus(tmp_path_factory.mktemp("fmu"))


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_path(request, fmus):
    """Each FMU in turn."""
    return fmus[request.param]
