"""The contracts: generated from the SSD and our FMUs, docs/components.md up to date with them."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from vtol_cosim.build.fmus import discover_fmu_sources
from vtol_cosim.cli import main
from vtol_cosim.components.contract import contracts, frame_of, sign_of
from vtol_cosim.components.docs import render
from vtol_cosim.paths import SYSTEM_SSD
from vtol_cosim.ssp.reader import read_ssd

DOCS = Path(__file__).resolve().parents[2] / "docs" / "components.md"


@pytest.fixture(scope="module")
def ours(fmu_path: Callable[[str], Path]) -> dict:
    return contracts({s.model_identifier: fmu_path(s.model_identifier) for s in discover_fmu_sources()})


def test_docs_components_md_is_what_the_generator_writes(ours: dict) -> None:
    assert DOCS.read_text(encoding="utf-8") == render(ours), (
        "docs/components.md is stale: python -m vtol_cosim.components.docs > docs/components.md"
    )


def test_every_connector_and_connection_of_the_ssd_is_in_a_contract(ours: dict) -> None:
    system = read_ssd(SYSTEM_SSD)
    assert list(ours) == [c.name for c in system.components]
    for component in system.components:
        ports = {p.name: p for p in (*ours[component.name].inputs, *ours[component.name].outputs)}
        assert set(ports) == {c.name for c in component.connectors}
        for connector in component.connectors:
            assert (ports[connector.name].causality, ports[connector.name].unit) == (
                connector.kind,
                connector.unit,
            )
    for connection in system.connections:
        start = next(
            p for p in ours[connection.start_element].outputs if p.name == connection.start_connector
        )
        end = next(p for p in ours[connection.end_element].inputs if p.name == connection.end_connector)
        assert connection.end in start.wired and connection.start in end.wired


def test_timing_says_what_each_algorithm_feeds(ours: dict) -> None:
    theta = next(p for p in ours["Controller"].inputs if p.name == "theta")
    # the Controller steps before the Plant in the feedback loop: under Jacobi and Gauss-Seidel
    # alike it reads the Plant's theta of the same communication point
    assert theta.timing == "jacobi and gauss-seidel: at t, the same communication point (Plant steps after)"
    x_ref = next(p for p in ours["Controller"].inputs if p.name == "x_ref")
    assert x_ref.timing == "jacobi: at t; gauss-seidel: at t + h (Trajectory steps first)"
    assert any("t_release_right" in note for note in ours["PayloadRelease"].timing)
    assert all("no direct feedthrough" in " ".join(c.timing) for c in ours.values())


def test_parameters_say_which_scenarios_bind_them(ours: dict) -> None:
    params = {p.name: p for p in ours["Controller"].parameters}
    assert params["com_feedforward"].bound_by == ("physical",)
    assert params["Kp_t"].default == "25" and params["Kp_t"].unit == "N/m"
    release = {p.name: p for p in ours["PayloadRelease"].parameters}
    assert set(release["t_release_right"].bound_by) >= {"staggered", "simultaneous", "no-release"}


def test_frames_and_signs_come_from_the_descriptions() -> None:
    assert frame_of("Height z, inertial z up") == "inertial: x, y horizontal, z up"
    assert frame_of("Roll rate p about body x") == "body: x forward, y left, z up"
    assert frame_of("a count") == ""
    assert sign_of("spins counter-clockwise seen from above, z up") == "counter-clockwise; z up"


def test_contract_command_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["contract", "Plant", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["component"] == "Plant"
    assert {p["name"] for p in data["inputs"]} >= {"omega1", "mass", "Ixz", "wind_z"}


def test_contract_command_refuses_an_unknown_component(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["contract", "Autopilot"]) == 2
    assert "no component 'Autopilot'" in capsys.readouterr().err
