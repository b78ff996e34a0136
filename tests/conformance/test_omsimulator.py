"""OMSimulator's LinearTransformation3 system: a root-level binding of an .ssv through an .ssm whose
entries carry linear transformations (OMSimulator's files, tests/conformance/data/omsimulator), with
the values OMSimulator itself prints for it. The FMUs are our toys of the same interface: Gain
(y = k u) for its Modelica.Blocks.Math.Gain, Adder (y = u + 1) for its Add, fed on u1."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pythonfmu.builder import FmuBuilder

from .ssp10 import bindings, component, connection, exit_codes, final, parameters, system, write
from .toy_blocks import BLOCKS, source

DATA = Path(__file__).resolve().parent / "data" / "omsimulator"
BINDING = bindings(
    '<ssd:ParameterBinding source="resources/mappedParameter1.ssv">'
    '<ssd:ParameterMapping source="resources/mappedEntry1.ssm"/></ssd:ParameterBinding>'
)


@pytest.mark.parametrize("version", ["1.0", "2.0"])
def test_linear_transformation3_as_omsimulator_gives_it(tmp_path, toy_fmu_dir, version):
    """version 2.0: the .ssv and .ssm as OMSimulator wrote them (SSP 2.0 keeps SSP 1.0's namespaces),
    validated against the SSP 2.0 schemas; the mapping applied as SSP 1.0 applies it."""
    root = system(
        "default",
        component("Add1", "Adder") + component("Gain1", "Gain"),
        connection("Gain1.y", "Add1.u", attributes=' suppressUnitConversion="true"'),  # toys' units differ
        before=BINDING,
    )
    folder = write(tmp_path, root, toy_fmu_dir)
    (folder / "resources").mkdir()
    for name in ("mappedParameter1.ssv", "mappedEntry1.ssm"):
        text = (DATA / name).read_text(encoding="utf-8")
        (folder / "resources" / name).write_text(text.replace('version="1.0"', f'version="{version}"'))
    # OMSimulator: "default.Gain1.k: 13.0", "default.Gain1.u: 14.0" (2 * 2 + 10, 4 * 2 + 5)
    assert parameters(folder) == {"Gain1.k": 13.0, "Gain1.u": 14.0}
    assert final(folder, "Gain1.y") == 182.0  # OMSimulator: "default.Gain1.y: 182.0"
    assert final(folder, "Add1.y") == 182.0 + 1.0  # OMSimulator: "default.Add1.u1: 182.0"
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.fixture(scope="module")
def blocks(tmp_path_factory) -> Path:
    """AddP.fmu, AddI.fmu, P.fmu: the twins of OMSimulator's addP, addI and P (toy_blocks.py)."""
    folder = tmp_path_factory.mktemp("blocks")
    for name in BLOCKS:
        script = folder / f"{name}.py"
        script.write_text(source(name), encoding="utf-8")
        FmuBuilder.build_FMU(script, dest=folder)
    return folder


@pytest.mark.parametrize("case", ["import_export_parameters1", "import_export_parameters2"])
def test_import_export_parameters_as_the_standard_reads_them(tmp_path, blocks, case):
    """OMSimulator's systems, its files unchanged: root parameter connectors k_cref and T_cref wired
    (startElement="") to addP.k1 and addI.k2, Input_cref to addP.u1. In case 1 one .ssv at the root
    also binds addP.k1 = 10 and addI.k2 = 2 by name; in case 2 the components' own .ssv files do.
    Both: the connections carry 30, 20 and -20 (a connection is the data flow), so addP.y =
    30 x -20 + -1 x 0 = -600 in both."""
    folder = tmp_path / case
    shutil.copytree(DATA / case, folder)
    for name, fmu in (("AddP", "0001_addP"), ("P", "0002_P"), ("AddI", "0003_addI")):
        shutil.copy(blocks / f"{name}.fmu", folder / "resources" / f"{fmu}.fmu")
    assert parameters(folder) == {"addP.k1": 30.0, "addP.k2": -1.0, "addP.u1": -20.0, "addI.k2": 20.0}
    assert final(folder, "addP.y") == -600.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)
