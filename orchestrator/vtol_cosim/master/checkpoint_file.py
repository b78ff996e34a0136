"""A checkpoint file: the whole system at one communication point, as bytes that cannot run code.

Layout: the magic line `VTOL-COSIM CHECKPOINT`, one line of JSON (the header: format version,
vtol-cosim version, the system's identity with every parameter value, the time, the counters,
the payload's length and the SHA-256 of header and payload together), then the payload, an
uncompressed .npz read without numpy's loader: plain arrays only, so loading a file from
elsewhere builds nothing but numbers and bytes (the FMU states inside are bytes the FMUs
themselves check when they deserialise them, docs/fmu-state.md). A checkpoint is untrusted
input: every field and member is checked (`decode` lists the order) and the whole is bounded
and covered by the checksum before anything else happens, so a file that is not a regular
file, too large, not a checkpoint, of another format or vtol-cosim version, truncated, damaged,
edited by hand or ill-formed is refused with one line naming it, never an internal error.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import stat
import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vtol_cosim import __version__
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.checkpoint_header import HeaderError, check_header
from vtol_cosim.master.extrapolation import MAX_ORDER
from vtol_cosim.master.routing import DTYPES
from vtol_cosim.outputs.files import write_atomic
from vtol_cosim.plan.resolve import SIGNAL_TYPES

MAGIC = b"VTOL-COSIM CHECKPOINT\n"
FORMAT = 2
MAX_BYTES = 2**31  # a 300 s flight's checkpoint is about 30 MB; anything this large is not one of ours
_MAX_HEADER = 1 << 20


@dataclass(frozen=True)
class Checkpoint:
    """The system at communication point `time`.

    `identity`: what fixed the run (see `checkpoint.system_identity`); `states`: each component's
    serialised FMU state; `outputs`/`inputs`: the signal buffers per type; `rows`: every recorded
    row up to and including `time` (column 0 the time); `counters`: the execution report's grid
    steps, communication points and initialisation iterations; `history`: with input
    extrapolation, its history (the times and the Real inputs routed at them, one row each; none
    without extrapolation).
    """

    identity: dict
    time: float
    counters: dict[str, int]
    states: dict[str, bytes]
    outputs: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    rows: np.ndarray
    history: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros((0, 0)))

    @property
    def system_hash(self) -> str:
        return identity_hash(self.identity)


def identity_hash(identity: dict) -> str:
    """SHA-256 of the identity less the parameters (those a branch may change, see checkpoint.py)."""
    fixed = {k: v for k, v in identity.items() if k != "parameters"}
    return hashlib.sha256(json.dumps(fixed, sort_keys=True).encode("utf-8")).hexdigest()


def encode(checkpoint: Checkpoint) -> bytes:
    """The file's bytes: magic, header line, payload (same checkpoint, same bytes)."""
    times, inputs = checkpoint.history
    arrays = {"rows": checkpoint.rows, "history/times": times, "history/inputs": inputs}
    for kind in ("outputs", "inputs"):
        arrays.update({f"{kind}/{t}": a for t, a in getattr(checkpoint, kind).items()})
    names = sorted(checkpoint.states)
    arrays.update({f"state/{k}": np.frombuffer(checkpoint.states[n], np.uint8) for k, n in enumerate(names)})
    payload = _npz(arrays)
    header = {
        "format": FORMAT,
        "vtol_cosim": __version__,
        "identity": checkpoint.identity,
        "time": checkpoint.time,
        "counters": checkpoint.counters,
        "states": names,
        "payload_bytes": len(payload),
    }
    header["sha256"] = _checksum(header, payload)
    return MAGIC + json.dumps(header, sort_keys=True).encode("utf-8") + b"\n" + payload


def _checksum(header: dict, payload: bytes) -> str:
    """SHA-256 of the header (its every field but this one, as sorted JSON) and the payload: the
    whole file, so that no field can be changed, by hand or by a damaged disk, without a word."""
    fields = {k: v for k, v in header.items() if k != "sha256"}
    text = json.dumps(fields, sort_keys=True).encode("utf-8")
    return hashlib.sha256(text + b"\n" + payload).hexdigest()


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    """The arrays as an uncompressed .npz (what `np.savez` writes) whose every member is time-stamped
    1980-01-01: same arrays, same bytes."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as target:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", (1980, 1, 1, 0, 0, 0))
            with target.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
    return out.getvalue()


def write_checkpoint(path: Path, checkpoint: Checkpoint) -> Path:
    """Written under a temporary name and renamed: a reader never sees a partial checkpoint."""
    return write_atomic(Path(path), encode(checkpoint))


def read_checkpoint(path: Path) -> Checkpoint:
    """The checkpoint in `path`, or a one-line ConfigurationError naming the file and what is wrong.
    A file that is not a regular one is never opened; the file opened is checked again, opened
    without blocking (a FIFO swapped in after the look would block the run), and its magic line
    is read before the rest (a large file of anything else is not read whole)."""
    place = {"file": str(path)}
    flags = (
        os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    )
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a folder, FIFO or device is never opened
            raise ConfigurationError(
                "not a checkpoint: not a regular file (a folder, FIFO or device)", **place
            )
        fd = os.open(path, flags)
    except OSError as error:
        raise ConfigurationError(f"cannot read the checkpoint: {error.strerror}", **place) from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_BYTES:
        os.close(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ConfigurationError(
                "not a checkpoint: not a regular file (a folder, FIFO or device)", **place
            )
        raise ConfigurationError(
            f"not a checkpoint: {info.st_size} bytes, more than the {MAX_BYTES} a checkpoint may have",
            **place,
        )
    with os.fdopen(fd, "rb") as stream:
        try:
            data = stream.read(len(MAGIC))
            if data == MAGIC:
                data += stream.read(MAX_BYTES + 1 - len(MAGIC))
        except OSError as error:
            raise ConfigurationError(f"cannot read the checkpoint: {error.strerror}", **place) from None
        except MemoryError:
            raise ConfigurationError("cannot read the checkpoint: not enough memory", **place) from None
    return decode(data, str(path))


def decode(data: bytes, source: str) -> Checkpoint:
    """`read_checkpoint` on bytes already read (`source` names them in errors). The checks, in
    order, each refusing with one line naming `source`: the magic line, a header line of at most
    1 MiB that parses as JSON, its format and vtol-cosim version, every header field's type and
    range (checkpoint_header.py), the payload's length, the checksum over header and payload, then
    the payload's members (names, types and sizes from their own headers before anything is
    allocated) and their fit with the header (module docstring)."""
    place = {"file": source}
    if not data.startswith(MAGIC):
        raise ConfigurationError("not a vtol-cosim checkpoint (no checkpoint header)", **place)
    end = data.find(b"\n", len(MAGIC), len(MAGIC) + _MAX_HEADER)
    if end < 0:
        raise ConfigurationError("truncated or damaged checkpoint: its header does not end", **place)
    try:
        header = json.loads(data[len(MAGIC) : end].decode("utf-8"), object_pairs_hook=_unique_keys)
    except (ValueError, RecursionError):
        raise ConfigurationError("damaged checkpoint: its header is not readable", **place) from None
    if not isinstance(header, dict) or "format" not in header:
        raise ConfigurationError("damaged checkpoint: its header is not readable", **place)
    if header["format"] != FORMAT:
        shown = _shown(header["format"])
        raise ConfigurationError(
            f"checkpoint format {shown}; this vtol-cosim {__version__} reads format {FORMAT}", **place
        )
    if header.get("vtol_cosim") != __version__:
        shown = _shown(header.get("vtol_cosim")).strip('"')
        raise ConfigurationError(
            f"checkpoint written by vtol-cosim {shown}, this is {__version__}: "
            "FMU states are only valid for the version that wrote them",
            **place,
        )
    try:
        check_header(header)
    except HeaderError as error:
        raise ConfigurationError(f"damaged checkpoint: in its header, {error}", **place) from None
    payload, expected = data[end + 1 :], header["payload_bytes"]
    if len(payload) != expected:
        what = "truncated" if len(payload) < expected else "damaged"
        raise ConfigurationError(
            f"{what} checkpoint: {len(payload)} payload bytes, its header says {expected}", **place
        )
    if _checksum(header, payload) != header["sha256"]:
        raise ConfigurationError("damaged checkpoint: it does not match its checksum", **place)
    try:
        return _from_payload(header, payload)
    except _UNREADABLE as error:
        why = str(error) if isinstance(error, PayloadError) else "its payload is not readable"
        raise ConfigurationError(f"damaged checkpoint: {why}", **place) from None


# What reading a payload that is no checkpoint's may raise: our checks (PayloadError), numpy's
# .npy header parser, zipfile (a damaged zip; NotImplementedError for a method, flag or zip
# version it has not, RuntimeError for an encrypted member).
_UNREADABLE: tuple[type[Exception], ...] = (ValueError, OSError, EOFError, struct.error, OverflowError)
_UNREADABLE += (zipfile.BadZipFile, NotImplementedError, RuntimeError)


def _shown(value: object) -> str:
    """A header value for a message: a scalar as JSON, at most 40 characters; else what it is."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return json.dumps(value)[:40]
    return "a list" if isinstance(value, list) else "an object"


class PayloadError(ValueError):
    """What is wrong with a checkpoint's payload (the caller names the file)."""


def _unique_keys(pairs: list[tuple[str, object]]) -> dict:
    """A JSON object, refused if it names a field twice (which one counts would be a guess)."""
    fields = dict(pairs)
    if len(fields) != len(pairs):
        raise ValueError("a field twice")
    return fields


def _from_payload(header: dict, payload: bytes) -> Checkpoint:
    identity, time, counters = header["identity"], float(header["time"]), header["counters"]
    expected: dict[str, tuple[Any, int]] = {
        "rows": (np.float64, 2),
        "history/times": (np.float64, 1),
        "history/inputs": (np.float64, 2),
    }
    for kind in ("outputs", "inputs"):
        expected.update({f"{kind}/{t}": (DTYPES[t], 1) for t in SIGNAL_TYPES})
    expected.update({f"state/{k}": (np.uint8, 1) for k in range(len(header["states"]))})
    arrays = _members(payload, expected)
    rows = arrays["rows"]
    times = rows[:, 0] if rows.shape[1] else rows[:, :0]
    names = [c["name"] for c in identity["components"]]
    if header["states"] != sorted(names):  # sorted as `encode` writes them: state/k is the k-th
        raise PayloadError("its FMU states are not those of its components")
    if not (len(times) == counters["communication_points"] >= 1 and rows.shape[1] >= 1):
        raise PayloadError("its recording does not hold its communication points")
    if counters["grid_steps"] >= len(times):  # each grid step ends on a point after the first
        raise PayloadError("it counts more grid steps than its recording has points after the start")
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        raise PayloadError("the times of its recording are not finite and increasing")
    if not (
        np.isfinite(rows).all() and all(np.isfinite(arrays[f"{k}/Real"]).all() for k in ("outputs", "inputs"))
    ):
        raise PayloadError("its recording or buffers hold a value that is not finite (a run records none)")
    if times[0] != identity["start"] or times[-1] != time:
        raise PayloadError("its recording does not run from its start time to its time")
    history = (arrays["history/times"], arrays["history/inputs"])
    _check_history(history, time, identity["extrapolation"] is not None)
    kinds = {kind: {t: arrays[f"{kind}/{t}"] for t in SIGNAL_TYPES} for kind in ("outputs", "inputs")}
    states = {name: arrays[f"state/{k}"].tobytes() for k, name in enumerate(header["states"])}
    return Checkpoint(
        identity, time, dict(counters), states, kinds["outputs"], kinds["inputs"], rows, history
    )


def _check_history(history: tuple[np.ndarray, np.ndarray], time: float, extrapolating: bool) -> None:
    """An extrapolation's history: 1 to MAX_ORDER + 1 finite rows at increasing times up to
    `time`, one per time; none without extrapolation."""
    times, inputs = history
    if not extrapolating:
        if len(times) or inputs.size:
            raise PayloadError("it holds an extrapolation history, but its run extrapolated nothing")
        return
    fits = 1 <= len(times) == inputs.shape[0] <= MAX_ORDER + 1
    ordered = bool(np.all(np.diff(times) > 0)) and fits and times[-1] <= time
    if not (ordered and np.isfinite(times).all() and np.isfinite(inputs).all()):
        raise PayloadError("its extrapolation history is not one of a run's")


def _members(payload: bytes, expected: dict[str, tuple[Any, int]]) -> dict[str, np.ndarray]:
    """The payload's arrays, each named in `expected` with its dtype and number of dimensions; every
    member's size is checked against what its own .npy header says before anything is allocated,
    so a forged shape cannot ask for more memory than the payload has."""
    with zipfile.ZipFile(io.BytesIO(payload)) as archive:
        members = archive.infolist()
        names = [m.filename.removesuffix(".npy") for m in members]
        if sorted(names) != sorted(expected) or len(members) != len(expected):
            raise PayloadError("its payload does not hold the arrays a checkpoint holds")
        if sum(m.file_size for m in members) > len(payload):
            raise PayloadError("its payload's members are larger than the payload")
        arrays = {}
        for member, name in zip(members, names):
            if member.compress_type != zipfile.ZIP_STORED or member.file_size != member.compress_size:
                raise PayloadError(f"its payload's member {name} is compressed")
            with archive.open(member) as stream:
                data = stream.read(member.file_size + 1)
            arrays[name] = _array(data, *expected[name], name)
    return arrays


def _array(data: bytes, dtype: Any, ndim: int, name: str) -> np.ndarray:
    """The .npy bytes `data` as an array of `dtype` with `ndim` dimensions whose data fills the rest."""
    stream = io.BytesIO(data)
    version = np.lib.format.read_magic(stream)
    if version not in ((1, 0), (2, 0)):
        raise PayloadError(f"its payload's member {name} is not a plain array")
    read_header = (
        np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    )
    shape, fortran_order, found = read_header(stream)
    expected = np.dtype(dtype).newbyteorder("<")
    if found != expected or fortran_order or len(shape) != ndim:
        raise PayloadError(f"its payload's member {name} is not a {ndim}-D array of {expected.name}")
    count = math.prod(shape)
    if min(shape, default=0) < 0 or count * expected.itemsize != len(data) - stream.tell():
        raise PayloadError(f"its payload's member {name} does not hold the {shape} its header says")
    return np.frombuffer(data, expected, count, stream.tell()).reshape(shape).astype(dtype)
