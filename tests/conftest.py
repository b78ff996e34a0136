"""Shared fixtures: FMUs built from the current sources, once per test session and on demand."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from interop_fmus.fixtures import toys  # noqa: F401 - the toy FMUs, for every interop test
from vtol_cosim.build.fmus import archive_path, build_all, discover_fmu_sources, pack_scenario


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A session folder for freshly built FMUs."""
    return tmp_path_factory.mktemp("fmus")


def _built_on_demand(fmu_dir: Path, fmi_version: int) -> Callable[[str], Path]:
    """A function giving `fmu_dir/<Id>.fmu`, built from the sources the first time it is asked for."""

    def path(model_identifier: str) -> Path:
        candidate = fmu_dir / f"{model_identifier}.fmu"
        if not candidate.exists():
            build_all(dest_dir=fmu_dir, names=[model_identifier], fmi_version=fmi_version)
        return candidate

    return path


@pytest.fixture(scope="session")
def fmu_path(fmu_dir: Path) -> Callable[[str], Path]:
    """`fmu_path("Plant")` -> path of Plant.fmu, built from the sources the first time it is asked for."""
    return _built_on_demand(fmu_dir, 2)


@pytest.fixture(scope="session")
def fmu3_path(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Path]:
    """`fmu3_path("Plant")` -> the FMI 3.0 Plant.fmu, built from the sources when first asked for."""
    return _built_on_demand(tmp_path_factory.mktemp("fmus3"), 3)


@pytest.fixture(scope="session")
def scenario_archive(
    fmu_path: Callable[[str], Path], tmp_path_factory: pytest.TempPathFactory
) -> Callable[[str], Path]:
    """`scenario_archive("staggered")` -> ssp/staggered.ssp packed from the session's FMUs, once."""
    ssp_dir = tmp_path_factory.mktemp("ssp")

    def path(scenario: str) -> Path:
        candidate = archive_path(scenario, ssp_dir)
        if not candidate.exists():
            fmus = [fmu_path(source.model_identifier) for source in discover_fmu_sources()]
            pack_scenario(scenario, fmu_dir=fmus[0].parent, ssp_dir=ssp_dir)
        return candidate

    return path
