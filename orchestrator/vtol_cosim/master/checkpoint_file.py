"""A checkpoint file: the whole system at one communication point, as bytes that cannot run code.

Layout: the magic line `VTOL-COSIM CHECKPOINT`, one line of JSON (the header: format version,
vtol-cosim version, the system's identity and hash, the payload's length and SHA-256), then the
payload, an uncompressed .npz read with `allow_pickle=False`: plain arrays only, so loading a file
from elsewhere builds nothing but numbers and bytes (the FMU states inside are bytes the FMUs
themselves check when they deserialise them, docs/fmu-state.md). Everything is checked before the
payload is parsed: a file that is not a regular file, too large, not a checkpoint, of another
format or vtol-cosim version, truncated or damaged is refused with one line naming it.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import stat
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vtol_cosim import __version__
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs.files import write_atomic

MAGIC = b"VTOL-COSIM CHECKPOINT\n"
COUNTERS = ("grid_steps", "communication_points", "initialization_iterations")
FORMAT = 1
MAX_BYTES = 2**31  # a 300 s flight's checkpoint is about 30 MB; anything this large is not one of ours
_MAX_HEADER = 1 << 20


@dataclass(frozen=True)
class Checkpoint:
    """The system at communication point `time`.

    `identity`: what fixed the run (see `checkpoint.system_identity`); `states`: each component's
    serialised FMU state; `outputs`/`inputs`: the signal buffers per type; `rows`: every recorded
    row up to and including `time` (column 0 the time); `counters`: the execution report's grid
    steps, communication points and initialisation iterations.
    """

    identity: dict
    time: float
    counters: dict[str, int]
    states: dict[str, bytes]
    outputs: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    rows: np.ndarray

    @property
    def system_hash(self) -> str:
        return identity_hash(self.identity)


def identity_hash(identity: dict) -> str:
    """SHA-256 of the identity less the parameters (those a branch may change, see checkpoint.py)."""
    fixed = {k: v for k, v in identity.items() if k != "parameters"}
    return hashlib.sha256(json.dumps(fixed, sort_keys=True).encode("utf-8")).hexdigest()


def encode(checkpoint: Checkpoint) -> bytes:
    """The file's bytes: magic, header line, payload (same checkpoint, same bytes)."""
    arrays = {"rows": checkpoint.rows}
    for kind in ("outputs", "inputs"):
        arrays.update({f"{kind}/{t}": a for t, a in getattr(checkpoint, kind).items()})
    names = sorted(checkpoint.states)
    arrays.update({f"state/{k}": np.frombuffer(checkpoint.states[n], np.uint8) for k, n in enumerate(names)})
    payload = _npz(arrays)
    header = {
        "format": FORMAT,
        "vtol_cosim": __version__,
        "system": checkpoint.system_hash,
        "identity": checkpoint.identity,
        "time": checkpoint.time,
        "counters": checkpoint.counters,
        "states": names,
        "payload_bytes": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
    }
    return MAGIC + json.dumps(header, sort_keys=True).encode("utf-8") + b"\n" + payload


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
    """The checkpoint in `path`, or a one-line ConfigurationError naming the file and what is wrong."""
    place = {"file": str(path)}
    try:
        mode = os.stat(path).st_mode
    except OSError as error:
        raise ConfigurationError(f"cannot read the checkpoint: {error.strerror}", **place) from None
    if not stat.S_ISREG(mode):
        raise ConfigurationError("not a checkpoint: not a regular file (a folder, FIFO or device)", **place)
    try:
        with open(path, "rb") as stream:
            size = os.fstat(stream.fileno()).st_size
            if size > MAX_BYTES:
                raise ConfigurationError(
                    f"not a checkpoint: {size} bytes, more than the {MAX_BYTES} a checkpoint may have",
                    **place,
                )
            data = stream.read(MAX_BYTES + 1)
    except OSError as error:
        raise ConfigurationError(f"cannot read the checkpoint: {error.strerror}", **place) from None
    return decode(data, str(path))


def decode(data: bytes, source: str) -> Checkpoint:
    """`read_checkpoint` on bytes already read (`source` names them in errors)."""
    place = {"file": source}
    if not data.startswith(MAGIC):
        raise ConfigurationError("not a vtol-cosim checkpoint (no checkpoint header)", **place)
    end = data.find(b"\n", len(MAGIC), len(MAGIC) + _MAX_HEADER)
    if end < 0:
        raise ConfigurationError("truncated or damaged checkpoint: its header does not end", **place)
    try:
        header = json.loads(data[len(MAGIC) : end].decode("utf-8"))
        fields = (header["format"], header["vtol_cosim"], header["payload_bytes"], header["payload_sha256"])
    except (ValueError, KeyError, TypeError):
        raise ConfigurationError("damaged checkpoint: its header is not readable", **place) from None
    if fields[0] != FORMAT:
        raise ConfigurationError(
            f"checkpoint format {fields[0]!r}; this vtol-cosim {__version__} reads format {FORMAT}", **place
        )
    if fields[1] != __version__:
        raise ConfigurationError(
            f"checkpoint written by vtol-cosim {fields[1]}, this is {__version__}: "
            "FMU states are only valid for the version that wrote them",
            **place,
        )
    identity = header.get("identity")
    if not isinstance(identity, dict) or header.get("system") != identity_hash(identity):
        raise ConfigurationError("damaged checkpoint: its system hash does not match its header", **place)
    payload = data[end + 1 :]
    if len(payload) != fields[2]:
        what = "truncated" if len(payload) < fields[2] else "damaged"
        raise ConfigurationError(
            f"{what} checkpoint: {len(payload)} payload bytes, its header says {fields[2]}", **place
        )
    if hashlib.sha256(payload).hexdigest() != fields[3]:
        raise ConfigurationError("damaged checkpoint: the payload does not match its checksum", **place)
    try:
        return _from_payload(header, payload)
    except (ValueError, KeyError, TypeError, OSError, zipfile.BadZipFile):
        raise ConfigurationError("damaged checkpoint: the payload is not readable", **place) from None


def _from_payload(header: dict, payload: bytes) -> Checkpoint:
    with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
        arrays = {name: npz[name] for name in npz.files}
    kinds = {
        kind: {name.split("/", 1)[1]: a for name, a in arrays.items() if name.startswith(f"{kind}/")}
        for kind in ("outputs", "inputs")
    }
    states = {str(name): arrays[f"state/{k}"].tobytes() for k, name in enumerate(header["states"])}
    counters = {k: int(header["counters"][k]) for k in COUNTERS}
    if not (math.isfinite(float(header["time"])) and arrays["rows"].ndim == 2):
        raise ValueError("not a time or not a recording")
    return Checkpoint(
        header["identity"],
        float(header["time"]),
        counters,
        states,
        kinds["outputs"],
        kinds["inputs"],
        arrays["rows"],
    )
