"""FMI 3.0 array variables (issue 25): connected, recorded one column per element, refused where partial.

CArray3 (tests/corpus/carray.c, built with gcc) has a fixed-size input u[2] and outputs y[2] = K u
(K a 2x2 parameter), z[N] (N a structural parameter, 3), a matrix M[2,3] and an Int32 vector n[2].
Alone, every element column equals fmpy's run of it; A.y -> B.u element by element gives
B.y = K K u; the CSV, the MAT file and the in-memory Result hold the same columns.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import fmpy
import numpy as np
import pandas as pd
import pytest
import scipy.io
from corpus.carray import build_carray
from corpus.cases import NS
from corpus.toys import HAVE_GCC
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs.mat_file import read_mat

pytestmark = pytest.mark.skipif(not HAVE_GCC, reason="CArray3 is compiled with gcc")

H, STOP = 0.1, 1.0
K = np.array([[1.0, 2.0], [3.0, 4.0]])
U = np.array([1.0, 2.0])


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("arrays") / "fmus"
    folder.mkdir()
    build_carray(folder)
    return folder


def real(name: str, kind: str) -> str:
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>'


def _connectors(inner: str) -> str:
    return f"<ssd:Connectors>{inner}</ssd:Connectors>" if inner else ""


def system(root: Path, fmus: Path, wired: tuple[int, ...] = (), binding: str = "") -> Path:
    """A and B (CArray3 both); A.y[i] -> B.u[i] for each i in `wired`; `binding` inline for A."""
    shutil.copytree(fmus, root / "fmus", dirs_exist_ok=True)
    connectors_a = _connectors("".join(real(f"y[{i}]", "output") for i in wired))
    connectors_b = _connectors("".join(real(f"u[{i}]", "input") for i in wired))
    wires = "".join(
        f'<ssd:Connection startElement="A" startConnector="y[{i}]" endElement="B" endConnector="u[{i}]"/>'
        for i in wired
    )
    bindings = (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        f'<ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>{binding}</ssv:Parameters>'
        "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
        if binding
        else ""
    )
    folder = root / "sys"
    folder.mkdir(exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="1.0" name="a">'
        '<ssd:System name="a"><ssd:Elements>'
        f'<ssd:Component name="A" source="../fmus/CArray3.fmu">{connectors_a}'
        f"{bindings}</ssd:Component>"
        f'<ssd:Component name="B" source="../fmus/CArray3.fmu">{connectors_b}'
        "</ssd:Component></ssd:Elements>"
        f"{f'<ssd:Connections>{wires}</ssd:Connections>' if wires else ''}</ssd:System>"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/></ssd:SystemStructureDescription>'
    )
    return folder


ELEMENTS = ["y[1]", "y[2]", "z[1]", "z[2]", "z[3]"] + [f"M[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]


def test_every_element_is_a_column_equal_to_fmpys_run(tmp_path, fmus):
    result = run_scenario(
        ScenarioSpec(system(tmp_path, fmus), step_size=H, outputs=Outputs(False, False, False, False))
    )
    frame = result.result.to_pandas().reset_index()
    # Real outputs first (y, z, M: row-major, 1-based), then the Integers (n), for A then B
    assert list(frame.columns) == ["time"] + [f"{c}.{e}" for c in "AB" for e in ELEMENTS] + [
        f"{c}.n[{i}]" for c in "AB" for i in (1, 2)
    ]
    theirs = fmpy.simulate_fmu(str(fmus / "CArray3.fmu"), stop_time=STOP, output_interval=H)
    assert len(frame) == len(theirs) == 11
    for name in ("y", "z", "M", "n"):
        flat = theirs[name].reshape(len(theirs), -1)
        columns = [c for c in frame.columns if c.startswith(f"A.{name}[")]
        np.testing.assert_array_equal(frame[columns].to_numpy(), flat, err_msg=name)


def test_arrays_connected_element_by_element(tmp_path, fmus):
    """B.u = A.y = K u, so B.y = K K u (from the initialisation on: the sweeps route A.y first)."""
    result = run_scenario(
        ScenarioSpec(system(tmp_path, fmus, (1, 2)), step_size=H, outputs=Outputs(False, False, False, False))
    )
    frame = result.result.to_pandas()
    np.testing.assert_array_equal(frame[["A.y[1]", "A.y[2]"]].to_numpy(), np.tile(K @ U, (11, 1)))
    np.testing.assert_array_equal(frame[["B.y[1]", "B.y[2]"]].to_numpy(), np.tile(K @ K @ U, (11, 1)))


def test_an_array_input_connected_in_part_is_refused_by_name(tmp_path, fmus):
    with pytest.raises(ConfigurationError, match=r"B\.u is an array: connect all its 2 elements or none"):
        run_scenario(
            ScenarioSpec(
                system(tmp_path, fmus, (1,)), step_size=H, outputs=Outputs(False, False, False, False)
            )
        )


def test_an_array_bound_in_part_is_refused_by_name(tmp_path, fmus):
    folder = system(
        tmp_path, fmus, binding='<ssv:Parameter name="K[1,1]"><ssv:Real value="7"/></ssv:Parameter>'
    )
    with pytest.raises(
        ConfigurationError, match=r"A\.K is an array: bind all its 4 elements or none \(bound: K\[1,1\]\)"
    ):
        run_scenario(ScenarioSpec(folder, step_size=H, outputs=Outputs(False, False, False, False)))


def test_csv_mat_and_result_hold_the_same_element_columns(tmp_path, fmus):
    out = tmp_path / "out"
    result = run_scenario(
        ScenarioSpec(
            system(tmp_path, fmus, (1, 2)),
            out_dir=out,
            step_size=H,
            outputs=Outputs(True, True, False, False),
        )
    ).result
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == ["time", *result.columns]  # "A.M[1,2]" quoted in the header
    assert '"A.M[1,2]"' in (out / "results.csv").read_text().splitlines()[0]
    np.testing.assert_array_equal(csv.to_numpy()[:, 1:], result.values)
    back = read_mat(out / "results.mat")
    assert sorted(back.columns) == sorted(result.columns)
    for name in result.columns:
        np.testing.assert_array_equal(back[name], result[name], err_msg=name)
    raw = scipy.io.loadmat(out / "results.mat", squeeze_me=True, struct_as_record=False)
    assert raw["A"].M.shape == (11, 2, 3)  # a whole array with every dimension above 1: one field
    np.testing.assert_array_equal(raw["A"].M[:, 1, 2], result["A.M[2,3]"])
    assert raw["A"].z.shape == (11, 3)
