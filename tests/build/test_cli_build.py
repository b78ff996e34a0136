"""`vtol-cosim run` rebuilds what is missing or older than its sources, and nothing else."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile

import pytest
from vtol_cosim.build import fmus as build


def test_missing_or_foreign_fmus_are_stale_and_fresh_ones_are_not_whatever_their_times(tmp_path):
    names = [s.model_identifier for s in build.discover_fmu_sources()]
    assert build.stale_fmus(tmp_path) == names  # nothing built yet
    built = build.build_all(tmp_path, names)
    assert build.stale_fmus(tmp_path) == []
    os.utime(built[0], (1.0, 1.0))  # older than every source: still their FMU (keyed by content)
    assert build.stale_fmus(tmp_path) == []
    shutil.copyfile(built[1], built[0])  # another FMU's bytes under this name
    (tmp_path / "Wind.fmu").write_bytes(b"PK\x03\x04 truncated")
    assert build.stale_fmus(tmp_path) == [built[0].stem, "Wind"]
    assert build.build_all(tmp_path, names) == [built[0], tmp_path / "Wind.fmu"]  # only those two


def test_ensure_scenario_repacks_only_when_the_content_differs(tmp_path):
    fmu_dir, ssp_dir = tmp_path / "fmus", tmp_path / "ssp"
    archive = build.ensure_scenario("staggered", fmu_dir, ssp_dir)
    first = archive.stat().st_mtime_ns
    assert build.ensure_scenario("staggered", fmu_dir, ssp_dir).stat().st_mtime_ns == first
    old = time.time() - 3600
    os.utime(archive, (old, old))  # older than the FMUs it holds, but holding them: left alone
    build.ensure_scenario("staggered", fmu_dir, ssp_dir)
    assert archive.stat().st_mtime < old + 1
    whole = archive.read_bytes()
    with zipfile.ZipFile(archive, "a") as zf:
        zf.writestr("resources/extra.txt", "not packed by vtol-cosim")
    build.ensure_scenario("staggered", fmu_dir, ssp_dir)
    assert archive.read_bytes() == whole  # repacked


def test_an_archive_packed_from_a_truncated_fmu_is_packed_again(tmp_path):
    """What two commands racing on a fresh installation left before builds were locked and written
    whole: an archive holding a part of an FMU, fresh by its time. It is packed again."""
    fmu_dir, ssp_dir = tmp_path / "fmus", tmp_path / "ssp"
    archive = build.ensure_scenario("simultaneous", fmu_dir, ssp_dir)
    whole = archive.read_bytes()
    with zipfile.ZipFile(archive) as zf:
        entries = [(i, zf.read(i)) for i in zf.infolist()]
    with zipfile.ZipFile(archive, "w") as zf:
        for info, data in entries:
            zf.writestr(info, data[: len(data) // 4] if info.filename.endswith("Wind.fmu") else data)
    build.ensure_scenario("simultaneous", fmu_dir, ssp_dir)
    assert archive.read_bytes() == whole  # the same bytes as packed from the whole FMUs


@pytest.mark.slow
def test_commands_started_together_on_a_fresh_installation_build_one_whole_archive(tmp_path):
    """Three processes ask at once for a scenario nothing is built for (as three `vtol-cosim run`
    started together do): each gets an archive whose FMUs are those of the FMU folder, whole."""
    fmu_dir, ssp_dir = tmp_path / "fmus", tmp_path / "ssp"
    code = (
        "import sys; from pathlib import Path; from vtol_cosim.build import fmus; "
        "print(fmus.ensure_scenario('simultaneous', Path(sys.argv[1]), Path(sys.argv[2])))"
    )
    processes = [
        subprocess.Popen([sys.executable, "-c", code, str(fmu_dir), str(ssp_dir)], stdout=subprocess.PIPE)
        for _ in range(3)
    ]
    outputs = [p.communicate(timeout=600)[0] for p in processes]
    assert [p.returncode for p in processes] == [0, 0, 0], outputs
    with zipfile.ZipFile(ssp_dir / "simultaneous.ssp") as zf:
        for name in ("Plant.fmu", "Wind.fmu", "Controller.fmu", "Trajectory.fmu", "PayloadRelease.fmu"):
            assert zf.read(f"resources/{name}") == (fmu_dir / name).read_bytes(), name
    assert not [p for p in (*fmu_dir.iterdir(), *ssp_dir.iterdir()) if p.name.endswith(".partial")]
