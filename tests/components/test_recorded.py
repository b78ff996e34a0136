"""A replacement under the contract's names and units: run, paper and campaign find its results,
and --set and --seed reach its parameters by the contract's names.

The twin (swap_fmus/twin_trajectory.py) is our Trajectory calling z_ref `height` in cm and psi_ref
`heading` in deg, with an extra output and an extra input: flown through --replace-map, its
results, the summary, the plots and a campaign's rows must be ours (to rounding of the unit
conversions), under our names.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from corpus.toys import HAVE_GCC
from swap_fmus.broken import HERE, build_script
from swap_fmus.ccontroller import build_ccontroller
from swap_fmus.edited import edited_fmu
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.components.archive import write_swapped_archive
from vtol_cosim.components.options import replacements_of
from vtol_cosim.components.swap import ContractMismatch, replace_components
from vtol_cosim.kit.report import run_kit
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

MAP = ["--replace-map", "z_ref=height", "--replace-map", "psi_ref=heading"]
ROUNDING = 1e-12  # m, rad: cm and deg converted twice (on the way in and as recorded)


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_script(HERE / "twin_trajectory.py", tmp_path_factory.mktemp("twin"))


def test_the_twin_passes_the_trajectorys_kit_under_its_names_map(twin: Path) -> None:
    (replacement,) = replacements_of([f"Trajectory={twin}"], ["z_ref=height", "psi_ref=heading"])
    report = run_kit(replacement)
    assert report.passed and not report.contract, report.text()
    assert not run_kit(replacements_of([f"Trajectory={twin}"], [])[0]).passed  # without it: no z_ref


def test_run_records_the_twin_under_the_contracts_names_and_units(twin: Path, tmp_path: Path) -> None:
    common = ["run", "simultaneous", "--stop", "40", "--processes", "1"]
    assert main([*common, "--out", str(tmp_path / "ours")]) == 0
    assert main([*common, "--out", str(tmp_path / "twin"), "--replace", f"Trajectory={twin}", *MAP]) == 0
    ours, theirs = (pd.read_csv(tmp_path / d / "results.csv") for d in ("ours", "twin"))
    assert list(theirs.columns) == [*ours.columns[:9], "Trajectory.speed_ref", *ours.columns[9:]]
    for name in ours.columns:
        np.testing.assert_allclose(theirs[name], ours[name], rtol=0, atol=ROUNDING, err_msg=name)
    assert np.ptp(theirs["Trajectory.z_ref"]) > 10.0  # m, not cm: the climb
    summary, reference = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("twin", "ours"))
    assert summary["tracking_rmse"] == pytest.approx(reference["tracking_rmse"], abs=ROUNDING)
    assert {p.name for p in (tmp_path / "twin").glob("*.png")} == {
        p.name for p in (tmp_path / "ours").glob("*.png")
    }


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_GCC, reason="needs gcc")
def test_paper_with_the_twin_and_the_controller_in_degrees_summarises_as_ours(
    twin: Path, tmp_path: Path
) -> None:
    """Two replacements, neither under our names and units: the paper's summaries and comparison."""
    degrees = build_ccontroller(tmp_path, degrees=True)
    assert main(["paper", "--out", str(tmp_path / "ours"), "--processes", "1"]) == 0
    replaced = ["--replace", f"Trajectory={twin}", "--replace", f"Controller={degrees}"]
    maps = ["--replace-map", "Trajectory.z_ref=height", "--replace-map", "Trajectory.psi_ref=heading"]
    assert main(["paper", "--out", str(tmp_path / "theirs"), "--processes", "1", *replaced, *maps]) == 0
    for scenario in ("simultaneous", "staggered"):
        ours, theirs = (
            json.loads((tmp_path / d / scenario / "summary.json").read_text()) for d in ("ours", "theirs")
        )
        assert len(theirs["releases"]) == len(ours["releases"]) == 2 - (scenario == "simultaneous")
        for mine, other in zip(ours["releases"], theirs["releases"]):
            assert other["excursion"] == pytest.approx(mine["excursion"], abs=1e-9)
        assert theirs["tracking_rmse"] == pytest.approx(ours["tracking_rmse"], abs=1e-9)
        assert {p.name for p in (tmp_path / "theirs" / scenario).glob("*.png")} == {
            p.name for p in (tmp_path / "ours" / scenario).glob("*.png")
        }


def test_a_campaign_rows_the_twin_as_ours(twin: Path, tmp_path: Path) -> None:
    common = ["campaign", "simultaneous", "--runs", "1", "--stop", "40", "--workers", "1"]
    assert main([*common, "--out", str(tmp_path / "ours")]) == 0
    assert main([*common, "--out", str(tmp_path / "twin"), "--replace", f"Trajectory={twin}", *MAP]) == 0
    ours, theirs = (pq.read_table(tmp_path / d / "runs.parquet").to_pandas() for d in ("ours", "twin"))
    assert list(theirs["status"]) == ["ok"]
    for column in ("tracking_rmse", "altitude_rmse", "peak_roll", "peak_yaw_error"):
        assert theirs[column][0] == pytest.approx(ours[column][0], abs=ROUNDING), column


def test_the_swapped_archive_converts_on_its_connections_for_libcosim_and_keeps_the_names(
    twin: Path, scenario_archive: Callable[[str], Path], tmp_path: Path
) -> None:
    """libcosim converts no units: the archive's connectors are the twin's own (cm, deg) and its
    connections carry the conversions as ssc:LinearTransformation, which libcosim applies; our
    master reads the same maps and records the contract's names."""
    from vtol_cosim.interop import run_with_libcosim

    (replacement,) = replacements_of([f"Trajectory={twin}"], ["z_ref=height", "psi_ref=heading"])
    archive = write_swapped_archive(scenario_archive("calm"), (replacement,), tmp_path / "twin.ssp")
    with zipfile.ZipFile(archive) as zf:
        ssd = zf.read("SystemStructure.ssd").decode()
    assert '<vc:Name variable="height" name="z_ref" unit="m"/>' in ssd
    assert '<ssc:LinearTransformation factor="0.01" offset="0.0"/>' in ssd
    assert main(["validate", str(archive)]) == 0
    with open_system(archive) as packed, open_system(scenario_archive("calm")) as ours:
        plans = make_plan(packed), make_plan(replace_components(ours, (replacement,)))
        factors = [
            [r.factor.tolist() for r in plan.routes[plan.index("Controller")].values()] for plan in plans
        ]
        assert factors[0] == factors[1]  # the Controller's inputs: cm and deg converted alike
    theirs = run_scenario(ScenarioSpec(archive, stop_time=20.0, processes=1)).result
    ours_result = run_scenario(ScenarioSpec(scenario_archive("calm"), stop_time=20.0, processes=1)).result
    assert theirs is not None and ours_result is not None
    np.testing.assert_allclose(
        theirs["Trajectory.z_ref"], ours_result["Trajectory.z_ref"], rtol=0, atol=ROUNDING
    )
    frame = run_with_libcosim(archive, None, 20.0, variables=["Plant.z", "Plant.psi"])
    np.testing.assert_allclose(frame["Plant.z"].to_numpy(), ours_result["Plant.z"], rtol=0, atol=1e-9)
    assert frame["Plant.z"].iloc[-1] == pytest.approx(10.0, abs=0.2)  # m: took off to 10 m, not 10 cm


def test_an_own_output_under_a_name_the_contract_gives_another_is_refused(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    """rotor1 stands for the contract's omega1, and the FMU calls its phi_setpoint omega1: recorded,
    the two would be one column."""
    clash = edited_fmu(
        fmu_path("Controller"), tmp_path / "Clash.fmu", renames={"omega1": "rotor1", "phi_setpoint": "omega1"}
    )
    with pytest.raises(
        ContractMismatch, match="Clash.fmu's own output omega1 would be recorded as Controller.omega1"
    ):
        run_scenario(
            ScenarioSpec(
                scenario_archive("calm"), stop_time=1.0, replace={"Controller": (clash, {"omega1": "rotor1"})}
            )
        )


def test_contract_names_naming_no_variable_are_a_located_error(
    scenario_archive: Callable[[str], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "calm"
    with zipfile.ZipFile(scenario_archive("calm")) as zf:
        zf.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    record = (
        '<ssc:Annotation type="org.vtol-cosim"><vc:ContractNames><vc:Name variable="nope" name="z_ref"/>'
        "</vc:ContractNames></ssc:Annotation>"
    )
    text = ssd.read_text(encoding="utf-8")
    start = text.index('<ssd:Component name="Trajectory"')
    end = text.index("</ssd:Annotations>", start)  # the component's, beside its vc:StepCost
    assert end < text.index("</ssd:Component>", start)
    ssd.write_text(text[:end] + record + text[end:], encoding="utf-8")
    assert main(["validate", str(folder)]) == 2
    assert "vc:ContractNames: Trajectory.fmu has no variable nope" in capsys.readouterr().out


def test_set_and_seed_reach_renamed_parameters_by_the_contracts_names(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    """Our Wind calling its seed rng_seed flies --seed as ours; our Controller declaring
    mass_nominal in g is given --set Controller.mass_nominal in kg, the contract's unit."""
    wind = edited_fmu(fmu_path("Wind"), tmp_path / "Wind.fmu", renames={"seed": "rng_seed"})
    swapped = {"Wind": (wind, {"seed": "rng_seed"})}
    theirs, ours = (
        run_scenario(
            ScenarioSpec(scenario_archive("calm"), stop_time=2.0, processes=1, seed=5, replace=r)
        ).result
        for r in (swapped, {})
    )
    assert theirs is not None and ours is not None
    np.testing.assert_array_equal(theirs["Wind.wind_x"], ours["Wind.wind_x"])
    grams = '<Unit name="g"><BaseUnit kg="1" factor="0.001"/></Unit>'
    controller = edited_fmu(
        fmu_path("Controller"), tmp_path / "G.fmu", units={"mass_nominal": "g"}, unit_definitions=grams
    )
    with open_system(scenario_archive("calm")) as system:
        plan = make_plan(
            replace_components(system, {"Controller": controller}),
            (Override("Controller", "mass_nominal", 40.0),),
        )
    values = dict(plan.components[plan.index("Controller")].parameters)
    assert values["mass_nominal"] == pytest.approx(40000.0, rel=1e-15)


def test_a_plant_calling_z_altitude_is_summarised_as_ours(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    """The flight summary reads Plant.z: it finds it under the contract's name, the same numbers."""
    plant = edited_fmu(fmu_path("Plant"), tmp_path / "Plant.fmu", renames={"z": "altitude", "phi": "roll"})
    spec = ScenarioSpec(scenario_archive("staggered"), stop_time=5.0, processes=1)
    ours = run_scenario(spec)
    theirs = run_scenario(
        dataclasses.replace(spec, replace={"Plant": (plant, {"z": "altitude", "phi": "roll"})})
    )
    assert theirs.summary is not None and ours.summary is not None
    timings = {"wall_time": 0.0, "real_time_factor": 0.0}
    assert dataclasses.replace(theirs.summary, **timings) == dataclasses.replace(ours.summary, **timings)
    assert theirs.result is not None and ours.result is not None
    assert theirs.result.columns == ours.result.columns
    np.testing.assert_array_equal(theirs.result.values, ours.result.values)


def test_a_campaign_varies_and_seeds_a_renamed_wind_by_the_contracts_names(
    fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    wind = edited_fmu(fmu_path("Wind"), tmp_path / "Wind.fmu", renames={"W20": "gust20", "seed": "rng"})
    common = ["campaign", "calm", "--runs", "1", "--stop", "5", "--workers", "1", "--vary", "Wind.W20=0,15"]
    renamed = ["--replace", f"Wind={wind}", "--replace-map", "W20=gust20", "--replace-map", "seed=rng"]
    assert main([*common, "--out", str(tmp_path / "ours")]) == 0
    assert main([*common, "--out", str(tmp_path / "theirs"), *renamed]) == 0
    ours, theirs = (
        pq.read_table(tmp_path / d / "runs.parquet").to_pandas().sort_values("Wind.W20")
        for d in ("ours", "theirs")
    )
    assert list(theirs["status"]) == ["ok", "ok"]
    np.testing.assert_array_equal(theirs["tracking_rmse"], ours["tracking_rmse"])
    assert theirs["tracking_rmse"].nunique() == 2  # the two gust levels flown apart


def test_a_branching_campaign_flies_a_replacement_without_state_from_0(twin: Path, tmp_path: Path) -> None:
    """The twin cannot save its state (pythonfmu's default): --branch flies each flight whole, the
    same rows as our branching campaign's."""
    common = ["campaign", "staggered", "--runs", "1", "--stop", "50", "--workers", "1", "--branch"]
    common += ["--vary", "PayloadRelease.t_release_left=40,45"]
    assert main([*common, "--out", str(tmp_path / "ours")]) == 0
    assert main([*common, "--out", str(tmp_path / "twin"), "--replace", f"Trajectory={twin}", *MAP]) == 0
    ours, theirs = (
        pq.read_table(tmp_path / d / "runs.parquet").to_pandas().sort_values("PayloadRelease.t_release_left")
        for d in ("ours", "twin")
    )
    assert list(theirs["status"]) == ["ok", "ok"]
    np.testing.assert_allclose(
        theirs["release1_excursion"], ours["release1_excursion"], rtol=0, atol=ROUNDING
    )


def test_the_archive_defines_the_units_its_connectors_name_now() -> None:
    """In the SSD's ssd:Units, which follows ssd:System (or ssd:Enumerations) where it had none."""
    from lxml import etree
    from vtol_cosim.components.archive import _define_units
    from vtol_cosim.ssp.reader import NAMESPACES, Unit

    ssd, ssc = NAMESPACES["ssd"], NAMESPACES["ssc"]
    root = etree.fromstring(
        f'<ssd:SystemStructureDescription xmlns:ssd="{ssd}" xmlns:ssc="{ssc}"><ssd:System name="s"/>'
        "<ssd:Enumerations/><ssd:DefaultExperiment/></ssd:SystemStructureDescription>"
    )
    cm = Unit("cm", (0, 1, 0, 0, 0, 0, 0, 0), 0.01, 0.0)
    _define_units(root, [cm, cm])
    assert [etree.QName(e).localname for e in root] == [
        "System",
        "Enumerations",
        "Units",
        "DefaultExperiment",
    ]
    (unit,) = root.find("ssd:Units", NAMESPACES)
    assert unit.get("name") == "cm" and unit[0].attrib == {"m": "1", "factor": "0.01", "offset": "0.0"}
