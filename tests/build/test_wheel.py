"""The wheel works wherever pip puts it: built from a copy of the sources, installed into a fresh
virtual environment and run in an empty folder, it finds its SSD, scenarios and FMU sources and
writes only where the user says (or into its cache), never into site-packages.

The fresh environment gets the wheel alone (`--no-deps`) and sees this test environment's
site-packages through a .pth file, so nothing is downloaded. A .pth line adds a folder to sys.path
without running the .pth files inside it: this environment's editable install stays invisible.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from vtol_cosim.build.fmus import scenario_names

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pytest's own dependency
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]
FMUS = ["Controller", "PayloadRelease", "Plant", "Trajectory", "Wind"]


def _copy_sources(dest: Path) -> Path:
    """What the wheel is built from (a copy: the build writes build/ and .egg-info next to it)."""
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, dest / name)
    skip = shutil.ignore_patterns("__pycache__", "*.ssp", "*.egg-info")
    for folder in ("orchestrator", "sources", "ssp"):
        shutil.copytree(ROOT / folder, dest / folder, ignore=skip)
    return dest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sources = _copy_sources(tmp_path_factory.mktemp("wheel_sources"))
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(sources)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    [built] = out.glob("vtol_cosim-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv holding the wheel; returns its `vtol-cosim` script."""
    venv = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    Path(purelib, "test-environment.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--no-deps",
            "--no-index",
            "-q",
            str(wheel),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return venv / "bin" / "vtol-cosim"


@pytest.mark.slow
def test_the_wheel_carries_the_ssd_the_scenarios_and_the_fmu_sources(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "vtol_cosim/ssp_data/SystemStructure.ssd" in names
    for ssv in (ROOT / "ssp" / "scenarios").glob("*/*.ssv"):
        assert f"vtol_cosim/ssp_data/scenarios/{ssv.parent.name}/{ssv.name}" in names
    for module in ("vtol_fmus/vtol_plant.py", "vtol_physics/airframe.py", "vtol_fmi/slave.py"):
        assert module in names
    assert not [n for n in names if n.endswith((".ssp", ".fmu"))]
    if shutil.which("gcc"):  # built where a C compiler is found (CI has one): the compiled step loop
        assert [n for n in names if n.startswith("vtol_cosim/master/_step_kernel.")]


def test_every_package_of_the_sources_is_listed_for_the_wheel() -> None:
    """pyproject.toml lists the packages (find cannot map the SSD's data package): none may be missing."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(init.parent.relative_to(base).parts)
        for base in (ROOT / "orchestrator", ROOT / "sources")
        for init in base.rglob("__init__.py")
    }
    assert found <= listed


def _run(script: Path, cwd: Path, cache: Path, *args: str) -> subprocess.CompletedProcess:
    environment = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    environment["XDG_CACHE_HOME"] = str(cache)
    return subprocess.run(
        [str(script), *args], cwd=cwd, env=environment, capture_output=True, text=True, timeout=600
    )


@pytest.mark.slow
def test_the_installed_command_works_in_an_empty_folder(installed: Path, tmp_path: Path) -> None:
    work, cache = tmp_path / "anywhere", tmp_path / "cache"
    work.mkdir()
    listing = _run(installed, work, cache, "list")
    assert listing.returncode == 0, listing.stderr
    names = [line.split()[0] for line in listing.stdout.splitlines() if not line.startswith(" ")]
    assert names == scenario_names()  # each with its parameter sets' descriptions, one a line

    run = _run(installed, work, cache, "run", "staggered", "--out", "s", "--stop", "5")
    assert run.returncode == 0, run.stderr
    assert {"results.csv", "summary.json", "altitude.png"} <= {p.name for p in (work / "s").iterdir()}
    cached = list(cache.glob("vtol-cosim/*/fmus/*.fmu"))
    assert sorted(p.stem for p in cached) == FMUS  # `run` builds into the cache, not the folder

    paper = _run(installed, work, cache, "paper", "--out", "r", "--stop", "20")
    assert paper.returncode == 0, paper.stderr
    assert (work / "r" / "comparison.md").is_file()
    assert (work / "r" / "simultaneous" / "summary.json").is_file()

    built = _run(installed, work, cache, "build", "--out", "b")
    assert built.returncode == 0, built.stderr
    assert sorted(p.stem for p in (work / "b" / "fmus").glob("*.fmu")) == FMUS
    assert sorted(p.stem for p in (work / "b" / "ssp").glob("*.ssp")) == scenario_names()
    checked = _run(installed, work, cache, "validate", "b/ssp/staggered.ssp")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert sorted(p.name for p in work.iterdir()) == ["b", "r", "s"]

    site = installed.parents[1] / "lib"
    assert not [p for p in site.rglob("*") if p.suffix in (".fmu", ".ssp")]


@pytest.mark.slow
def test_export_writes_the_fmus_and_archives_for_another_tool(installed: Path, tmp_path: Path) -> None:
    exported = _run(installed, tmp_path, tmp_path / "cache", "export", "for-my-tool")
    assert exported.returncode == 0, exported.stderr
    assert sorted(p.stem for p in (tmp_path / "for-my-tool" / "fmus").glob("*.fmu")) == FMUS
    archive = tmp_path / "for-my-tool" / "ssp" / "simultaneous.ssp"
    assert {f"resources/{name}.fmu" for name in FMUS} <= set(zipfile.ZipFile(archive).namelist())
