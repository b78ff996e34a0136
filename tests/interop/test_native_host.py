"""A host with no Python in it (issue 6): what Simulink, Dymola, OMSimulator or the cosim CLI meet.

tests/interop_fmus/c_host.c is a minimal FMI 2.0 host in C (compiled by the `c_host` fixture). It
shows the three things such a host needs on Linux (docs/interop.md, "Hosts that are not Python"): libpython
preloaded (the pythonfmu binary leaves every Py* symbol to the process), PYTHONHOME when the
interpreter cannot find its own library from the host's executable, and the FMU's requirements
(numpy) on the path of that interpreter.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest

from interop.test_fmpy import PROJECT_FMUS

pytestmark = pytest.mark.skipif(
    sys.platform != "linux" or shutil.which("gcc") is None, reason="needs Linux and gcc"
)
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")


def unpack(fmu: Path, dest: Path) -> tuple[Path, str, str, dict[str, int]]:
    """-> binary, resource URI, GUID, value references by name."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(dest)
    root = ElementTree.parse(dest / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    refs = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")}
    return (
        dest / "binaries" / "linux64" / f"{identifier}.so",
        (dest / "resources").as_uri(),
        root.get("guid"),
        refs,
    )


def run_host(
    c_host: Path,
    fmu: Path,
    dest: Path,
    steps: int,
    h: float,
    inputs: dict[str, float],
    outputs: list[str],
    env: dict[str, str],
    wrapper: tuple[str, ...] = (),
) -> subprocess.CompletedProcess:
    """The C host (under `wrapper`, e.g. valgrind, if given) stepping `fmu` unpacked into `dest`."""
    binary, resources, guid, refs = unpack(fmu, dest)
    args = [
        *wrapper,
        str(c_host),
        str(binary),
        resources,
        guid,
        str(steps),
        repr(h),
        *[f"{refs[k]}={v!r}" for k, v in inputs.items()],
        "--",
        *[str(refs[o]) for o in outputs],
    ]
    return subprocess.run(
        args, capture_output=True, text=True, timeout=600, check=False, env={"PATH": "/usr/bin:/bin", **env}
    )


def test_without_libpython_preloaded_the_fmu_binary_does_not_load(c_host, toys, tmp_path):
    """The pythonfmu binary has no NEEDED entry for libpython: dlopen fails on the first Py symbol."""
    done = run_host(c_host, toys["InteropOscillator"], tmp_path, 1, 0.1, {}, ["x"], {})
    assert done.returncode == 1 and "undefined symbol: _Py" in done.stderr


def test_with_libpython_preloaded_a_c_host_runs_the_fmu(c_host, toys, tmp_path):
    """LD_PRELOAD of this venv's libpython and PYTHONHOME = its base prefix: the C host steps the
    oscillator and gets x0 cos(omega t) to rounding (1e-12 m) at every one of 50 steps."""
    env = {"LD_PRELOAD": str(LIBPYTHON), "PYTHONHOME": sys.base_prefix}
    done = run_host(
        c_host, toys["InteropOscillator"], tmp_path, 50, 0.02, {"omega": 2.0, "x0": 3.0}, ["x", "v"], env
    )
    assert done.returncode == 0, done.stderr
    rows = [[float(v) for v in line.split(",")] for line in done.stdout.splitlines()]
    assert len(rows) == 50
    for t, x, v in rows:
        assert math.isclose(x, 3.0 * math.cos(2.0 * t), abs_tol=1e-12)
        assert math.isclose(v, -6.0 * math.sin(2.0 * t), abs_tol=1e-12)


def test_the_plant_needs_numpy_on_the_embedded_interpreters_path(c_host, fmu_path, tmp_path):
    """The real Plant imports numpy: the C host runs it once PYTHONPATH names a site-packages with
    numpy (here this venv's), and with rotors off it stays on the ground (z = 0 to 1e-9 m).
    Where the base interpreter lacks numpy, the same run without PYTHONPATH fails on the import."""
    import numpy

    fmu = fmu_path("Plant")
    env = {"LD_PRELOAD": str(LIBPYTHON), "PYTHONHOME": sys.base_prefix}
    site = str(Path(numpy.__file__).parents[1])
    done = run_host(c_host, fmu, tmp_path / "with", 100, 0.01, {}, ["z", "vz"], {**env, "PYTHONPATH": site})
    assert done.returncode == 0, done.stderr
    final = [float(v) for v in done.stdout.splitlines()[-1].split(",")]
    assert math.isclose(final[0], 1.0) and abs(final[1]) <= 1e-9 and abs(final[2]) <= 1e-9
    base_python = Path(sys.base_prefix) / "bin" / "python3"
    base_has_numpy = (
        subprocess.run(
            [str(base_python), "-c", "import numpy"],
            capture_output=True,
            check=False,
            env={"PATH": os.environ.get("PATH", "")},
        ).returncode
        == 0
    )
    if not base_has_numpy:
        without = run_host(c_host, fmu, tmp_path / "without", 1, 0.01, {}, ["z"], env)
        assert without.returncode != 0 and "numpy" in without.stderr


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_a_c_host_runs_each_project_fmu_and_exits_normally(c_host, fmu_path, name, tmp_path):
    """Ten steps with the start values, then the host's `return 0` from main: exit status 0 and the
    ten step end times. (Whether pythonfmu's exit-time defect aborts a process depends on the
    heap's layout; tests/fmi/test_pythonfmu_exit.py watches for it with memcheck.)"""
    done = run_host(c_host, fmu_path(name), tmp_path, 10, 0.01, {}, [], embedded_python_env())
    assert done.returncode == 0, done.stderr[-2000:]
    assert [float(line) for line in done.stdout.splitlines()] == [(n + 1) * 0.01 for n in range(10)]


def run_host3(
    c_host3: Path,
    fmu: Path,
    dest: Path,
    steps: int,
    h: float,
    env: dict[str, str],
    wrapper: tuple[str, ...] = (),
) -> subprocess.CompletedProcess:
    """The FMI 3.0 C host (under `wrapper`, if given) stepping `fmu` unpacked into `dest` from its
    start values and printing every Float64 output (but `time`) after each step, in value reference
    order."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(dest)
    root = ElementTree.parse(dest / "modelDescription.xml").getroot()
    identifier = root.find("CoSimulation").get("modelIdentifier")
    outputs = [
        v.get("valueReference")
        for v in root.find("ModelVariables")
        if v.tag == "Float64" and v.get("causality") == "output"
    ]
    binary = dest / "binaries" / "x86_64-linux" / f"{identifier}.so"
    args = [*wrapper, str(c_host3), str(binary), f"{dest / 'resources'}/", root.get("instantiationToken")]
    return subprocess.run(
        [*args, str(steps), repr(h), *outputs],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env={"PATH": "/usr/bin:/bin", **env},
    )


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_the_fmi3_fmus_in_a_c_host_give_the_fmi2_fmus_outputs(
    c_host, c_host3, fmu_path, fmu3_path, name, tmp_path
):
    """The FMI 3.0 C host steps each FMI 3.0 FMU from its start values and exits with status 0;
    every output after every step is the FMI 2.0 FMU's in the FMI 2.0 C host, to the last digit
    (the value references are the same, so both print the outputs in the same order)."""
    fmi3 = run_host3(c_host3, fmu3_path(name), tmp_path / "fmi3", 20, 0.01, embedded_python_env())
    assert fmi3.returncode == 0, fmi3.stderr[-2000:]
    fmu2 = fmu_path(name)
    with zipfile.ZipFile(fmu2) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    outputs = [
        v.get("name")
        for v in sorted(root.iter("ScalarVariable"), key=lambda v: int(v.get("valueReference")))
        if v.get("causality") == "output" and v.find("Real") is not None
    ]
    fmi2 = run_host(c_host, fmu2, tmp_path / "fmi2", 20, 0.01, {}, outputs, embedded_python_env())
    assert fmi2.returncode == 0, fmi2.stderr[-2000:]
    rows = fmi3.stdout.splitlines()
    assert len(rows) == 20 and len(rows[0].split(",")) == 1 + len(outputs) >= 2
    assert fmi3.stdout == fmi2.stdout


def embedded_python_env() -> dict[str, str]:
    """What the C host needs to run our FMUs with this venv's Python and numpy."""
    import numpy

    return {
        "LD_PRELOAD": str(LIBPYTHON),
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": str(Path(numpy.__file__).parents[1]),
    }
