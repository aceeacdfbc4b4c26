"""Foxglove's published JSON Schemas of the well-known message types the scene topics use,
as the npm package @foxglove/schemas 2.1.0 exports them (`jsonschema.js`, each written as
compact JSON): the schema records of those topics are these texts, never stubs, so that every
Foxglove-family viewer reads them as it reads Foxglove's own logs. NOTICE says where they come
from and under which licence."""

from __future__ import annotations

from functools import cache
from pathlib import Path

FOLDER = Path(__file__).parent


@cache
def foxglove_schema(name: str) -> bytes:
    """The published JSON Schema of a Foxglove type (`foxglove.SceneUpdate`), as bytes."""
    prefix, _, kind = name.partition(".")
    if prefix != "foxglove" or not (FOLDER / f"{kind}.json").is_file():
        raise KeyError(f"no published Foxglove schema {name!r} is carried (cosim/log/foxglove_schemas/)")
    return (FOLDER / f"{kind}.json").read_bytes()
