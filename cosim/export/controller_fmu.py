"""Controller FMUs: a scenario's sensor, planner and tracker as one co-simulation FMU, FMI 2.0
built with pythonfmu or FMI 3.0 built with pythonfmu3 (the `export` extra).

The FMU carries the scenario file and the Python sources of the blocks the master runs
(`controllers/`, and of cosim only the closed loop's blocks, the scenario reader and the
exported interface), so that it runs the same classes in any host with Python and numpy.
"""

from __future__ import annotations

import hashlib
import shutil
import sys
import tempfile
import uuid
from pathlib import Path

from cosim.errors import UsageError, require
from cosim.loop.scenario import Nmpc, Scenario
from fmu_plant.archive import write_zip, zip_members

ROOT = Path(__file__).resolve().parent.parent.parent
BUNDLE = ("cosim/__init__.py", "cosim/errors.py", "cosim/master/__init__.py", "cosim/master/execution.py",
          "cosim/loop/__init__.py", "cosim/loop/blocks.py", "cosim/loop/scenario.py",
          "cosim/export/__init__.py", "cosim/export/interface.py", "cosim/export/model_description.py",
          "cosim/export/slave.py")
SLAVES = {2: ("pythonfmu", "slave_fmi2.py"), 3: ("pythonfmu3", "slave_fmi3.py")}
# the slave's module name inside the FMU: one per FMI version, since a host process that loads
# both keeps one module of each name (FMUs of the same version share theirs, which reads the
# scenario from each FMU's own resources)
MODULE = "dubins_controller_fmi{}"
TOKEN_NAMESPACE = uuid.UUID("6f1c2f8e-2b0a-5d35-9a51-0c7f4f0b6a12")


def bundle_files() -> list[str]:
    """The project's files the FMU carries, relative to the project's root."""
    controllers = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "controllers").glob("*.py"))
    return controllers + list(BUNDLE)


def instantiation_token(scenario_text: str, fmi_version: int) -> str:
    """A UUID5 of the FMI version, the scenario file and the sources carried: the same inputs
    give the same token, and any change to them gives another."""
    digest = hashlib.sha256(f"fmi{fmi_version}\n{scenario_text}".encode())
    for name in bundle_files() + [f"cosim/export/{SLAVES[fmi_version][1]}"]:
        digest.update(name.encode() + b"\0" + (ROOT / name).read_bytes())
    return str(uuid.uuid5(TOKEN_NAMESPACE, digest.hexdigest()))


def file_name(scenario: Scenario, fmi_version: int) -> str:
    return f"{scenario.name}_controller_fmi{fmi_version}.fmu"


def build(scenario: Scenario, scenario_text: str, out_dir: Path, fmi_version: int) -> Path:
    """Write DIR/<scenario>_controller_fmi<version>.fmu and return its path."""
    package, slave = SLAVES[fmi_version]
    builder = require(f"{package}.builder", "export", f"an FMI {fmi_version}.0 controller FMU")
    if isinstance(scenario.controller, Nmpc):
        raise UsageError(f"{scenario.name}: the NMPC baseline is not exported: its solver (casadi, a compiled "
                         "library of about 100 MB) would have to be installed in every host")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / file_name(scenario, fmi_version)
    with tempfile.TemporaryDirectory(prefix="dubins-controller-") as stage:
        stage = Path(stage)
        for name in bundle_files():
            (stage / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(ROOT / name, stage / name)
        (stage / "scenario.toml").write_text(scenario_text, encoding="utf-8")
        (stage / "instantiation_token.txt").write_text(instantiation_token(scenario_text, fmi_version) + "\n")
        module = MODULE.format(fmi_version)
        script = stage / f"{module}.py"
        shutil.copyfile(Path(__file__).parent / slave, script)
        try:
            built = builder.FmuBuilder.build_FMU(script, dest=stage / "fmu", project_files=[
                stage / "controllers", stage / "cosim", stage / "scenario.toml", stage / "instantiation_token.txt"])
        finally:  # the builder imports the script and leaves its folder on sys.path
            sys.modules.pop(module, None)
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
        write_zip(target, zip_members(built))  # the builder's zip has the build's dates: rewritten, reproducible
    return target
