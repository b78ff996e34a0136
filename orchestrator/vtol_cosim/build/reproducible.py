"""Reproducible build products: the same sources give the same bytes (issue 26).

- A **content key** is the SHA-256 of everything an FMU is made of (its wrapper, the bundled
  packages' files, the builder's own files, the options), each part named and length-prefixed.
- The FMU's GUID (FMI 3.0: instantiationToken) is a UUID derived from that key (uuid5), so an
  FMU's GUID says which sources it was built from: a build is stale when the GUID of the FMU on
  disk is not the one its current sources give, whatever the files' times (build/fmus.py).
- pythonfmu writes a random GUID (uuid1), the build time and its files' times and order into the
  FMU; `reproducible_fmu` rewrites the FMU from its entries with the GUID from the key, without
  the generation time, the entries sorted, every entry time 1980-01-01 and fixed permissions.
- `write_if_changed` leaves a file with the same bytes alone: `build` with nothing changed
  rewrites nothing (a checkpoint's or campaign's record of the files stays true).
"""

from __future__ import annotations

import hashlib
import io
import re
import uuid
import zipfile
from collections.abc import Iterable
from pathlib import Path

from vtol_cosim.outputs.files import atomic_file

ZIP_TIME = (1980, 1, 1, 0, 0, 0)
GUID_NAMESPACE = uuid.UUID("6f1d0a56-6c1e-5b5e-9d35-7674f6c0c051")  # vtol-cosim's, fixed once
_GUID = re.compile(r'(\s(?:guid|instantiationToken))="[^"]*"')
_GENERATION_TIME = re.compile(r'\sgenerationDateAndTime="[^"]*"')


def package_files(folder: Path) -> list[Path]:
    """Every file of a package folder that goes into an FMU (pythonfmu leaves `__pycache__` out), sorted."""
    return sorted(
        p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.relative_to(folder).parts
    )


def folder_parts(label: str, folder: Path) -> list[tuple[str, bytes]]:
    """The files of `folder` as named parts of a content key (`label/relative/path`)."""
    return [(f"{label}/{p.relative_to(folder).as_posix()}", p.read_bytes()) for p in package_files(folder)]


def content_key(parts: Iterable[tuple[str, bytes]]) -> str:
    """The SHA-256 (hex) of named parts, each name and value length-prefixed (no two part lists collide)."""
    digest = hashlib.sha256()
    for name, data in parts:
        encoded = name.encode("utf-8")
        for chunk in (encoded, data):
            digest.update(len(chunk).to_bytes(8, "little"))
            digest.update(chunk)
    return digest.hexdigest()


def guid_of_key(key: str) -> str:
    """The FMU GUID a content key gives."""
    return str(uuid.uuid5(GUID_NAMESPACE, key))


def fmu_guid(fmu: Path) -> str | None:
    """The GUID (instantiationToken) an FMU's modelDescription.xml states; None if it cannot be read."""
    try:
        with zipfile.ZipFile(fmu) as zf:
            head = zf.read("modelDescription.xml")[:8192].decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile, ValueError):
        return None
    found = _GUID.search(head)
    return None if found is None else found.group(0).split('"')[1]


def zip_bytes(entries: Iterable[tuple[str, bytes]]) -> bytes:
    """A zip of the entries in the order given, each deflated, dated ZIP_TIME, with fixed permissions
    (0755 for binaries/, 0644 else): its bytes depend only on the entries."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        for name, data in entries:
            info = zipfile.ZipInfo(name, ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # Unix, wherever it is built: the permissions below are Unix modes
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, data)
    return buffer.getvalue()


def reproducible_fmu(built: Path, guid: str) -> bytes:
    """The bytes of the FMU pythonfmu(3) wrote at `built`, made reproducible (module docstring)."""
    with zipfile.ZipFile(built) as zf:
        entries = {i.filename: zf.read(i) for i in zf.infolist() if not i.is_dir()}
    text = entries["modelDescription.xml"].decode("utf-8")
    text, found = _GUID.subn(lambda m: f'{m.group(1)}="{guid}"', text, count=1)
    if not found:
        raise RuntimeError(f"{built}: modelDescription.xml states no guid or instantiationToken")
    entries["modelDescription.xml"] = _GENERATION_TIME.sub("", text, count=1).encode("utf-8")
    return zip_bytes(sorted(entries.items()))


def write_if_changed(target: Path, data: bytes) -> bool:
    """Write `data` to `target` whole (outputs/files.atomic_file) unless it holds these bytes already;
    True if it wrote."""
    try:
        if target.stat().st_size == len(data) and target.read_bytes() == data:
            return False
    except OSError:
        pass
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(target) as stream:
        stream.write(data)
    return True
