"""Property: whatever is done to an SSD or an SSV, the master answers with our own error or runs.

Hypothesis mutates the corpus's good system: attribute values (names, numbers, NaN, huge,
empty, unicode, line breaks), attributes and elements removed, duplicated, renamed or moved, the
document re-encoded (with a matching or a lying declaration), truncated, or its bytes flipped.
Each mutant goes through what a user meets: reading, XSD, validation and the run plan
(`VtolCosimError` or nothing, never another exception), `vtol-cosim validate` and, for fewer
examples, `vtol-cosim run` (an exit code of ours and at most one line on stderr, no traceback).
Runs are bounded (max_examples, a deadline) and derandomized, so CI sees the same examples.
"""

from __future__ import annotations

import contextlib
import copy
import io
import shutil
import zipfile
from datetime import timedelta
from pathlib import Path

import pytest
from corpus.cases import BASE_SSD, BASE_SSV, FMUS
from corpus.fixtures import error_fmu_dir, toy_fmu_dir  # noqa: F401 (fixtures)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT, EXIT_RUN_FAILED, VtolCosimError
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system
from vtol_cosim.ssp.schema import require_schema_valid

SETTINGS = {
    "derandomize": True,
    "database": None,
    "deadline": timedelta(seconds=10),  # one example takes ~10-100 ms here; CI on 2 cores is slower
    "suppress_health_check": [HealthCheck.too_slow],
}

NAMES = ["G", "I", "F", "u", "y", "x", "k", "x0", "mode", "seed", "Gain.fmu", "I.ssv", "../I.ssv", "input"]
NAMES += ["output", "parameter", "inout", "true", "false", "m", "m/s", "s", "1", "", " ", "G.u", "a\nb"]
ATTRIBUTES = ["name", "source", "kind", "unit", "value", "startElement", "startConnector", "endElement"]
ATTRIBUTES += ["endConnector", "factor", "offset", "stopTime", "startTime", "baseStepSize", "prefix"]
ATTRIBUTES += ["suppressUnitConversion", "type", "version"]
TAGS = ["Component", "Connector", "Connection", "Real", "Integer", "Boolean", "String", "Parameter"]
TAGS += ["ParameterBinding", "ParameterValues", "ParameterSet", "System", "Elements", "Unit", "Bogus"]

text_values = st.text(st.characters(codec="utf-8", exclude_categories=["Cs", "Cc"]), max_size=12)
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(2**40), 2**40).map(str),
    st.sampled_from(["1e309", "-0", "0x10", "1_0", " 2 ", "INF", "NaN", "1e-320"]),
)
values = st.one_of(st.sampled_from(NAMES), numbers, text_values)


@st.composite
def mutations(draw, count: int):
    """A list of tree operations, each naming elements by their index in document order."""
    operation = st.one_of(
        st.tuples(st.just("change"), st.integers(0, count - 1), st.integers(0, 8), values),
        st.tuples(st.just("change"), st.integers(0, count - 1), st.integers(0, 8), values),
        st.tuples(st.just("set"), st.integers(0, count - 1), st.sampled_from(ATTRIBUTES), values),
        st.tuples(st.just("drop-attribute"), st.integers(0, count - 1), st.integers(0, 8)),
        st.tuples(st.just("remove"), st.integers(1, count - 1)),
        st.tuples(st.just("duplicate"), st.integers(1, count - 1)),
        st.tuples(st.just("rename"), st.integers(0, count - 1), st.sampled_from(TAGS)),
        st.tuples(st.just("move"), st.integers(1, count - 1), st.integers(0, count - 1)),
    )
    return draw(st.lists(operation, min_size=1, max_size=3))


def mutate(text: str, operations) -> etree._Element:
    root = etree.fromstring(text.encode())
    for operation in operations:
        elements = list(root.iter(etree.Element))
        kind, index, *args = operation
        element = elements[index % len(elements)]
        if kind == "change" and element.attrib:  # a new value for an attribute the element has
            element.set(sorted(element.attrib)[args[0] % len(element.attrib)], args[1])
        elif kind == "set":
            element.set(args[0], args[1])
        elif kind == "drop-attribute" and element.attrib:
            del element.attrib[sorted(element.attrib)[args[0] % len(element.attrib)]]
        elif kind in ("remove", "duplicate", "move") and element is not root:
            parent = element.getparent()
            if kind == "remove":
                parent.remove(element)
            elif kind == "duplicate":
                element.addnext(copy.deepcopy(element))
            else:
                target = elements[args[0] % len(elements)]
                if element not in target.iterancestors() and target is not element:
                    target.append(element)
        elif kind == "rename":
            element.tag = (
                f"{{{etree.QName(element).namespace}}}{args[0]}"
                if etree.QName(element).namespace
                else args[0]
            )
    return root


@st.composite
def documents(draw, text: str):
    """The bytes of a mutated document: tree operations, an encoding, then optional byte damage."""
    root = mutate(text, draw(mutations(len(list(etree.fromstring(text.encode()).iter())))))
    encoding = draw(st.sampled_from(["UTF-8"] * 4 + ["UTF-16", "ISO-8859-1", "lie"]))
    if encoding == "lie":  # UTF-8 bytes under a declaration that says otherwise
        data = etree.tostring(root, encoding="UTF-8", xml_declaration=False)
        data = b'<?xml version="1.0" encoding="UTF-16"?>\n' + data
    else:
        try:
            data = etree.tostring(root, encoding=encoding, xml_declaration=True)
        except (UnicodeEncodeError, ValueError):
            data = etree.tostring(root, encoding="UTF-8", xml_declaration=True)
    damage = draw(st.sampled_from(["none"] * 4 + ["truncate", "flip", "insert"]))
    if damage == "truncate":
        data = data[: draw(st.integers(0, len(data)))]
    elif damage == "flip":
        at = draw(st.integers(0, max(0, len(data) - 1)))
        data = data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1 :]
    elif damage == "insert":
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    return data


systems = st.one_of(
    st.tuples(documents(BASE_SSD), st.just(BASE_SSV.encode())),
    st.tuples(st.just(BASE_SSD.encode()), documents(BASE_SSV)),
    st.tuples(documents(BASE_SSD), documents(BASE_SSV)),
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory, error_fmu_dir) -> Path:  # noqa: F811
    """One system folder with the toy FMUs; each example overwrites its SSD and SSV."""
    folder = tmp_path_factory.mktemp("mutants")
    for fmu in FMUS:
        shutil.copy(error_fmu_dir / f"{fmu}.fmu", folder / f"{fmu}.fmu")
    return folder


def write(folder: Path, ssd: bytes, ssv: bytes) -> None:
    (folder / "SystemStructure.ssd").write_bytes(ssd)
    (folder / "I.ssv").write_bytes(ssv)


def cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code
    return code, err.getvalue()


def test_the_unmutated_system_is_valid(folder):
    """The control: without mutation the property holds trivially (no error at all)."""
    write(folder, BASE_SSD.encode(), BASE_SSV.encode())
    with open_system(folder) as system:
        require_schema_valid(system)
        make_plan(system)


@pytest.mark.slow
@settings(max_examples=250, **SETTINGS)
@given(system=systems)
def test_a_mutated_system_is_read_or_refused_with_our_error(folder, system):
    write(folder, *system)
    try:
        with open_system(folder) as read:
            require_schema_valid(read)
            make_plan(read)
    except VtolCosimError as error:
        assert str(error) and "\n" not in str(error)


@pytest.mark.slow
@settings(max_examples=60, **SETTINGS)
@given(system=systems)
def test_validate_answers_a_mutated_system_with_an_exit_code_of_ours(folder, system):
    write(folder, *system)
    code, err = cli(["validate", str(folder)])
    assert code in (0, EXIT_BAD_INPUT), err
    assert len(err.strip().splitlines()) <= 1 and "Traceback" not in err and "internal error" not in err, err


@pytest.mark.slow
@settings(max_examples=60, **SETTINGS)
@given(system=systems)
def test_run_answers_a_mutated_system_with_one_line_or_runs(folder, system, tmp_path_factory):
    """--stop and --step bound the run whatever the mutant's DefaultExperiment says."""
    write(folder, *system)
    out = tmp_path_factory.getbasetemp() / "mutant-out"
    code, err = cli(["run", str(folder), "--out", str(out), "--stop", "0.3", "--step", "0.1"])
    assert code in (0, EXIT_RUN_FAILED, EXIT_BAD_INPUT), err
    lines = [line for line in err.strip().splitlines() if not line.startswith(("warning:", "note:"))]
    assert len(lines) == (0 if code == 0 else 1), err
    assert "Traceback" not in err and "internal error" not in err, err


@pytest.fixture(scope="module")
def archive_bytes(folder) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", BASE_SSD)
        zf.writestr("I.ssv", BASE_SSV)
        for fmu in FMUS:
            zf.write(folder / f"{fmu}.fmu", f"{fmu}.fmu")
    return buffer.getvalue()


@settings(max_examples=100, **SETTINGS)
@given(data=st.data())
def test_a_damaged_archive_is_read_or_refused_with_our_error(archive_bytes, tmp_path_factory, data):
    """Flipped, cut or inserted bytes anywhere in an .ssp (headers, directory, compressed data)."""
    damaged = bytearray(archive_bytes)
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(damaged) - 1))
        kind = data.draw(st.sampled_from(["flip", "cut", "insert"]))
        if kind == "flip":
            damaged[at] = data.draw(st.integers(0, 255))
        elif kind == "cut":
            del damaged[at : at + data.draw(st.integers(1, 64))]
        else:
            damaged[at:at] = data.draw(st.binary(min_size=1, max_size=8))
    path = tmp_path_factory.getbasetemp() / "damaged.ssp"
    path.write_bytes(bytes(damaged))
    try:
        with open_system(path) as read:
            require_schema_valid(read)
            make_plan(read)
    except VtolCosimError as error:
        assert str(error) and "\n" not in str(error)
