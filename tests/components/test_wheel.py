"""Bring your own FMU from a wheel: contract, check-fmu, run --replace and swap in an empty folder."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest
from build.test_wheel import _run, installed, wheel  # noqa: F401 - the wheel's fixtures

pytestmark = pytest.mark.slow


def test_bring_your_own_fmu_from_the_wheel(installed: Path, tmp_path: Path) -> None:  # noqa: F811
    work, cache = tmp_path / "anywhere", tmp_path / "cache"
    work.mkdir()
    contract = _run(installed, work, cache, "contract", "Controller", "--json")
    assert contract.returncode == 0, contract.stderr
    assert json.loads(contract.stdout)["component"] == "Controller"
    [controller] = cache.glob("vtol-cosim/*/fmus/Controller.fmu")  # built into the cache, as `run` does
    mine = work / "mine.fmu"
    mine.write_bytes(controller.read_bytes())
    checked = _run(installed, work, cache, "check-fmu", "mine.fmu", "--as", "Controller")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert checked.stdout.rstrip().splitlines()[-1].startswith("PASSED")
    run = _run(
        installed, work, cache, "run", "calm", "--out", "o", "--stop", "5", "--replace", "Controller=mine.fmu"
    )
    assert run.returncode == 0, run.stderr
    swapped = _run(
        installed, work, cache, "swap", "calm", "--replace", "Controller=mine.fmu", "--out", "c.ssp"
    )
    assert swapped.returncode == 0, swapped.stderr
    assert "resources/Controller.fmu" in zipfile.ZipFile(work / "c.ssp").namelist()
    assert sorted(p.name for p in work.iterdir()) == ["c.ssp", "mine.fmu", "o"]
