"""Compiled XSD schemas and validation verdicts kept once per installation: building the SSP XSD 1.1
schema with xmlschema takes 0.4-1.4 s, unpickling the built one 0.05 s; importing xmlschema at all
0.15-0.3 s, reading a verdict 1 ms.

A built schema is pickled into the user's cache folder (platformdirs, never the package folder,
which may be read-only), named by a hash of every schema file of its folder (imports and includes
live beside it), the xmlschema version and the Python version: any change to one of them is a new
name, so a stale schema is never used. A verdict (the violations xmlschema found in a document,
none for a valid one) is named by the document's bytes, its schema's name and the source of
xmlschema and elementpath themselves, so it is what validating again would give; the newest
MAX_VERDICTS are kept. A cache that cannot be read or written only costs the validation.
A pickle can run code when loaded, so only our own files are loaded: a regular file owned by
this user and writable by no one else, in a folder made private to this user; a loaded schema
that is not of its name's kind and file (another schema's pickle copied there) is built again.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import pickle
import stat
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import xmlschema

MAX_VERDICTS = 256
VALIDATOR_PACKAGES = ("xmlschema", "elementpath")

Schema = TypeVar("Schema")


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


def _load(path: Path, kind: type[Schema]) -> Schema | None:
    """The pickled schema at `path` if it is ours and of exactly the class `kind`, else None."""
    if not _is_ours(path):
        return None
    try:
        with path.open("rb") as file:
            schema = pickle.load(file)
    except Exception:  # noqa: BLE001 - a damaged or foreign cache file is rebuilt, never trusted
        return None
    return schema if type(schema) is kind else None


def _store(path: Path, schema: object) -> None:
    """Write the pickle beside its final name, then rename it into place (readers see it whole or not)."""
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


def validator_identity() -> str:
    """A hash of the validator's own source (each package's `__init__`, which holds its version) and
    Python's version, found without importing the validator."""
    digest = hashlib.sha256(sys.version.encode())
    for name in VALIDATOR_PACKAGES:
        spec = importlib.util.find_spec(name)
        origin = None if spec is None else spec.origin
        digest.update(Path(origin).read_bytes() if origin else name.encode())
    return digest.hexdigest()


def verdict_key(xsd: Path, document: bytes) -> str:
    """The name of the verdict on `document` under the schema `xsd` by this validator."""
    schema = schema_key(xsd, "verdict", validator_identity())
    return hashlib.sha256(schema.encode() + hashlib.sha256(document).digest()).hexdigest()[:40]


def cached_verdict(key: str) -> tuple[tuple[int | None, str], ...] | None:
    """The violations stored under `key`, or None if there is no verdict of ours for it."""
    path = cache_dir() / "verdicts" / f"{key}.json"
    if not _is_ours(path):
        return None
    try:
        found = json.loads(path.read_text(encoding="utf-8"))
        return tuple((line, str(reason)) for line, reason in found)
    except (OSError, ValueError, TypeError):
        return None


def store_verdict(key: str, violations: tuple[tuple[int | None, str], ...]) -> None:
    """Keep a verdict (written whole, then renamed into place); the oldest beyond MAX_VERDICTS go."""
    folder = cache_dir() / "verdicts"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        temporary = tempfile.NamedTemporaryFile(
            "w", dir=folder, prefix=".tmp-", delete=False, encoding="utf-8"
        )
        with temporary as file:
            json.dump([list(v) for v in violations], file)
        os.replace(file.name, folder / f"{key}.json")
        kept = sorted(folder.glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True)
        for old in kept[MAX_VERDICTS:]:
            old.unlink(missing_ok=True)
    except OSError:
        pass


def compiled_schema(xsd: Path, xsd_version: str = "1.1") -> xmlschema.XMLSchemaBase:
    """xmlschema's schema of `xsd` (XSD 1.0 or 1.1 rules), from the cache if it holds this very build."""
    import xmlschema

    kind = {"1.0": xmlschema.XMLSchema10, "1.1": xmlschema.XMLSchema11}[xsd_version]
    path = cache_dir() / f"{xsd.stem}-{schema_key(xsd, kind.__name__, xmlschema.__version__)}.pickle"
    schema = _load(path, kind)
    if schema is None or schema.name != xsd.name:  # none, damaged, foreign, or another schema's build
        schema = kind(str(xsd))
        _store(path, schema)
    return schema
