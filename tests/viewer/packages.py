"""The viewer's npm packages (package.json, pinned by package-lock.json): installed into
tests/viewer/node_modules by the first test that needs them, as pip installs the Python ones,
so that the README's test command works on a fresh clone (.ci/run installs them beforehand)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).parent
NODE_MODULES = HERE / "node_modules"
NEEDED_FILES = [NODE_MODULES / "@foxglove" / "studio-base" / "assets" / "index.js",
                NODE_MODULES / "react" / "umd" / "react.production.min.js",
                NODE_MODULES / "react-dom" / "umd" / "react-dom.production.min.js",
                NODE_MODULES / "@foxglove" / "schemas" / "jsonschema.js"]
COMMAND = ["npm", "ci", "--no-audit", "--no-fund"]


def install() -> str | None:
    """`npm ci` in tests/viewer when one of NEEDED_FILES is missing. None when they are all
    there, else one line saying what is missing and how to install it by hand."""
    absent = [str(path.relative_to(HERE)) for path in NEEDED_FILES if not path.is_file()]
    if not absent:
        return None
    npm = shutil.which("npm")
    if npm is not None:
        done = subprocess.run([npm, *COMMAND[1:]], cwd=HERE, capture_output=True, text=True, timeout=900)
        if done.returncode == 0 and all(path.is_file() for path in NEEDED_FILES):
            return None
        reason = (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1]
    else:
        reason = "no npm (apt-get install -y nodejs npm)"
    return (f"the viewer's npm packages ({', '.join(absent)} missing; {reason}): "
            f"cd {HERE} && {' '.join(COMMAND)}")
