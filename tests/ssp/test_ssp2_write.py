"""SSP 2.0 written (issue 25): archives of FMI 3.0 FMUs are SSP 2.0, those of FMI 2.0 FMUs stay SSP 1.0.

`vtol-cosim build --fmi-version 3` packs with pack_scenario; the archive of the FMI 3.0 FMUs must
validate against the SSP 2.0 schemas, carry the FMUs' own FMI 3.0 types (Float64, Int32) on its
connectors and values, and fly as the FMI 2.0 archive does. The FMI 2.0 archive holds the SSD and
the .ssv files exactly as before (the system SSD with the scenario's bindings, the files' bytes).
"""

from __future__ import annotations

import zipfile

import numpy as np
import pandas as pd
import pytest
from interop.test_fmpy import PROJECT_FMUS
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.build import fmus as build
from vtol_cosim.ssp.reader import NAMESPACES
from vtol_cosim.ssp.schema import archive_errors
from vtol_cosim.ssp.xmlsafe import parse_xml_bytes

SCENARIO = "simultaneous"


@pytest.fixture(scope="module")
def fmi3_archive(fmu3_path, tmp_path_factory):
    fmu3_dir = [fmu3_path(name) for name in PROJECT_FMUS][0].parent
    return build.pack_scenario(SCENARIO, fmu_dir=fmu3_dir, ssp_dir=tmp_path_factory.mktemp("ssp3"))


def entries(archive) -> dict[str, bytes]:
    with zipfile.ZipFile(archive) as zf:
        return {name: zf.read(name) for name in zf.namelist() if not name.endswith(".fmu")}


def test_the_fmi3_archive_is_ssp_2_with_fmi3_types_and_validates(fmi3_archive):
    assert archive_errors(fmi3_archive) == []  # against the SSP 2.0 schemas: its version says 2.0
    files = entries(fmi3_archive)
    ssd = parse_xml_bytes(files["SystemStructure.ssd"], "ssd")
    assert ssd.get("version") == "2.0"
    types = {
        typed.tag.split("}")[1]
        for typed in ssd.iterfind(
            "ssd:System/ssd:Elements/ssd:Component/ssd:Connectors/ssd:Connector/*", NAMESPACES
        )
    }
    assert types == {"Float64", "Boolean"}  # the SSD's ssc:Real are the FMUs' Float64
    ssvs = [parse_xml_bytes(data, name) for name, data in files.items() if name.endswith(".ssv")]
    assert ssvs and all(s.get("version") == "2.0" for s in ssvs)
    values = {
        t.tag.split("}")[1] for s in ssvs for t in s.iterfind("ssv:Parameters/ssv:Parameter/*", NAMESPACES)
    }
    assert values == {"Float64"}


def test_the_fmi2_archive_stays_ssp_1_byte_for_byte(scenario_archive):
    files = entries(scenario_archive(SCENARIO))
    ssd, ssvs, _ = build._scenario_ssd(SCENARIO)
    assert files["SystemStructure.ssd"] == ssd and b'version="1.0"' in ssd
    for ssv in ssvs:
        assert files[f"resources/{ssv.name}"] == ssv.read_bytes()


def test_the_ssp_2_archive_flies_as_the_ssp_1_archive(fmi3_archive, scenario_archive):
    """Two seconds of the flight: every Plant output within 1e-9 of the FMI 2.0 archive's (the
    same models behind FMI 3.0: tests/fmi/test_fmi3_flight.py flies the whole flight, slow)."""
    runs = {}
    for version, archive in (("2", scenario_archive(SCENARIO)), ("3", fmi3_archive)):
        spec = ScenarioSpec(archive, stop_time=2.0, outputs=Outputs(False, False, False, False))
        runs[version] = run_scenario(spec).result.to_pandas()
    plant = [c for c in runs["2"].columns if c.startswith("Plant.")]
    assert len(plant) == 14 and list(runs["3"].columns) == list(runs["2"].columns)
    np.testing.assert_allclose(runs["3"][plant].to_numpy(), runs["2"][plant].to_numpy(), rtol=0, atol=1e-9)
    pd.testing.assert_index_equal(runs["3"].index, runs["2"].index)
