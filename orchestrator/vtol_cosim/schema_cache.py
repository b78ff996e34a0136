"""Compiled XSD schemas kept once per installation: building the SSP XSD 1.1 schema with xmlschema
takes 0.4-1.4 s, unpickling the built one 0.05 s.

A built schema is pickled into the user's cache folder (platformdirs, never the package folder,
which may be read-only), named by a hash of every schema file of its folder (imports and includes
live beside it), the xmlschema version and the Python version: any change to one of them is a new
name, so a stale schema is never used. A cache that cannot be read or written only costs the
build. A pickle can run code when loaded, so only our own files are loaded: a regular file owned by
this user and writable by no one else, in a folder made private to this user.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import stat
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import xmlschema


def cache_dir() -> Path:
    """Where the compiled schemas live: the user's cache folder for vtol-cosim."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("vtol-cosim", appauthor=False)) / "schemas"


def schema_key(xsd: Path, kind: str, library_version: str) -> str:
    """A hash of every file of the schema's folder, the schema's entry file and the library versions."""
    digest = hashlib.sha256(f"{kind}\0{library_version}\0{sys.version}\0{xsd.name}\0".encode())
    for path in sorted(p for p in xsd.parent.rglob("*") if p.is_file()):
        digest.update(f"{path.relative_to(xsd.parent).as_posix()}\0".encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()[:32]


def _is_ours(path: Path) -> bool:
    """A regular file of this user that no one else can write (POSIX; elsewhere a regular file)."""
    try:
        status = path.lstat()
    except OSError:
        return False
    if not stat.S_ISREG(status.st_mode):
        return False
    if hasattr(os, "getuid"):
        return status.st_uid == os.getuid() and not status.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    return True


def _load(path: Path, kind: type) -> object | None:
    if not _is_ours(path):
        return None
    try:
        with path.open("rb") as file:
            schema = pickle.load(file)
    except Exception:  # noqa: BLE001 - a damaged or foreign cache file is rebuilt, never trusted
        return None
    return schema if type(schema) is kind else None


def _store(path: Path, schema: object) -> None:
    """Write the pickle beside its final name and rename it into place (readers see it whole or not at all)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        file = tempfile.NamedTemporaryFile(dir=path.parent, prefix=".tmp-", delete=False)
    except OSError:
        return
    try:
        with file:
            pickle.dump(schema, file, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(file.name, path)
    except (OSError, pickle.PicklingError, RecursionError):
        Path(file.name).unlink(missing_ok=True)


def compiled_schema(xsd: Path, xsd_version: str = "1.1") -> xmlschema.XMLSchemaBase:
    """xmlschema's schema of `xsd` (XSD 1.0 or 1.1 rules), from the cache if it holds this very build."""
    import xmlschema

    kind = {"1.0": xmlschema.XMLSchema10, "1.1": xmlschema.XMLSchema11}[xsd_version]
    path = cache_dir() / f"{xsd.stem}-{schema_key(xsd, kind.__name__, xmlschema.__version__)}.pickle"
    schema = _load(path, kind)
    if schema is None:
        schema = kind(str(xsd))
        _store(path, schema)
    return schema
