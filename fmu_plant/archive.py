"""Zip archives (FMUs, SSP archives) that are the same bytes for the same content: members in
name order, each with a fixed date and fixed permissions, deflated; written under a partial
name beside the target and renamed, so that a failure leaves no half archive at the target."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest date a zip entry can hold


def write_zip(target: Path, members: dict[str, bytes]) -> Path:
    """Write `members` (archive name -> content) as the zip archive `target`; its path."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.name}.{os.getpid()}.part")
    try:
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for name in sorted(members):
                info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                archive.writestr(info, members[name])
        partial.replace(target)
    finally:
        partial.unlink(missing_ok=True)
    return target


def folder_members(folder: Path) -> dict[str, bytes]:
    """Every file under `folder`, by its path relative to it (POSIX separators)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def zip_members(archive: Path) -> dict[str, bytes]:
    """Every member of a zip archive (directories left out), by name."""
    with zipfile.ZipFile(archive) as opened:
        return {info.filename: opened.read(info) for info in opened.infolist() if not info.is_dir()}
