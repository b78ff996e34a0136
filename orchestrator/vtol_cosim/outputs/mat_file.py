"""results.mat: `time` and one struct per component (`Plant.z` in MATLAB as in the CSV), in MATLAB's
Level 5 MAT-file format, uncompressed. An FMI 3.0 array's element columns (`Comp.y[1]`, ...; every
dimension above 1) are one field `Comp.y` of rows x the array's dimensions.

Written here rather than by scipy.io.savemat: importing scipy.io costs about 0.1 s of CPU (it pulls
in scipy.sparse and scipy's array-API layer), a tenth of a one-second flight's whole command, and
the part of the format a flight needs, double columns in 1x1 structs, is a page. The bytes after the
header are savemat's for the same dict (tests/outputs/test_mat_file.py compares them); the header's text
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
from vtol_cosim.plan.model_description import element_name

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX = 1, 5, 6, 9, 14
MX_STRUCT, MX_DOUBLE = 2, 6
MAX_NAME = 63  # MATLAB's namelengthmax
MAX_ELEMENT = 2**32 - 1  # an element's byte count is 32 bits


def write_mat(result: Result, path: Path) -> Path:
    """Write `result` to `path` (whole or not at all: under a temporary name, then renamed)."""
    path = Path(path)
    columns: dict[str, dict[str, np.ndarray]] = {}
    for k, name in enumerate(result.columns):
        component, _, variable = name.partition(".")
        columns.setdefault(component, {})[variable] = result.values[:, k]
    components = {component: _fields(path, component, fields) for component, fields in columns.items()}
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


def _fields(path: Path, component: str, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A component's struct fields: its columns with each whole array as one field (`_arrays`),
    each named as MATLAB can hold it (`matlab_field`); two of one field name are refused."""
    fields: dict[str, np.ndarray] = {}
    for variable, values in _arrays(columns).items():
        field = matlab_field(variable)
        if field in fields:
            raise OutputError(
                path,
                f"{component}.{variable} and another output of {component} are both "
                f"{component}.{field} in MATLAB",
            )
        fields[field] = values
    return fields


_ELEMENT = re.compile(r"(?P<array>.+)\[(?P<index>[1-9][0-9]*(?:,[1-9][0-9]*)*)\]")


def _arrays(fields: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The fields with the columns of each whole array (`y[1]`, `y[2]`, ... or `A[1,1]`, `A[1,2]`,
    ... in row-major order, every dimension above 1) as one field `y` of rows x dimensions."""
    grouped: dict[str, list[tuple[str, tuple[int, ...]]]] = {}
    for name in fields:
        match = _ELEMENT.fullmatch(name)
        if match:
            index = tuple(int(i) - 1 for i in match["index"].split(","))
            grouped.setdefault(match["array"], []).append((name, index))
    arrays = {}
    for array, elements in grouped.items():
        shape = tuple(max(index[d] for _, index in elements) + 1 for d in range(len(elements[0][1])))
        if array in fields or min(shape) < 2 or [i for _, i in elements] != list(np.ndindex(*shape)):
            continue
        arrays[elements[0][0]] = (array, shape, [name for name, _ in elements])
    out: dict[str, np.ndarray] = {}
    skipped: set[str] = set()
    for name, values in fields.items():
        if name in skipped:
            continue
        if name in arrays:
            array, shape, names = arrays[name]
            out[array] = np.stack([fields[n] for n in names], axis=1).reshape((len(values), *shape))
            skipped.update(names)
        else:
            out[name] = values
    return out


def read_mat(path: Path) -> Result:
    """Read back a file written by `write_mat` (for tests and users in Python)."""
    import scipy.io

    data = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    time = np.atleast_1d(data["time"])
    columns, values = [], []
    for component in sorted(k for k in data if not k.startswith("__") and k != "time"):
        fields = data[component]
        for variable in fields._fieldnames:
            value = np.atleast_1d(getattr(fields, variable))
            if value.ndim == 1 and len(value) == len(time):
                columns.append(f"{component}.{variable}")
                values.append(value)
                continue
            value = value.reshape((len(time), *(value.shape[1:] if len(time) > 1 else value.shape)))
            for index in np.ndindex(*value.shape[1:]):
                columns.append(f"{component}.{element_name(variable, index)}")
                values.append(value[(slice(None),) + tuple(index)])
    return Result(time, tuple(columns), np.column_stack(values))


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


def _matrix(name: bytes, mx_class: int, dims: tuple[int, ...], body: bytes) -> bytes:
    head = (
        _element(MI_UINT32, struct.pack("<II", mx_class, 0))
        + _element(MI_INT32, struct.pack(f"<{len(dims)}i", *dims))
        + _element(MI_INT8, name)
    )
    return struct.pack("<II", MI_MATRIX, len(head) + len(body)) + head + body


def _column(name: bytes, values: np.ndarray) -> bytes:
    """A column of doubles, or an array of them (rows x dimensions, stored column-major)."""
    data = np.asarray(values, dtype="<f8").tobytes(order="F")
    dims = (len(values), 1) if values.ndim == 1 else values.shape
    return _matrix(name, MX_DOUBLE, dims, _element(MI_DOUBLE, data))


def _struct(name: bytes, fields: dict[str, np.ndarray]) -> bytes:
    width = max(map(len, fields)) + 1
    names = b"".join(field.encode("ascii").ljust(width, b"\0") for field in fields)
    body = [_element(MI_INT32, struct.pack("<i", width)), _element(MI_INT8, names)]
    body += [_column(b"", values) for values in fields.values()]
    return _matrix(name, MX_STRUCT, (1, 1), b"".join(body))
