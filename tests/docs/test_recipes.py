"""The recipes of docs/interop.md run as printed, from a folder laid out as `vtol-cosim export`
writes it (fmus/, ssp/), and fly as the text says: at 9.5 rad/s, above hover, the Plant climbs
at the constant acceleration 4 k omega^2 / m - g (no wind, so no drag)."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from vtol_physics.airframe import AirframeParameters

ROOT = Path(__file__).resolve().parents[2]
INTEROP = (ROOT / "docs" / "interop.md").read_text()
DEFAULTS = AirframeParameters()
M_LOADED = 40.47


def section(title: str) -> str:
    return INTEROP.split(title, 1)[1].split("\n#", 1)[0]


def indented_block(text: str) -> str:
    """The first block of 4-space indented lines, joined where a line ends in a backslash."""
    lines = re.search(r"((?:\n {4} *\S.*)+)", text).group(1).strip("\n").splitlines()
    return " ".join(line.strip().rstrip("\\") for line in lines)


def climb(omega: float, t: float) -> float:
    return 0.5 * (4 * DEFAULTS.k_lift * omega**2 / M_LOADED - DEFAULTS.g) * t * t


@pytest.fixture(scope="module")
def exported(fmu_path, scenario_archive, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("exported")
    (folder / "fmus").mkdir()
    (folder / "ssp").mkdir()
    for name in ("Plant", "Wind", "Controller", "Trajectory", "PayloadRelease"):
        shutil.copy2(fmu_path(name), folder / "fmus")
    shutil.copy2(scenario_archive("simultaneous"), folder / "ssp")
    return folder


def test_the_text_says_the_hover_speed_the_code_gives():
    hover = (M_LOADED * DEFAULTS.g / (4 * DEFAULTS.k_lift)) ** 0.5
    assert f"{hover:.3f} rad/s" in INTEROP
    assert f"z = {climb(9.5, 2.0):.3f} m at 2 s" in INTEROP


def test_the_fmpy_command_line_recipe(exported: Path):
    words = shlex.split(indented_block(section("## 1. fmpy's command line")))
    assert words[0] == "fmpy"
    fmpy = Path(sys.executable).with_name("fmpy")
    subprocess.run([str(fmpy), *words[1:]], cwd=exported, check=True, capture_output=True, timeout=300)
    last = pd.read_csv(exported / "plant.csv").iloc[-1]
    assert last["time"] == 2.0
    assert last["z"] == pytest.approx(climb(9.5, 2.0), rel=1e-9)


def test_the_libcosimpy_recipe(exported: Path):
    code = re.search(r"```python\n(.*?)```", section("### 2.1 One FMU alone"), re.S).group(1)
    result = subprocess.run(
        [sys.executable, "-c", code + "\nprint('z =', repr(z))"],
        cwd=exported,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    z = float(re.search(r"^z = (\S+)$", result.stdout, re.M).group(1))
    assert z == pytest.approx(climb(9.5, 2.0), rel=1e-9)


def test_the_run_with_libcosim_recipe(exported: Path):
    """As printed, but 10 s of flight instead of 300 (the whole flight: tests/interop/test_libcosim.py)."""
    code = indented_block(section("### 2.2 A whole SSP")).replace("300.0", "10.0")
    code = code.replace(" frame =", "\nframe =")
    result = subprocess.run(
        [sys.executable, "-c", code + "\nprint('end =', frame['time'].iloc[-1])"],
        cwd=exported,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert re.search(r"^end = 10\.0$", result.stdout, re.M)
