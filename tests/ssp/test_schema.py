"""XSD validation (SSP 1.0, XSD 1.1 form) of the project's SSD, its .ssv files and the packed archives."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from vtol_cosim.build import fmus as build
from vtol_cosim.ssp.reader import read_ssd
from vtol_cosim.ssp.schema import archive_errors, ssd_errors, ssv_errors, xsd_errors

SSP_DIR = Path(__file__).resolve().parents[2] / "ssp"
SCENARIOS = build.scenario_names()
FIVE = ("Trajectory", "PayloadRelease", "Controller", "Wind", "Plant")


def test_the_system_ssd_is_valid_and_complete():
    assert ssd_errors(SSP_DIR / "SystemStructure.ssd") == []
    system = read_ssd(SSP_DIR / "SystemStructure.ssd")
    assert tuple(c.name for c in system.components) == FIVE
    assert all(c.type_name in ("Real", "Boolean") for comp in system.components for c in comp.connectors)
    assert all(c.unit for comp in system.components for c in comp.connectors if c.type_name == "Real")
    assert system.default_experiment.stop_time == 300.0 and system.default_experiment.step_size == 0.01
    assert system.component("PayloadRelease").event_parameters == ("t_release_right", "t_release_left")
    ends = {c.end for c in system.connections}
    assert len(ends) == len(system.connections)  # one source per input
    assert {
        "Wind.altitude",
        "Wind.airspeed",
        "Plant.wind_x",
        "Plant.omega4",
        "Plant.Iyz",
        "Controller.psi_ref",
    } <= ends


def test_the_scenarios_of_the_study_exist():
    assert {"simultaneous", "staggered", "no-release", "calm"} <= set(SCENARIOS)


@pytest.mark.parametrize(
    "ssv", sorted((SSP_DIR / "scenarios").glob("*/*.ssv")), ids=lambda p: f"{p.parent.name}/{p.name}"
)
def test_every_parameter_set_is_valid(ssv):
    assert ssv_errors(ssv) == []


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_packed_archives_are_valid(tmp_path, toy_fmu_dir, scenario):  # noqa: F811
    """The archive layout and its SSD with the scenario's bindings; the FMUs are placeholders here
    (a toy FMU under each name) because only the XML is checked - the system tests run real ones."""
    for name in FIVE:
        shutil.copy(toy_fmu_dir / "Gain.fmu", tmp_path / f"{name}.fmu")
    archive = build.pack_scenario(scenario, fmu_dir=tmp_path, ssp_dir=tmp_path / "ssp")
    assert archive_errors(archive) == []
    with zipfile.ZipFile(archive) as zf:
        names = zf.namelist()
        ssd = zf.read("SystemStructure.ssd").decode()
    assert names[0] == "SystemStructure.ssd"
    assert {f"resources/{n}.fmu" for n in FIVE} <= set(names)
    for ssv in (SSP_DIR / "scenarios" / scenario).glob("*.ssv"):
        assert f"resources/{ssv.name}" in names and f'source="resources/{ssv.name}"' in ssd
    again = build.pack_scenario(scenario, fmu_dir=tmp_path, ssp_dir=tmp_path / "again")
    assert again.read_bytes() == archive.read_bytes()  # same inputs, same bytes


def test_schema_violations_are_reported_with_their_line(tmp_path):
    text = (SSP_DIR / "SystemStructure.ssd").read_text().replace('kind="input"', 'kind="sideways"', 1)
    (tmp_path / "bad.ssd").write_text(text)
    errors = xsd_errors(tmp_path / "bad.ssd")
    assert errors and "bad.ssd: line" in errors[0]
