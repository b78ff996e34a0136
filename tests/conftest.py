"""Shared fixtures: FMUs built from the current sources, once per test session and on demand.

A module that tests one FMU through fmpy names it (`FMU_NAME = "Plant"`) and gets it as the
fixtures `fmu` (the built FMI 2.0 FMU) and `unzipped` (the folder it is extracted into);
`unzipped_fmu(name, fmi_version)` gives any FMU's pair, extracted once a session.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from fmpy import extract
from interop_fmus.fixtures import toys  # noqa: F401 - the toy FMUs, for every interop test
from vtol_cosim.build.fmus import archive_path, build_all, discover_fmu_sources, pack_scenario
from vtol_cosim.master.compiled_loop import library_path


def pytest_configure(config: pytest.Config) -> None:
    """In CI the tests that compile C FMUs and hosts, and those of the compiled step loop, skip on no
    machine: without gcc or the loop's library the run stops here, naming it, instead of passing
    with those tests skipped (outside CI they skip, saying why)."""
    if os.environ.get("CI") and shutil.which("gcc") is None:
        pytest.exit("CI needs gcc: the C FMUs and hosts of the tests are compiled with it", returncode=3)
    if os.environ.get("CI") and library_path() is None:
        pytest.exit("CI needs the compiled step loop: `pip install -e .` did not build it", returncode=3)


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


@pytest.fixture(scope="session")
def unzipped_fmu(
    fmu_path: Callable[[str], Path],
    fmu3_path: Callable[[str], Path],
    tmp_path_factory: pytest.TempPathFactory,
) -> Callable[..., tuple[Path, Path]]:
    """`unzipped_fmu("Plant", 3)` -> (the FMI 3.0 Plant.fmu, the folder it is extracted into); FMI 2.0
    without the version. Extracted once a session: tests read the folder, none writes into it."""
    extracted: dict[tuple[str, int], tuple[Path, Path]] = {}

    def pair(model_identifier: str, fmi_version: int = 2) -> tuple[Path, Path]:
        key = (model_identifier, fmi_version)
        if key not in extracted:
            fmu = (fmu_path if fmi_version == 2 else fmu3_path)(model_identifier)
            folder = tmp_path_factory.mktemp(f"{model_identifier}-fmi{fmi_version}")
            extracted[key] = (fmu, Path(extract(str(fmu), unzipdir=str(folder))))
        return extracted[key]

    return pair


@pytest.fixture(scope="module")
def fmu(request: pytest.FixtureRequest, unzipped_fmu: Callable[..., tuple[Path, Path]]) -> Path:
    """The FMI 2.0 FMU named by the test module's `FMU_NAME`."""
    return unzipped_fmu(request.module.FMU_NAME)[0]


@pytest.fixture(scope="module")
def unzipped(request: pytest.FixtureRequest, unzipped_fmu: Callable[..., tuple[Path, Path]]) -> Path:
    """The folder the module's FMU (`FMU_NAME`) is extracted into."""
    return unzipped_fmu(request.module.FMU_NAME)[1]


def _compiled(tmp_path_factory: pytest.TempPathFactory, name: str) -> Path:
    """tests/interop_fmus/<name>.c compiled with gcc, once a session."""
    binary = tmp_path_factory.mktemp(name) / name
    source = Path(__file__).parent / "interop_fmus" / f"{name}.c"
    subprocess.run(["gcc", "-O1", "-Wall", "-Werror", "-o", str(binary), str(source), "-ldl"], check=True)
    return binary


@pytest.fixture(scope="session")
def c_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/interop_fmus/c_host.c compiled (needs gcc): a minimal FMI 2.0 host in C."""
    return _compiled(tmp_path_factory, "c_host")


@pytest.fixture(scope="session")
def c_host3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/interop_fmus/c_host3.c compiled (needs gcc): a minimal FMI 3.0 host in C."""
    return _compiled(tmp_path_factory, "c_host3")
