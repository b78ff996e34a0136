"""FMUs as other tools ship them, in SSP 1.0 systems: zips with a folder entry listed twice (the
Modelica Reference FMUs' CMake build), FMI 1.0 FMUs declaring an internal variable twice."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import pytest
from corpus.cversions import DESCRIPTIONS, HERE
from corpus.toys import HAVE_GCC, build_c_fmu
from vtol_cosim.api import ScenarioSpec, time_grid
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError, ValidationError
from vtol_cosim.ssp.reader import open_system

from .ssp10 import bindings, component, connection, exit_codes, final, inline, parameters, system, write

CTOY_CONNECTORS = (
    '<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
    '<ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>'
)
DUPLICATE = (
    '    <ScalarVariable name="dup" valueReference="{vr}" variability="continuous"><Real/></ScalarVariable>\n'
)


def rezipped(fmu: Path, extra: list[tuple[str, bytes]]) -> None:
    """Rewrite the zip `fmu` with every folder it has listed as an entry, then the `extra` entries."""
    with zipfile.ZipFile(fmu) as zf:
        contents = [(i.filename, zf.read(i)) for i in zf.infolist()]
    folders = sorted({n.rsplit("/", 1)[0] + "/" for n, _ in contents if "/" in n})
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for folder in folders:
            zf.writestr(folder, b"")
        for name, data in [*contents, *extra]:
            zf.writestr(name, data)


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_a_folder_entry_listed_twice_is_one_folder(tmp_path, toy_fmu_dir):
    folder = write(tmp_path, system("root", component("A", "Adder")), toy_fmu_dir)
    rezipped(folder / "Adder.fmu", [("resources/", b"")])
    assert final(folder, "A.y") == 0.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_a_file_entry_listed_twice_is_refused_by_name(tmp_path, toy_fmu_dir):
    folder = write(tmp_path, system("root", component("A", "Adder")), toy_fmu_dir)
    rezipped(folder / "Adder.fmu", [("modelDescription.xml", b"<other/>")])
    with pytest.raises(ConfigurationError, match="'modelDescription.xml' appears twice"):
        parameters(folder)


@pytest.fixture(scope="module")
def ctoy_with_a_duplicate(tmp_path_factory) -> Path:
    """CToy as FMI 1.0 with an internal variable `dup` declared twice."""
    if not HAVE_GCC:
        pytest.skip("gcc is needed to build the C toy")
    description = DESCRIPTIONS[1].replace(
        "  </ModelVariables>", DUPLICATE.format(vr=90) + DUPLICATE.format(vr=91) + "  </ModelVariables>"
    )
    dest = tmp_path_factory.mktemp("ctoy1") / "CToy1.fmu"
    return build_c_fmu(
        HERE / "cversions.c", description, dest, fmpy.platform, ("-DFMI_VERSION=1", "-fvisibility=hidden")
    )


def ctoy_system(tmp_path: Path, fmu_dir: Path, fmu: Path, inner: str = "") -> Path:
    ctoy = (
        f'<ssd:Component name="C" source="{fmu.name}"><ssd:Connectors>{CTOY_CONNECTORS}</ssd:Connectors>'
        f"{inner}</ssd:Component>"
    )
    folder = write(
        tmp_path, system("root", ctoy + component("A", "Adder"), connection("C.y", "A.u")), fmu_dir
    )
    (folder / fmu.name).write_bytes(fmu.read_bytes())
    return folder


def test_an_fmi1_duplicate_internal_variable_unused_runs(tmp_path, toy_fmu_dir, ctoy_with_a_duplicate):
    folder = ctoy_system(tmp_path, toy_fmu_dir, ctoy_with_a_duplicate)
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_an_fmi1_duplicate_internal_variable_used_is_refused(tmp_path, toy_fmu_dir, ctoy_with_a_duplicate):
    folder = ctoy_system(tmp_path, toy_fmu_dir, ctoy_with_a_duplicate, bindings(inline({"dup": 1.0})))
    with pytest.raises(ValidationError, match="CToy1.fmu declares the variable 'dup' twice"):
        parameters(folder)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)


def test_an_fmu_instantiable_once_per_process_used_twice_is_refused(tmp_path, toy_fmu_dir, capsys):
    """FMI 2.0 canBeInstantiatedOnlyOncePerProcess="true": the master runs all FMUs in its process,
    so a second instance is refused, by `validate` and `run` alike, with the reason."""
    folder = write(tmp_path, system("root", component("A", "Adder") + component("B", "Adder")), toy_fmu_dir)
    with zipfile.ZipFile(folder / "Adder.fmu") as zf:
        contents = {i.filename: zf.read(i) for i in zf.infolist()}
    text = contents["modelDescription.xml"].decode()
    once = 'canBeInstantiatedOnlyOncePerProcess="true"'
    assert once.replace("true", "false") in text  # pythonfmu writes it
    contents["modelDescription.xml"] = text.replace(once.replace("true", "false"), once).encode()
    with zipfile.ZipFile(folder / "Adder.fmu", "w") as zf:
        for name, data in contents.items():
            zf.writestr(name, data)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
    assert 'B: Adder.fmu has canBeInstantiatedOnlyOncePerProcess="true" and A instantiates it' in (
        capsys.readouterr().out
    )


def with_step(fmu: Path, step: str) -> None:
    """Rewrite the FMU's DefaultExperiment stepSize (pythonfmu writes 0.01 for our toys)."""
    with zipfile.ZipFile(fmu) as zf:
        contents = {i.filename: zf.read(i) for i in zf.infolist()}
    text = contents["modelDescription.xml"].decode()
    assert 'stepSize="0.01"' in text
    contents["modelDescription.xml"] = text.replace('stepSize="0.01"', f'stepSize="{step}"').encode()
    with zipfile.ZipFile(fmu, "w") as zf:
        for name, data in contents.items():
            zf.writestr(name, data)


@pytest.mark.parametrize("steps, expected", [(("0.05", "0.05"), 0.05), (("0.05", "0.02"), 0.01)])
def test_without_an_ssd_step_the_fmus_agreed_step_is_used(tmp_path, toy_fmu_dir, steps, expected):
    """SSP 1.0's DefaultExperiment has no step: the FMUs' DefaultExperiment stepSize where they agree
    (else the master's default, 10 ms)."""
    root = system("root", component("A", "Adder") + component("I", "Integrator"))
    folder = write(tmp_path, root, toy_fmu_dir)
    for toy, step in zip(("Adder", "Integrator"), steps):
        with_step(folder / f"{toy}.fmu", step)
    with open_system(folder) as read:
        grid = time_grid(read, ScenarioSpec(folder))
    assert grid.step == expected


def test_the_run_says_where_its_step_comes_from(tmp_path, toy_fmu_dir, capsys):
    folder = write(tmp_path, system("root", component("A", "Adder")), toy_fmu_dir)
    with_step(folder / "Adder.fmu", "0.05")
    assert main(["run", str(folder), "--out", str(tmp_path / "out")]) == 0
    assert (
        "note: step 0.05 s: the FMUs' DefaultExperiment stepSize (the SSD gives none)"
        in capsys.readouterr().err
    )
