"""Shared fixtures. The FMUs are built once per test session, into a temporary cache that
every test and every `cosim` subprocess of the session uses (DUBINS_COSIM_CACHE)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from fmu_plant.build import cached_fmu

ROOT = Path(__file__).parent.parent
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory):
    os.environ["DUBINS_COSIM_CACHE"] = str(tmp_path_factory.mktemp("fmu-cache"))
    return Path(os.environ["DUBINS_COSIM_CACHE"])


@pytest.fixture(scope="session")
def fmus(fmu_cache):
    """{2: path of the FMI 2.0 FMU, 3: path of the FMI 3.0 FMU}, freshly built."""
    return {version: cached_fmu(version) for version in (2, 3)}


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_path(request, fmus):
    """Each FMU in turn."""
    return fmus[request.param]


GOLDEN = ROOT / "logs" / "golden"


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true",
                     help="rewrite logs/golden/ from the current code instead of comparing with it")


@pytest.fixture(scope="session")
def update_golden(request):
    return request.config.getoption("--update-golden")
