"""The test kit: our five FMUs pass their own kit (FMI 2.0 and 3.0); a broken FMU of each role
fails the test that names its fault; the command's report and exit code."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from swap_fmus.broken import build_broken
from vtol_cosim.cli import main
from vtol_cosim.components.swap import Replacement
from vtol_cosim.kit.report import run_kit
from vtol_cosim.kit.wind import STEP_NOTE

FAST = ("Plant", "Trajectory", "PayloadRelease")
SLOW = ("Controller", "Wind")


def _failed(role: str, fmu: Path) -> list[str]:
    report = run_kit(Replacement(role, fmu))
    assert not report.contract and not report.failed_to_fly, report.text()
    assert report.checks, report.text()
    return [c.name for c in report.checks if not c.passed]


def _passes(role: str, fmu: Path) -> None:
    failed = _failed(role, fmu)
    assert failed == [], failed


@pytest.mark.parametrize("role", FAST)
def test_our_fmi2_fmus_pass_their_kit(role: str, fmu_path: Callable[[str], Path]) -> None:
    _passes(role, fmu_path(role))


@pytest.mark.slow
@pytest.mark.parametrize("role", SLOW)
def test_our_slower_fmi2_fmus_pass_their_kit(role: str, fmu_path: Callable[[str], Path]) -> None:
    _passes(role, fmu_path(role))


@pytest.mark.slow
@pytest.mark.parametrize("role", FAST + SLOW)
def test_our_fmi3_fmus_pass_their_kit(role: str, fmu3_path: Callable[[str], Path]) -> None:
    _passes(role, fmu3_path(role))


BROKEN = {  # role: (script, the tests its fault must fail)
    "Plant": (
        "plant",
        {"torque-free rotation, full tensor (Eq. 21, one store): angular momentum drift over 5 s"},
    ),
    "Trajectory": ("trajectory", {"circle from 180 s: radius error"}),
    "PayloadRelease": ("payload_release", {"staggered (right at 100 s, left at 200 s): mass"}),
    "Controller": ("controller", {"altitude step 10 -> 11 m: deviation from Eq. 22's closed loop over 40 s"}),
    "Wind": ("wind", {"sigma_u (measured", "sigma_w (measured"}),
}


@pytest.mark.parametrize("role", FAST)
def test_a_broken_fmu_fails_the_right_test(role: str, tmp_path: Path) -> None:
    _fails_right(role, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("role", SLOW)
def test_a_broken_slower_fmu_fails_the_right_test(role: str, tmp_path: Path) -> None:
    _fails_right(role, tmp_path)


def _fails_right(role: str, tmp_path: Path) -> None:
    script, faults = BROKEN[role]
    failed = _failed(role, build_broken(script, tmp_path))
    for fault in faults:
        assert any(name.startswith(fault) for name in failed), (fault, failed)


def test_check_fmu_command_json_and_exit_code(fmu_path: Callable[[str], Path], capsys) -> None:
    assert main(["check-fmu", str(fmu_path("Trajectory")), "--as", "Trajectory", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["passed"] and all(
        c["passed"] and "bound" in c and "measured" in c for c in report["checks"]
    )
    assert main(["check-fmu", str(fmu_path("Trajectory")), "--as", "Plant"]) == 1
    text = capsys.readouterr().out
    assert "contract: " in text and "mismatch: Trajectory.fmu has no input omega1 [rad/s]" in text
    assert "FAILED: 0 of 0 tests passed" in text


def test_the_wind_step_test_says_what_it_asks_for() -> None:
    assert "not on the communication step" in STEP_NOTE


def test_the_kit_names_what_its_bench_needs_and_takes_a_names_map(
    fmu_path: Callable[[str], Path], tmp_path: Path, capsys
) -> None:
    from swap_fmus.edited import edited_fmu

    renamed = edited_fmu(fmu_path("Plant"), tmp_path / "H0.fmu", renames={"z0": "h0", "z": "height"})
    refused = run_kit(Replacement("Plant", renamed))
    assert not refused.passed and refused.contract == [
        "H0.fmu has no output z [m], wired to Controller.z, Wind.altitude"
    ]
    assert main(["check-fmu", str(renamed), "--as", "Plant", "--replace-map", "z=height"]) == 1
    assert "the kit's bench sets z0 of Plant, which H0.fmu does not have" in capsys.readouterr().out
    assert (
        main(
            [
                "check-fmu",
                str(renamed),
                "--as",
                "Plant",
                "--replace-map",
                "z=height",
                "--replace-map",
                "z0=h0",
            ]
        )
        == 0
    )
