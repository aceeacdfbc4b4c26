"""One run of an SSP system, every input and output (and, if asked, every local) of every
component logged to MCAP: one JSON channel per component, `/<component>`, with the log
contract of scenario runs (`t` first, log times k * step in ns, a JSON Schema per channel
giving units, metadata and attachments first, an `error` record if the run fails).

Metadata: `ssp` (the archive's file name and sha256, the system's name, the step, the stop
time, the schedule), `fmu.<component>` (the FMU's file in the archive, its sha256, its
instantiation token and FMI version) and `versions`; the archive's SystemStructure.ssd is
attached.
"""

from __future__ import annotations

import hashlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import fmpy

from cosim.log.mcap_log import McapLogger
from cosim.ssp.system import LoadedSystem, load
from fmu_plant.build import project_version


@dataclass
class SspRunResult:
    log_path: Path
    n_steps: int
    loop_s: float  # the stepping loop alone (Execution.run)


def log_metadata(system: LoadedSystem, schedule: str) -> dict[str, dict[str, str]]:
    s = system.structure
    records = {"ssp": {"file": system.path.name, "sha256": hashlib.sha256(system.path.read_bytes()).hexdigest(),
                       "name": s.name, "step_s": repr(s.step_s), "stop_time_s": repr(s.stop_time_s),
                       "schedule": schedule}}
    for component, (source, digest) in system.sources.items():
        md = system.fmus[component].model_description
        records[f"fmu.{component}"] = {"file": source, "sha256": digest, "instantiation_token": md.guid,
                                       "fmi_version": md.fmiVersion, "model_name": md.modelName}
    records["versions"] = {"dubins-cosim": project_version(), "fmpy": fmpy.__version__,
                           "python": sys.version.split()[0]}
    return records


def run_ssp(path: str | Path, log_path: str | Path, schedule: str = "gauss-seidel", locals: bool = False,
            observers=()) -> SspRunResult:
    """Run the system at its default experiment and write its log; a failed run still leaves a
    finished log with the error. observers: more observers of the execution (after the log)."""
    with load(path, locals=locals) as system:
        logger = McapLogger(log_path, log_metadata(system, schedule),
                            attachments=[("SystemStructure.ssd", "application/xml", system.ssd)], schema_prefix="ssp")
        execution = system.execution(schedule, [logger, *observers])
        started = time.perf_counter()
        execution.run()
        return SspRunResult(Path(log_path), execution.n_steps, time.perf_counter() - started)
