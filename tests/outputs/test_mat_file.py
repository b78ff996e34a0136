"""results.mat as our own writer makes it (outputs/mat_file.py): byte for byte what scipy.io.savemat
writes for the same variables after the 128-byte header, read back by scipy with every value, the
same bytes for the same flight, and names MATLAB cannot hold refused in one line."""

from __future__ import annotations

import io

import numpy as np
import pytest
import scipy.io
from vtol_cosim.errors import OutputError
from vtol_cosim.outputs.mat_file import read_mat, write_mat
from vtol_cosim.outputs.recorders import Result

HEADER = 128


def _result(rows: int, columns: tuple[str, ...], seed: int = 0) -> Result:
    rng = np.random.default_rng(seed)
    values = rng.standard_normal((rows, len(columns)))
    values[0, 0] = np.nan  # NaN, infinities and signed zeros pass as bits
    values[-1, -1] = -np.inf
    values[rows // 2, 0] = -0.0
    return Result(np.arange(rows) * 0.01, columns, values)


def _scipy_bytes(result: Result) -> bytes:
    """What scipy.io.savemat writes for the dict results.mat holds (the reference)."""
    components: dict[str, dict[str, np.ndarray]] = {}
    for k, name in enumerate(result.columns):
        component, _, variable = name.partition(".")
        components.setdefault(component, {})[variable] = result.values[:, k].reshape(-1, 1)
    stream = io.BytesIO()
    scipy.io.savemat(
        stream,
        {"time": result.time.reshape(-1, 1), **components},
        long_field_names=True,
        do_compression=False,
    )
    return stream.getvalue()


COLUMNS = {
    "a flight's": (
        "Plant.x",
        "Plant.z",
        "Plant.phi",
        "Wind.wind_x",
        "PayloadRelease.Ixx",
        "Trajectory.z_ref",
    ),
    "one field of one letter (small elements)": ("P.x",),
    "names of every length near the 8-byte padding": tuple(f"C.{'v' * n}" for n in range(1, 18)),
    "63 characters, MATLAB's longest": ("Comp.field_with_a_long_name_" + "x" * 35, "Comp.y"),
    "a Latin-1 component name": ("Böe.u", "Böe.v"),
}


@pytest.mark.parametrize("rows", [1, 3, 101])
@pytest.mark.parametrize("columns", COLUMNS.values(), ids=COLUMNS.keys())
def test_the_bytes_after_the_header_are_savemats(tmp_path, rows, columns):
    result = _result(rows, columns)
    ours = write_mat(result, tmp_path / "results.mat").read_bytes()
    reference = _scipy_bytes(result)
    assert len(ours) == len(reference)
    assert ours[HEADER - 4 :] == reference[HEADER - 4 :]  # version, byte order and every element
    assert ours[:116].startswith(b"MATLAB 5.0 MAT-file")


def test_scipy_reads_back_every_value_bit_for_bit(tmp_path):
    result = _result(257, COLUMNS["a flight's"], seed=3)
    back = read_mat(write_mat(result, tmp_path / "results.mat"))
    assert back.time.tobytes() == result.time.tobytes()
    for k, column in enumerate(result.columns):
        assert back[column].tobytes() == result.values[:, k].tobytes(), column


def test_the_same_flight_gives_the_same_bytes(tmp_path):
    """No date in the header (savemat writes one): same inputs, same bytes out."""
    result = _result(50, COLUMNS["a flight's"])
    first = write_mat(result, tmp_path / "first.mat").read_bytes()
    assert write_mat(result, tmp_path / "second.mat").read_bytes() == first


@pytest.mark.parametrize(
    ("column", "says"),
    [
        ("Plant.1st", "Plant.1st cannot be a MATLAB struct field"),
        ("Plant._hidden", "Plant._hidden cannot be a MATLAB struct field"),
        ("Plant." + "x" * 64, "cannot be a MATLAB struct field (ASCII, 1-63 characters"),
        ("Plant.wärme", "Plant.wärme cannot be a MATLAB struct field"),
        ("time.x", "component 'time' cannot be a MATLAB variable"),
        ("_P.x", "component '_P' cannot be a MATLAB variable"),
        ("Ωmega.x", "component 'Ωmega' cannot be a MATLAB variable"),
    ],
)
def test_a_name_matlab_cannot_hold_is_refused_in_one_line_and_nothing_is_left(tmp_path, column, says):
    """savemat fails on some of these with a ValueError and drops others with a warning; a run
    reports an OutputError instead (its other files are written) and leaves no partial file."""
    result = _result(4, ("Plant.x", column))
    with pytest.raises(OutputError, match="^" + str(tmp_path / "results.mat").replace(".", r"\.")) as raised:
        write_mat(result, tmp_path / "results.mat")
    assert says in str(raised.value) and "\n" not in str(raised.value)
    assert list(tmp_path.iterdir()) == []
