"""Files written into an output folder, so that nothing planted there can redirect them.

- `atomic_file(path)`: the bytes go to a new file of an unguessable name in the same folder
  (mkstemp: O_CREAT | O_EXCL), renamed onto `path` when complete: a symbolic link at `path` is
  replaced, never followed, and `path` is the old file or the whole new one, never a part (a
  full disk leaves no 0-byte results.mat). A failure removes the temporary file and raises
  `OutputError` naming `path`.
- `create_exclusive(path)`: a new file for streaming (results.csv), after removing whatever is
  at `path` (unlink removes a link, not what it points to); O_EXCL | O_NOFOLLOW refuse a link
  planted in between.
- `claimed_folder(folder, names)`: the folder created and checked (its name must encode in the
  file system's encoding, UTF-8 here, and every file the run writes there, temporary names
  included, must fit the system's limits on names and paths, so that the results are not lost
  after the run), locked
  against another run writing it at the same time (`locked_folder`, as a campaign's folder is),
  and the files of an earlier run (`names`) set aside, so nothing stale is left beside the new
  results: removed when the run ends, put back if it was refused before it flew.
- `check_file_path(path, what, out, names)`: a file the run writes besides its results (a
  checkpoint) checked before the flight as `claimed_folder` checks the folder: its name encodes
  and fits, it is not a folder, its folder exists and is writable (or is the output folder), and
  it is none of the run's own files (`names` in `out`, the lock, the output folder itself).
"""

from __future__ import annotations

import errno
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from vtol_cosim.errors import ConfigurationError, OutputError

FILE_MODE = 0o644
RUN_LOCK = ".run.lock"  # held by the run writing the folder (`claimed_folder`)
EARLIER_RUN = ".earlier-run"  # where the earlier run's files wait while a run starts (`EarlierRun`)


def reason(error: OSError) -> str:
    """An OSError's text without the file name (our messages name the file themselves)."""
    return error.strerror or str(error)


_TEMPORARY_EXTRA = len("..12345678.partial")  # what `atomic_file`'s temporary name adds to a name


def check_fits(path: Path, what: str) -> None:
    """A ConfigurationError unless `path` (absolute), and the temporary name `atomic_file` gives it,
    fit the system's limits: each name at most NAME_MAX bytes, the whole at most PATH_MAX. A run
    that flew would otherwise fail only when it writes (or leave some files and not others)."""
    encoded = os.fsencode(os.path.abspath(path))
    name_max, path_max = _limits(Path(os.fsdecode(encoded)).parent)
    longest = max((len(part) for part in encoded.split(b"/")[:-1]), default=0)
    name = len(os.path.basename(encoded)) + _TEMPORARY_EXTRA
    if max(longest, name) > name_max:
        raise ConfigurationError(
            f"the name of {what} is too long (more than the {name_max} bytes a name may have here, "
            f"with the {_TEMPORARY_EXTRA} a temporary name adds)",
            file=_shown(path),
        )
    if len(encoded) + _TEMPORARY_EXTRA >= path_max:
        raise ConfigurationError(
            f"the path of {what} is too long ({len(encoded)} bytes; a path may have {path_max} "
            f"here, less the {_TEMPORARY_EXTRA} a temporary name adds)",
            file=_shown(path),
        )


def _limits(folder: Path) -> tuple[int, int]:
    """NAME_MAX and PATH_MAX of the file system holding `folder` (its nearest existing ancestor)."""
    for place in (folder, *folder.parents):
        try:
            return os.pathconf(place, "PC_NAME_MAX"), os.pathconf(place, "PC_PATH_MAX")
        except (OSError, ValueError, AttributeError):
            continue
    return 255, 4096


def _shown(path: Path) -> str:
    """`path` for a message: at most 200 characters (its end, which names it)."""
    text = str(path)
    return text if len(text) <= 200 else "..." + text[-197:]


def check_file_path(path: Path, what: str, out: Path | None = None, names: Iterable[str] = ()) -> None:
    """A ConfigurationError unless the run can write `path` at its end (see the module docstring);
    `out`, `names`: the run's output folder and the files it writes there, which `path` may not
    be (nor the folder, its lock or what it sets aside there)."""
    check_encodable(path, what)
    check_fits(path, what)
    absolute = Path(os.path.abspath(path))
    folder = absolute.parent
    if out is not None:
        real, own = Path(os.path.realpath(folder)) / absolute.name, Path(os.path.realpath(out))
        if own in (real, absolute) or own / EARLIER_RUN in (*real.parents, *absolute.parents):
            raise ConfigurationError(
                f"{what} is the run's output folder (or inside its {EARLIER_RUN})", file=_shown(path)
            )
        if own in (real.parent, folder) and absolute.name in {*names, RUN_LOCK}:
            raise ConfigurationError(
                f"{what} would replace the run's own {absolute.name}: name another file", file=_shown(path)
            )
    if absolute.is_dir():
        raise ConfigurationError(f"{what} is a folder, not a file", file=_shown(path))
    if os.path.exists(absolute) and not absolute.is_file():  # renamed onto, the node itself would go
        raise ConfigurationError(
            f"{what} is a device, FIFO or socket (or a link to one), not a file: name a file",
            file=_shown(path),
        )
    if out is not None and folder == Path(os.path.abspath(out)):
        return  # the run creates it (claimed_folder) and checks it as its output folder
    if not folder.is_dir():
        raise ConfigurationError(f"the folder of {what} does not exist", file=_shown(path))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigurationError(f"the folder of {what} is not writable", file=_shown(path))


def check_encodable(path: Path, what: str = "the output folder") -> None:
    """A ConfigurationError if `path` cannot be written as a file name of this system (UTF-8 on
    Linux): a name from undecodable bytes would pass the checks and fail when results are written."""
    encoding = sys.getfilesystemencoding()
    try:
        str(path).encode(encoding)
    except UnicodeEncodeError:
        shown = str(path).encode(encoding, "backslashreplace").decode("ascii", "backslashreplace")
        raise ConfigurationError(
            f"the name of {what} is not valid {encoding.upper()}: rename it", file=shown
        ) from None


@contextmanager
def atomic_file(path: Path, durable: bool = False) -> Iterator[BinaryIO]:
    """A binary file to write `path`'s new content into; renamed onto `path` when the block ends
    (see the module docstring). `durable`: fsync before the rename."""
    path = Path(path)
    try:
        fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    except OSError as error:
        raise OutputError(path, f"cannot write: {reason(error)}") from None
    try:
        os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as stream:
            yield stream
            stream.flush()
            if durable:
                os.fsync(stream.fileno())
        os.replace(temporary, path)
    except OSError as error:
        _remove_temporary(temporary)
        raise OutputError(path, f"cannot write: {reason(error)}") from None
    except BaseException:
        _remove_temporary(temporary)
        raise


def write_atomic(path: Path, data: bytes, durable: bool = False) -> Path:
    """`path` holds `data`, written as `atomic_file` writes."""
    with atomic_file(path, durable) as stream:
        stream.write(data)
    return Path(path)


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """A matplotlib figure as a PNG at `path`, written as `atomic_file` writes."""
    fig.tight_layout()
    with atomic_file(path) as stream:
        fig.savefig(stream, format="png", dpi=dpi)
    return Path(path)


def create_exclusive(path: Path) -> int:
    """A file descriptor of a new, empty `path` (opened for appending), see the module docstring."""
    path = Path(path)
    _unlink(path)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND | getattr(os, "O_NOFOLLOW", 0)
    try:
        return os.open(path, flags | getattr(os, "O_CLOEXEC", 0), FILE_MODE)
    except OSError as error:
        raise OutputError(path, f"cannot create: {reason(error)}") from None


@contextmanager
def claimed_folder(folder: Path, names: Iterable[str]) -> Iterator[EarlierRun]:
    """`folder` created if needed and locked for the block (`locked_folder`, against another run
    writing it at the same time: each would remove and replace the other's files, leaving a mix),
    and the files `names` an earlier run left there set aside (`EarlierRun`): removed when the
    block ends, or put back by `EarlierRun.restore` for a run refused before it flew (which leaves
    no trace: a folder this call created is removed again, with its lock file)."""
    check_encodable(folder)
    created = not os.path.lexists(folder)
    for name in names:
        check_fits(folder / name, "the output folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as error:
        text = reason(error) if isinstance(error, OSError) else str(error)
        raise ConfigurationError(f"cannot create the output folder: {text}", file=folder) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigurationError("the output folder is not writable", file=folder)
    with locked_folder(folder, RUN_LOCK, "run"):
        earlier = EarlierRun(folder, tuple(names))
        try:
            yield earlier
        finally:
            earlier.discard()
            if created and earlier.restored:
                _remove_if_only_lock(folder)


def _remove_if_only_lock(folder: Path) -> None:
    """Remove `folder` if nothing but its run lock is in it (a refused run's new folder)."""
    try:
        if [p.name for p in folder.iterdir()] == [RUN_LOCK]:
            (folder / RUN_LOCK).unlink()
            folder.rmdir()
    except OSError:
        pass  # something appeared meanwhile: the folder stays


class EarlierRun:
    """The files `names` of an earlier run in `folder`, moved into `folder/.earlier-run/` (a rename:
    a link is moved, never followed), so that nothing stale is left beside the new results and
    nothing is lost if the new run is refused before it flies (a checkpoint that does not fit)."""

    def __init__(self, folder: Path, names: tuple[str, ...]) -> None:
        self.folder, self.names, self.aside = folder, names, folder / EARLIER_RUN
        self.restored = False
        _remove_tree(self.aside)  # left by a process killed mid-run: older than what is in the folder
        made = False
        for name in names:
            path = folder / name
            if path.is_dir() and not path.is_symlink():
                raise _folder_in_the_way(path)
            if not os.path.lexists(path):
                continue
            try:
                if not made:  # a new folder of ours (never one planted meanwhile: mkdir would fail)
                    os.mkdir(self.aside, 0o700)
                    made = True
                os.replace(path, self.aside / name)
            except OSError as error:
                raise OutputError(path, f"cannot replace: {reason(error)}") from None

    def restore(self) -> None:
        """Put the earlier run's files back, removing what this run wrote under their names."""
        for name in self.names:
            kept = self.aside / name
            try:
                if os.path.lexists(kept):
                    os.replace(kept, self.folder / name)
                else:
                    (self.folder / name).unlink(missing_ok=True)
            except OSError:
                continue  # what cannot be put back stays aside, in .earlier-run/
        self.restored = True
        self.discard()

    def discard(self) -> None:
        _remove_tree(self.aside)


def _remove_tree(folder: Path) -> None:
    """Remove `folder` and what it holds (links removed, not followed); nothing if it is absent."""
    import shutil

    if folder.is_symlink():
        folder.unlink()
    elif folder.is_dir():
        shutil.rmtree(folder, ignore_errors=True)


@contextmanager
def locked_folder(folder: Path, lock_name: str, holder: str) -> Iterator[None]:
    """Hold an exclusive `fcntl` lock on `folder/lock_name` while the block runs (released by the
    system when the process ends, however it ends: no stale lock to clear by hand); a
    ConfigurationError naming the other command's pid if another `holder` has it. Where the system
    has no such locks (Windows, some network file systems) none is taken."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    path = folder / lock_name
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags, FILE_MODE)
    except OSError as error:
        raise ConfigurationError(f"cannot open the lock file: {reason(error)}", file=path) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            raise ConfigurationError(
                f"another {holder}{f' (pid {other})' if other else ''} is writing this folder: "
                "wait for it to end or use another --out",
                file=folder,
            ) from None
        except OSError as error:
            if error.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOTSUP):
                raise ConfigurationError(f"cannot lock: {reason(error)}", file=path) from None
        else:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        yield
    finally:
        os.close(fd)


def refuse_link(path: Path) -> None:
    """A ConfigurationError if `path` is a symbolic link (a folder the command creates itself)."""
    if path.is_symlink():
        raise ConfigurationError("is a symbolic link where a folder of ours belongs: remove it", file=path)


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass
    except IsADirectoryError:
        raise _folder_in_the_way(path) from None
    except OSError as error:
        raise OutputError(path, f"cannot replace: {reason(error)}") from None


def _folder_in_the_way(path: Path) -> ConfigurationError:
    return ConfigurationError("is a folder where the run writes a file: remove it", file=path)


def _remove_temporary(name: str) -> None:
    try:
        os.unlink(name)
    except OSError:
        pass
