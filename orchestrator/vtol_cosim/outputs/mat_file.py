"""results.mat: `time` and one struct per component (`Plant.z` in MATLAB as in the CSV), in MATLAB's
Level 5 MAT-file format, uncompressed.

Written here rather than by scipy.io.savemat: importing scipy.io costs about 0.1 s of CPU (it pulls
in scipy.sparse and scipy's array-API layer), a tenth of a one-second flight's whole command, and
the part of the format a flight needs, double columns in 1x1 structs, is a page. The bytes after the
header are savemat's for the same dict (tests/test_mat_file.py compares them); the header's text
names this program instead of a date, so that the same flight gives the same file. Read back with
scipy (`read_mat`). Not compressed: zlib took 0.6-0.8 s of CPU for the 12 MB of a 300 s flight to
make the file 1.6 times smaller (flight data compress badly).

Layout (MATLAB's "MAT-File Format", Level 5): a 128-byte header, then one miMATRIX element per
variable: array flags, dimensions, name, then the column of doubles or, for a struct, the length
of its field names, the names, and one nameless miMATRIX per field. Elements of up to 4 bytes
are written in the small form (tag and data in 8 bytes), as savemat does.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np

from vtol_cosim import __version__
from vtol_cosim.errors import OutputError
from vtol_cosim.outputs.files import atomic_file
from vtol_cosim.outputs.recorders import Result

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX = 1, 5, 6, 9, 14
MX_STRUCT, MX_DOUBLE = 2, 6
MAX_NAME = 63  # MATLAB's namelengthmax
MAX_ELEMENT = 2**32 - 1  # an element's byte count is 32 bits


def write_mat(result: Result, path: Path) -> Path:
    """Write `result` to `path` (whole or not at all: under a temporary name, then renamed)."""
    path = Path(path)
    components: dict[str, dict[str, np.ndarray]] = {}
    for k, name in enumerate(result.columns):
        component, _, variable = name.partition(".")
        fields = components.setdefault(component, {})
        field = matlab_field(variable)
        if field in fields:
            raise OutputError(
                path, f"{name} and another output of {component} are both {component}.{field} in MATLAB"
            )
        fields[field] = result.values[:, k]
    _check_names(path, components)
    widest = max((len(fields) for fields in components.values()), default=0)
    if 8 * len(result.time) * widest + 64 * (widest + 1) > MAX_ELEMENT:
        raise OutputError(path, "a component's columns are too large for a MAT-file (over 4 GiB)")
    with atomic_file(path) as stream:
        stream.write(_header())
        stream.write(_column(b"time", result.time))
        for component, fields in components.items():
            stream.write(_struct(component.encode("latin-1"), fields))
    return path


def read_mat(path: Path) -> Result:
    """Read back a file written by `write_mat` (for tests and users in Python)."""
    import scipy.io

    data = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    columns, values = [], []
    for component in sorted(k for k in data if not k.startswith("__") and k != "time"):
        fields = data[component]
        for variable in fields._fieldnames:
            columns.append(f"{component}.{variable}")
            values.append(np.atleast_1d(getattr(fields, variable)))
    return Result(np.atleast_1d(data["time"]), tuple(columns), np.column_stack(values))


def _check_names(path: Path, components: dict[str, dict[str, np.ndarray]]) -> None:
    """An OutputError for a name MATLAB cannot hold (savemat would fail on it or drop it)."""
    for component, fields in components.items():
        if component in ("", "time") or component[0] == "_" or not _latin1(component):
            raise OutputError(
                path,
                f"component {component!r} cannot be a MATLAB variable (Latin-1, not 'time', no leading '_')",
            )
        for field in fields:
            if not field or field[0] in "_0123456789" or len(field) > MAX_NAME or not field.isascii():
                raise OutputError(
                    path,
                    f"{component}.{field} cannot be a MATLAB struct field (ASCII, 1-{MAX_NAME} "
                    "characters, not starting with a digit or '_'); results.csv holds it",
                )


def matlab_field(variable: str) -> str:
    """`variable` as a MATLAB struct field: every ASCII character but letters, digits and '_' (an
    FMI name may hold any: `der(x)`, `y,"z`) becomes '_' (what else MATLAB cannot hold is refused,
    `_check_names`); results.csv keeps the name as it is."""
    return _NOT_IN_A_FIELD.sub("_", variable)


_NOT_IN_A_FIELD = re.compile(r"[\x00-/:-@\[-^`{-\x7f]")  # ASCII but letters, digits and '_'


def _latin1(text: str) -> bool:
    try:
        text.encode("latin-1")
    except UnicodeEncodeError:
        return False
    return True


def _header() -> bytes:
    text = f"MATLAB 5.0 MAT-file, written by vtol-cosim {__version__}".encode("ascii")
    return text.ljust(116, b"\0") + bytes(8) + struct.pack("<H", 0x0100) + b"IM"


def _element(data_type: int, data: bytes) -> bytes:
    if len(data) <= 4:  # the small form
        return struct.pack("<I", len(data) << 16 | data_type) + data.ljust(4, b"\0")
    return struct.pack("<II", data_type, len(data)) + data + bytes(-len(data) % 8)


def _matrix(name: bytes, mx_class: int, dims: tuple[int, int], body: bytes) -> bytes:
    head = (
        _element(MI_UINT32, struct.pack("<II", mx_class, 0))
        + _element(MI_INT32, struct.pack("<ii", *dims))
        + _element(MI_INT8, name)
    )
    return struct.pack("<II", MI_MATRIX, len(head) + len(body)) + head + body


def _column(name: bytes, values: np.ndarray) -> bytes:
    data = np.ascontiguousarray(values, dtype="<f8").tobytes()
    return _matrix(name, MX_DOUBLE, (len(values), 1), _element(MI_DOUBLE, data))


def _struct(name: bytes, fields: dict[str, np.ndarray]) -> bytes:
    width = max(map(len, fields)) + 1
    names = b"".join(field.encode("ascii").ljust(width, b"\0") for field in fields)
    body = [_element(MI_INT32, struct.pack("<i", width)), _element(MI_INT8, names)]
    body += [_column(b"", values) for values in fields.values()]
    return _matrix(name, MX_STRUCT, (1, 1), b"".join(body))
