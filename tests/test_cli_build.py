"""`vtol-cosim run` rebuilds what is missing or older than its sources, and nothing else."""

from __future__ import annotations

import os
import time

from vtol_cosim.build import fmus as build


def test_missing_or_outdated_fmus_are_stale_and_fresh_ones_are_not(tmp_path):
    names = [s.model_identifier for s in build.discover_fmu_sources()]
    assert build.stale_fmus(tmp_path) == names  # nothing built yet
    built = build.build_all(tmp_path, names)
    assert build.stale_fmus(tmp_path) == []
    os.utime(
        built[0], (1.0, 1.0)
    )  # an FMU older than its wrapper and the bundled packages, however old they are
    assert build.stale_fmus(tmp_path) == [built[0].stem]


def test_ensure_scenario_repacks_only_when_an_input_is_newer(tmp_path):
    fmu_dir, ssp_dir = tmp_path / "fmus", tmp_path / "ssp"
    archive = build.ensure_scenario("staggered", fmu_dir, ssp_dir)
    first = archive.stat().st_mtime_ns
    assert build.ensure_scenario("staggered", fmu_dir, ssp_dir).stat().st_mtime_ns == first
    old = time.time() - 3600
    os.utime(archive, (old, old))  # the archive is now older than the FMUs it holds
    build.ensure_scenario("staggered", fmu_dir, ssp_dir)
    assert archive.stat().st_mtime > old + 3000  # repacked
