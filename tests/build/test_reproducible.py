"""Reproducible builds (issue 26) and a build cache no import path can poison (issue 27).

The same sources give byte-identical FMUs and archives; `build` with nothing changed rewrites
nothing; a checkpoint and a campaign survive a build from scratch; with a shadow `vtol_physics`
first on PYTHONPATH, the installation's FMUs are still built from its own files."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from vtol_cosim.build import fmus as build
from vtol_cosim.build.reproducible import ZIP_TIME, fmu_guid, guid_of_key
from vtol_cosim.cli import main
from vtol_cosim.paths import BUNDLED_PACKAGES

PHYSICS = next(p for p in BUNDLED_PACKAGES if p.name == "vtol_physics")
MARKER = "# SHADOW: not the installation's code\n"


def products(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*.f*")) + sorted(root.rglob("*.ssp"))
    }


@pytest.fixture(scope="module")
def first_build(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("first")
    assert main(["build", "--out", str(root)]) == 0
    return root


def test_the_same_sources_give_the_same_bytes(first_build, tmp_path):
    assert main(["build", "--out", str(tmp_path)]) == 0
    first, second = products(first_build), products(tmp_path)
    assert len(first) == 10 and first == second  # five FMUs, five archives
    for source in build.discover_fmu_sources():
        fmu = first_build / "fmus" / f"{source.model_identifier}.fmu"
        assert fmu_guid(fmu) == guid_of_key(build.fmu2_key(source))  # the GUID says which sources
        with zipfile.ZipFile(fmu) as zf:
            names = [i.filename for i in zf.infolist()]
            assert names == sorted(names) and {i.date_time for i in zf.infolist()} == {ZIP_TIME}
            assert b"generationDateAndTime" not in zf.read("modelDescription.xml")


def test_fmi3_fmus_are_reproducible_too(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    for folder in (one, two):
        (built,) = build.build_all(folder, ["Trajectory"], fmi_version=3)
    assert built.read_bytes() == (one / "Trajectory.fmu").read_bytes()
    with zipfile.ZipFile(built) as zf:
        assert f'instantiationToken="{fmu_guid(built)}"'.encode() in zf.read("modelDescription.xml")
    assert build.stale_fmus(two, fmi_version=3) == [
        s.model_identifier for s in build.discover_fmu_sources() if s.model_identifier != "Trajectory"
    ]


def test_build_with_nothing_changed_rewrites_nothing(first_build, capsys):
    before = {p: (p.stat().st_mtime_ns, p.stat().st_ino) for p in first_build.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main(["build", "--out", str(first_build)]) == 0
    out = capsys.readouterr().out
    assert "nothing to build" in out and "nothing to pack" in out and "built " not in out
    assert {p: (p.stat().st_mtime_ns, p.stat().st_ino) for p in before} == before


def test_a_checkpoint_and_a_campaign_survive_a_build_from_scratch(tmp_path, capsys):
    root = tmp_path / "install"
    assert main(["build", "--out", str(root)]) == 0
    archive = root / "ssp" / "calm.ssp"
    checkpoint = tmp_path / "at2.ckpt"
    run = ["run", str(archive), "--stop", "4"]
    assert (
        main(
            [*run, "--checkpoint-at", "2", "--checkpoint-out", str(checkpoint), "--out", str(tmp_path / "a")]
        )
        == 0
    )
    campaign = [
        "campaign",
        str(archive),
        "--runs",
        "1",
        "--stop",
        "3",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "c"),
    ]
    assert main(campaign) == 0
    shutil.rmtree(root)
    assert main(["build", "--out", str(root)]) == 0  # every FMU and archive made anew
    capsys.readouterr()
    assert main([*run, "--from", str(checkpoint), "--out", str(tmp_path / "b")]) == 0
    assert main(campaign) == 0
    out = capsys.readouterr().out
    assert "changed since" not in out and "1 of 1 flights already done" in out


def test_a_shadow_on_pythonpath_does_not_poison_the_cache(first_build, tmp_path):
    """Issue 27: `PYTHONPATH=shadow vtol-cosim ...` built the installation's cached FMUs from the
    shadow's vtol_physics (newer files, found first), and every later run flew its code."""
    shadow = tmp_path / "shadow"
    shutil.copytree(PHYSICS, shadow / "vtol_physics", ignore=shutil.ignore_patterns("__pycache__"))
    dryden = shadow / "vtol_physics" / "dryden.py"
    dryden.write_text(dryden.read_text() + MARKER)
    env = {**os.environ, "PYTHONPATH": str(shadow), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    probe = "from vtol_cosim.build.fmus import imports_own_sources; print(imports_own_sources())"
    seen = subprocess.run(
        [sys.executable, "-c", probe], env=env, cwd=tmp_path, capture_output=True, text=True
    )
    assert seen.stdout.strip() == "False"  # the shadow is what this interpreter would import
    command = [sys.executable, "-m", "vtol_cosim.cli", "validate", "simultaneous"]
    done = subprocess.run(command, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    (fmu_dir,) = (tmp_path / "cache" / "vtol-cosim").glob("*/fmus")  # this installation's cache
    assert len(list(fmu_dir.glob("*.fmu"))) == 5
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as zf:
            assert MARKER.encode() not in zf.read("resources/vtol_physics/dryden.py"), fmu.name
        assert fmu.read_bytes() == (first_build / "fmus" / fmu.name).read_bytes(), fmu.name


@pytest.mark.parametrize("shadowed", ["vtol_fmi", "vtol_fmus", "pythonfmu"])
def test_any_shadowed_package_of_the_fmus_sends_the_build_to_an_isolated_interpreter(tmp_path, shadowed):
    (tmp_path / shadowed).mkdir()
    (tmp_path / shadowed / "__init__.py").write_text(MARKER)
    probe = "from vtol_cosim.build.fmus import imports_own_sources; print(imports_own_sources())"
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    for extra, expected in (({}, "True"), (env, "False")):
        seen = subprocess.run(
            [sys.executable, "-c", probe],
            env=extra or None,
            cwd="/",
            capture_output=True,
            text=True,
            check=True,
        )
        assert seen.stdout.strip() == expected
