"""The JSON-schema parser of a Foxglove-family viewer, run on schema records: the function
`parseJsonSchema` that Foxglove Studio 1.48's open-source bundle (npm @foxglove/studio-base
1.48.0, installed in tests/viewer/node_modules on first use) uses to turn a channel's JSON Schema
into the message definitions its panels read. Lichtblick's parser is the same function.

The bundle inlines it into a webpack chunk, so it is cut out of the chunk's text (from
`function parseJsonSchema(` to its matching brace) and run with Node.js, with a stand-in for the
base64 helper it imports (used only for `contentEncoding: base64` strings, which our schemas do
not have). What it throws is the error text that the app shows in its Problems list.
"""

from __future__ import annotations

import json
import shutil
import subprocess

from conftest import ROOT
from viewer.packages import install

STUDIO = ROOT / "tests" / "viewer" / "node_modules" / "@foxglove" / "studio-base"
START = "function parseJsonSchema("

RUNNER = r"""
const fs = require("fs");
const [chunk, start] = [process.argv[1], process.argv[2]];
const text = fs.readFileSync(chunk, "utf8");
const at = text.indexOf(start);
let depth = 0, end = -1;
for (let i = text.indexOf("{", at); i < text.length; i++) {
  if (text[i] === "{") depth++;
  else if (text[i] === "}" && --depth === 0) { end = i + 1; break; }
}
const parseJsonSchema = new Function("base64", text.slice(at, end) + "\nreturn parseJsonSchema;")(
  { length: () => { throw new Error("base64 is not expected"); } });
const records = JSON.parse(fs.readFileSync(0, "utf8"));
const results = records.map(([name, schema]) => {
  try {
    const { datatypes } = parseJsonSchema(JSON.parse(schema), name);
    return { datatypes: Object.fromEntries([...datatypes].map(([type, d]) => [type, d.definitions])) };
  } catch (error) {
    return { error: String(error.message) };
  }
});
process.stdout.write(JSON.stringify(results));
"""


def parser_chunk():
    """The bundle's file that holds parseJsonSchema (its smallest one that does)."""
    problem = install()  # (the viewer's npm packages, installed on first use)
    assert problem is None, problem
    chunks = sorted((STUDIO / "assets").glob("*.js"), key=lambda p: p.stat().st_size)
    for chunk in chunks:
        if START in chunk.read_text(errors="replace"):
            return chunk
    raise AssertionError(f"no chunk of {STUDIO} defines parseJsonSchema")


def parse_schemas(records: list[tuple[str, str]]) -> list[dict]:
    """For each (schema name, JSON Schema text): {"datatypes": {type: [field definitions]}} as
    the viewer's parser returns them, or {"error": message} where it throws."""
    node = shutil.which("node")
    assert node, "this test needs Node.js (apt-get install nodejs npm)"
    done = subprocess.run([node, "-e", RUNNER, str(parser_chunk()), START], input=json.dumps(records),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)
