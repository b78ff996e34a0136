"""OMSimulator's LinearTransformation3 system: a root-level binding of an .ssv through an .ssm whose
entries carry linear transformations (OMSimulator's files, tests/conformance/data/omsimulator), with
the values OMSimulator itself prints for it. The FMUs are our toys of the same interface: Gain
(y = k u) for its Modelica.Blocks.Math.Gain, Adder (y = u + 1) for its Add, fed on u1."""

from __future__ import annotations

import shutil
from pathlib import Path

from .ssp10 import bindings, component, connection, exit_codes, final, parameters, system, write

DATA = Path(__file__).resolve().parent / "data" / "omsimulator"
BINDING = bindings(
    '<ssd:ParameterBinding source="resources/mappedParameter1.ssv">'
    '<ssd:ParameterMapping source="resources/mappedEntry1.ssm"/></ssd:ParameterBinding>'
)


def test_linear_transformation3_as_omsimulator_gives_it(tmp_path, toy_fmu_dir):
    root = system(
        "default",
        component("Add1", "Adder") + component("Gain1", "Gain"),
        connection("Gain1.y", "Add1.u", attributes=' suppressUnitConversion="true"'),  # toys' units differ
        before=BINDING,
    )
    folder = write(tmp_path, root, toy_fmu_dir)
    (folder / "resources").mkdir()
    for name in ("mappedParameter1.ssv", "mappedEntry1.ssm"):
        shutil.copy(DATA / name, folder / "resources" / name)
    # OMSimulator: "default.Gain1.k: 13.0", "default.Gain1.u: 14.0" (2 * 2 + 10, 4 * 2 + 5)
    assert parameters(folder) == {"Gain1.k": 13.0, "Gain1.u": 14.0}
    assert final(folder, "Gain1.y") == 182.0  # OMSimulator: "default.Gain1.y: 182.0"
    assert final(folder, "Add1.y") == 182.0 + 1.0  # OMSimulator: "default.Add1.u1: 182.0"
    assert exit_codes(folder, tmp_path / "out") == (0, 0)
