"""End to end with a controller that is not ours: the cascaded PID in C (swap_fmus/ccontroller.c),
built by gcc as an FMI 2.0 FMU (and as FMI 1.0), passes the Controller's kit, flies the paper's
flights and a campaign in our Controller's place within 1 um of ours (measured: identical), and
its swapped .ssp runs on libcosim."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from corpus.toys import HAVE_GCC
from swap_fmus.ccontroller import build_ccontroller
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.components.archive import write_swapped_archive
from vtol_cosim.components.swap import Replacement
from vtol_cosim.kit.report import run_kit

pytestmark = pytest.mark.skipif(not HAVE_GCC, reason="needs gcc")
TOLERANCE = 1e-6  # m: the paper's excursions, C controller against ours (measured: identical)


@pytest.fixture(scope="module")
def ccontroller(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_ccontroller(tmp_path_factory.mktemp("ccontroller"))


@pytest.fixture(scope="module")
def ccontroller1(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_ccontroller(tmp_path_factory.mktemp("ccontroller1"), version=1)


def test_the_c_controller_passes_the_controllers_kit(ccontroller: Path, ccontroller1: Path) -> None:
    for fmu, version in ((ccontroller, "2.0"), (ccontroller1, "1.0")):
        report = run_kit(Replacement("Controller", fmu))
        assert report.passed, report.text()
        assert report.fmi_version == version and len(report.checks) >= 10


def test_without_anti_windup_it_fails_the_anti_windup_test_alone(tmp_path: Path) -> None:
    report = run_kit(Replacement("Controller", build_ccontroller(tmp_path, anti_windup=False)))
    failed = [c for c in report.checks if not c.passed]
    assert [c.name for c in failed] == ["anti-windup: overshoot of the 50 m climb"], report.text()
    assert failed[0].measured > failed[0].bound + 1.0  # m: wound up, it overshoots by more than a metre more


def test_the_c_controller_of_fmi_1_and_2_flies_as_ours(
    ccontroller: Path, ccontroller1: Path, scenario_archive: Callable[[str], Path]
) -> None:
    """The same law in C, the same libm: the first 30 s of the staggered flight are ours to the bit."""

    def fly(**replace) -> dict:
        run = run_scenario(
            ScenarioSpec(scenario_archive("staggered"), stop_time=30.0, processes=1, **replace)
        )
        assert run.result is not None
        return {name: run.result[name] for name in ("Plant.z", "Plant.x", "Plant.phi")}

    ours = fly()
    for fmu in (ccontroller, ccontroller1):
        theirs = fly(replace={"Controller": fmu})
        for name, values in ours.items():
            np.testing.assert_array_equal(theirs[name], values, err_msg=f"{fmu.name} {name}")


@pytest.mark.slow
def test_paper_with_the_c_controller_flies_within_a_micrometre_of_ours(
    ccontroller: Path, tmp_path: Path
) -> None:
    assert main(["paper", "--out", str(tmp_path / "ours"), "--processes", "1"]) == 0
    replaced = ["--replace", f"Controller={ccontroller}"]
    assert main(["paper", "--out", str(tmp_path / "c"), "--processes", "1", *replaced]) == 0
    for scenario in ("simultaneous", "staggered"):
        ours = json.loads((tmp_path / "ours" / scenario / "summary.json").read_text())
        theirs = json.loads((tmp_path / "c" / scenario / "summary.json").read_text())
        for mine, other in zip(ours["releases"], theirs["releases"]):
            assert abs(mine["excursion"] - other["excursion"]) <= TOLERANCE
        assert abs(ours["tracking_rmse"] - theirs["tracking_rmse"]) <= TOLERANCE


@pytest.mark.slow
def test_a_campaign_with_the_c_controller(ccontroller: Path, tmp_path: Path) -> None:
    common = ["campaign", "simultaneous", "--runs", "2", "--stop", "215", "--workers", "1"]
    assert main([*common, "--out", str(tmp_path / "ours")]) == 0
    assert main([*common, "--out", str(tmp_path / "c"), "--replace", f"Controller={ccontroller}"]) == 0
    ours, theirs = (pq.read_table(tmp_path / d / "runs.parquet").to_pandas() for d in ("ours", "c"))
    column = next(c for c in ours.columns if "excursion" in c)
    assert (theirs["status"] == "ok").all() and len(theirs) == 2
    np.testing.assert_allclose(
        np.sort(theirs[column].to_numpy()), np.sort(ours[column].to_numpy()), atol=TOLERANCE
    )


@pytest.mark.slow
def test_the_swapped_archive_runs_on_libcosim_unchanged(
    ccontroller: Path, scenario_archive: Callable[[str], Path], tmp_path: Path
) -> None:
    from vtol_cosim.interop import run_with_libcosim

    archive = write_swapped_archive(
        scenario_archive("staggered"), (Replacement("Controller", ccontroller),), tmp_path / "c.ssp"
    )
    frame = run_with_libcosim(archive, None, 20.0, variables=["Plant.z", "Controller.omega1"])
    ours = run_scenario(ScenarioSpec(archive, stop_time=20.0, processes=1)).result
    assert ours is not None and len(frame) == len(ours.time)
    np.testing.assert_allclose(frame["Plant.z"].to_numpy(), ours["Plant.z"], atol=1e-9)
    assert frame["Plant.z"].iloc[-1] == pytest.approx(10.0, abs=0.2)  # took off (wind on)


def test_a_controller_in_degrees_flies_through_ssp_unit_conversion(
    tmp_path: Path, scenario_archive: Callable[[str], Path]
) -> None:
    """Its attitude angles in deg (BaseUnit rad, factor pi/180): the master converts rad to deg on the
    way in and its setpoints back to rad as they are recorded; the kit binds psi_ref in rad; both
    give our flight (to rounding) and a passing kit."""
    in_degrees = build_ccontroller(tmp_path, degrees=True)
    assert run_kit(Replacement("Controller", in_degrees)).passed

    def fly(**replace):
        run = run_scenario(
            ScenarioSpec(scenario_archive("staggered"), stop_time=30.0, processes=1, **replace)
        )
        assert run.result is not None
        return run.result

    ours, theirs = fly(), fly(replace={"Controller": in_degrees})
    np.testing.assert_allclose(theirs["Plant.z"], ours["Plant.z"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(theirs["Plant.phi"], ours["Plant.phi"], rtol=0, atol=1e-12)
    assert theirs.columns == ours.columns
    np.testing.assert_allclose(  # recorded in the contract's unit, rad, though the FMU's is deg
        theirs["Controller.theta_setpoint"], ours["Controller.theta_setpoint"], rtol=0, atol=1e-12
    )


def test_a_controller_that_ends_the_process_fails_the_kit_naming_it(tmp_path: Path, capsys) -> None:
    """`_exit(0)` in fmi2DoStep from t = 1 s: every bench flies past 1 s, so each ends its process
    without a verdict; check-fmu says so per bench and exits 1 (not the FMU's 0, nor silence)."""
    fmu = build_ccontroller(tmp_path, exits=True)
    assert main(["check-fmu", str(fmu), "--as", "Controller"]) == 1
    out = capsys.readouterr().out
    ended = [line for line in out.splitlines() if "no verdict: the FMU ended the process" in line]
    assert len(ended) == 5 and all("exit code 0" in line for line in ended), out
    assert out.splitlines()[-1].startswith("FAILED: 0 of 5 tests passed"), out
