"""Safe reading of zip archives (.ssp and .fmu) and the lifetime of private temporary folders.

Every entry name is checked before anything is written: no absolute paths, drive letters,
backslashes, `..` parts or NUL characters, no symbolic links, no duplicates (a folder entry
listed twice, as the Modelica Reference FMUs' CMake build zips them, is one folder), no encrypted
entries, and a bound on the number of entries and on their declared total size (zipfile stops
reading an entry at its declared size, so the bound holds for the bytes written: no zip bombs).
Corrupt or truncated archives, whichever of zipfile's many exceptions they raise, become one
`ConfigurationError` naming the archive (and the entry).

Private folders are removed when their context ends, on errors and Ctrl-C too, and, should a
context never end, when the interpreter exits. Their names are made here (a fixed prefix and
mkdtemp's random part), never from names found in the input.

A session unpacks each distinct FMU file once (`UnpackedFmus`: components sharing an FMU share
its folder, as in libcosim), and `unpack_budget` bounds what one run may unpack in all (the .ssp
and every FMU), on top of the bound per archive.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import struct
import tempfile
import threading
import zipfile
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from vtol_cosim.errors import ConfigurationError

MAX_ENTRIES = 10_000
MAX_TOTAL_BYTES = 4 * 2**30
MAX_RUN_BYTES = 4 * 2**30  # unpacked by one run in all: the .ssp and each distinct FMU once
ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    OverflowError,
    struct.error,
)

# every private folder not removed yet, whoever made it: what the process removes as it exits
# (normally or at once, `remove_live_folders`), a fact of the process and nothing a run reads
_live_folders: set[Path] = set()


@dataclass
class UnpackBudget:
    """What one run may still unpack [bytes], charged by every `extract_archive` while it is active."""

    limit: int
    used: int = 0

    def charge(self, total: int, archive: str | Path) -> None:
        if self.used + total > self.limit:
            raise ConfigurationError(
                f"unpacking it would bring this run to {(self.used + total) / 2**20:.0f} MiB unpacked, "
                f"more than {self.limit / 2**20:.0f} MiB",
                file=archive,
            )
        self.used += total


_budget: ContextVar[UnpackBudget | None] = ContextVar("vtol_unpack_budget", default=None)


@contextmanager
def unpack_budget(limit: int | None = None) -> Iterator[UnpackBudget]:
    """While it lasts, every archive unpacked in this context counts against one budget of `limit`
    bytes (MAX_RUN_BYTES by default); an enclosing budget, if any, stays the one charged."""
    outer = _budget.get()
    if outer is not None:
        yield outer
        return
    budget = UnpackBudget(MAX_RUN_BYTES if limit is None else limit)
    token = _budget.set(budget)
    try:
        yield budget
    finally:
        _budget.reset(token)


def _entry_problem(info: zipfile.ZipInfo) -> str | None:
    """Why an entry may not be extracted, or None."""
    name = info.filename
    if "\x00" in name:
        return "has a NUL character in its name"
    if name.startswith("/") or "\\" in name or ":" in name:
        return "would land outside the extraction folder (absolute path, drive letter or backslash)"
    if ".." in PurePosixPath(name).parts:
        return "would land outside the extraction folder (a '..' part)"
    if info.create_system == 3 and stat.S_ISLNK(info.external_attr >> 16):
        return "is a symbolic link (refused: it could point outside the extraction folder)"
    if info.flag_bits & 0x1:
        return "is encrypted"
    return None


def check_entries(zf: zipfile.ZipFile, archive: str | Path) -> list[zipfile.ZipInfo]:
    """The archive's entries, after refusing any that is unsafe (see the module docstring)."""
    infos = zf.infolist()
    if len(infos) > MAX_ENTRIES:
        raise ConfigurationError(f"more than {MAX_ENTRIES} entries in the archive", file=archive)
    seen: set[str] = set()
    folders: set[str] = set()
    total = 0
    for info in infos:
        problem = _entry_problem(info)
        if problem:
            raise ConfigurationError(f"archive entry {info.filename!r} {problem}", file=archive)
        key = info.filename.rstrip("/")
        if key in seen:
            if info.is_dir() and info.filename in folders:
                continue  # a folder listed twice, as some zip tools write it: the same folder
            raise ConfigurationError(f"archive entry {info.filename!r} appears twice", file=archive)
        seen.add(key)
        if info.is_dir():
            folders.add(info.filename)
        total += info.file_size
    if total > MAX_TOTAL_BYTES:
        raise ConfigurationError(
            f"archive would unpack to {total / 2**20:.0f} MiB, more than {MAX_TOTAL_BYTES / 2**20:.0f} MiB",
            file=archive,
        )
    return infos


@contextmanager
def open_zip(archive: Path, what: str = "zip archive") -> Iterator[zipfile.ZipFile]:
    """A checked ZipFile; any sign of a corrupt archive becomes a ConfigurationError naming it."""
    try:
        zf = zipfile.ZipFile(archive)
    except ZIP_ERRORS as error:
        raise ConfigurationError(f"not a valid {what}: {error}", file=archive) from None
    with zf:
        check_entries(zf, archive)
        yield zf


def read_entry(zf: zipfile.ZipFile, name: str, archive: str | Path, limit: int) -> bytes:
    """One entry's bytes (at most `limit`), or a ConfigurationError naming archive and entry."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        raise ConfigurationError(f"archive has no {name}", file=archive) from None
    if info.file_size > limit:
        raise ConfigurationError(f"{name} is larger than {limit // 2**20} MiB", file=archive)
    try:
        return zf.read(info)
    except ZIP_ERRORS as error:
        raise ConfigurationError(f"{name}: corrupt archive entry: {error}", file=archive) from None


def extract_archive(
    archive: Path, dest: Path, what: str = "SSP archive (zip)", wanted: Callable[[str], bool] | None = None
) -> None:
    """Unpack `archive` into `dest` after checking every entry; nothing lands outside `dest`. With
    `wanted`, only the files whose entry name it accepts are written (every folder is still made and
    every entry checked), e.g. the XML files of an .ssp without its FMUs."""
    root = dest.resolve()
    with open_zip(archive, what) as zf:
        budget = _budget.get()
        if budget is not None:
            budget.charge(sum(i.file_size for i in zf.infolist()), archive)
        for info in zf.infolist():
            target = root.joinpath(*PurePosixPath(info.filename).parts)
            if not target.resolve().is_relative_to(root):
                raise ConfigurationError(
                    f"archive entry {info.filename!r} would land outside the extraction folder", file=archive
                )
            try:
                if info.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                if wanted is not None and not wanted(info.filename):
                    continue
                with zf.open(info) as source, open(target, "wb") as sink:
                    shutil.copyfileobj(source, sink)
            except ZIP_ERRORS as error:
                raise ConfigurationError(
                    f"archive entry {info.filename!r} cannot be unpacked: {error}", file=archive
                ) from None


def new_private_folder(prefix: str) -> Path:
    """A fresh temporary folder (mode 0700), removed by `remove_private_folder` or, failing that,
    by `remove_live_folders` (at exit, or when an interrupted run must end at once)."""
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    _live_folders.add(folder)
    return folder


def remove_private_folder(folder: Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)
    _live_folders.discard(folder)


@contextmanager
def private_folder(prefix: str) -> Iterator[Path]:
    """A fresh temporary folder (mode 0700), removed when the context ends or, failing that, at exit."""
    folder = new_private_folder(prefix)
    try:
        yield folder
    finally:
        remove_private_folder(folder)


def file_identity(path: Path) -> tuple[int, int, int, int]:
    """The file behind `path` as it is now (device, inode, size, mtime): equal for the same
    unchanged file, whatever the path it is reached by."""
    info = os.stat(path)
    return (info.st_dev, info.st_ino, info.st_size, info.st_mtime_ns)


@dataclass
class _Unpacked:
    folder: Path
    users: int


class UnpackedFmus:
    """The folders FMU files are unpacked in, one per distinct file, shared by the instances alive
    that use it (counted) and removed with the last of them; owned by a `vtol_cosim.Session` (or by
    whoever makes slaves without one), so that what one session unpacked is never another's."""

    def __init__(self) -> None:
        self._folders: dict[tuple, _Unpacked] = {}
        self._lock = threading.Lock()  # runs in threads of one session share its folders

    def acquire(self, fmu: Path) -> tuple[Path, tuple]:
        """The folder `fmu` is unpacked in (unpacked now unless an instance alive already has it)
        and the key to hand back to `release`."""
        key = file_identity(fmu)  # one folder per distinct FMU file
        with self._lock:
            entry = self._folders.get(key)
            if entry is None:
                folder = new_private_folder("vtol_fmu_")
                try:
                    extract_archive(fmu, folder, "FMU (a zip archive with modelDescription.xml)")
                except BaseException:
                    remove_private_folder(folder)
                    raise
                entry = self._folders[key] = _Unpacked(folder, 0)
            entry.users += 1
            return entry.folder, key

    def release(self, key: tuple) -> None:
        """One user less of an unpacked FMU; the last one removes its folder."""
        with self._lock:
            entry = self._folders.get(key)
            if entry is None:
                return
            entry.users -= 1
            if entry.users > 0:
                return
            del self._folders[key]
        remove_private_folder(entry.folder)

    @property
    def folders(self) -> list[Path]:
        """The folders unpacked now."""
        with self._lock:
            return [entry.folder for entry in self._folders.values()]

    def close(self) -> None:
        """Remove every folder still unpacked (their instances must be freed first)."""
        with self._lock:
            entries, self._folders = list(self._folders.values()), {}
        for entry in entries:
            remove_private_folder(entry.folder)


def remove_live_folders() -> None:
    """Remove every private folder still alive (at exit, or when a run must end at once)."""
    for folder in list(_live_folders):
        shutil.rmtree(folder, ignore_errors=True)


atexit.register(remove_live_folders)
